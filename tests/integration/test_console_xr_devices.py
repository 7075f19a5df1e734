"""The headset page with runtimes other than test_console_xr.py's Quest 3: every other
headset iwer emulates (Quest 1, 2 and Pro, each with its own controller model, and the
VR glasses), a runtime that rejects the question whether
it supports VR instead of answering it, and a runtime without the "local-floor"
reference space. There the page falls back to "local" (origin at the eyes) and lifts its
poses by the eye height it assumes, 1.6 m; iwer puts its local origin at its default
headset height, 1.6 m over the floor, so the poses arrive where the headset holds them
(without the lift they would be 1.6 m low; without the fallback the page would not
enter). Also: the left controller as the proxy (the one that holds Tracking), and
controllers whose gamepads are not laid out as "xr-standard"."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.quaternion import look_rotation
from adaptive_autonomy.watchdog import WatchdogConfig

from .browser import SLOW_PAGE_S, wait_for
from .xr import Headset, open_xr, require_iwer

WITHOUT_FLOOR = (
    "{...IWER.metaQuest3, name: 'no local-floor', "
    "supportedFeatures: IWER.metaQuest3.supportedFeatures.filter((f) => f !== 'local-floor')}"
)


@pytest.mark.parametrize(
    ("device", "space"),
    [
        ("IWER.oculusQuest1", "local-floor"),
        ("IWER.metaQuest2", "local-floor"),
        ("IWER.metaQuestPro", "local-floor"),
        ("IWER.metaVRGlasses", "local-floor"),  # (Quest 3's input, a narrower view mask)
        (WITHOUT_FLOOR, "local"),
    ],
    ids=["quest-1", "quest-2", "quest-pro", "vr-glasses", "no-local-floor"],
)
def test_another_runtime_enters_and_its_head_and_controller_reach_the_pipeline(
    chromium: Any, device: str, space: str
) -> None:
    require_iwer(device)
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    page = open_xr(chromium, console.xr_url, device=device)
    try:
        assert page.evaluate("__aaXr.space") == space
        hs = Headset(page, console)
        aim = np.array([0.55, 0.05, 0.1])
        for eye, hand in (((-0.3, -0.7, 0.85), (0.1, -0.45, 0.35)),
                          ((-0.2, -0.8, 0.75), (0.2, -0.3, 0.3))):  # fmt: skip
            eye, hand = np.array(eye), np.array(hand)
            hs.head(Pose(eye, look_rotation(aim - eye)))
            hs.controller(Pose(hand, look_rotation(aim - hand)))
            for target, name in (("__iwer", "head"), ("__iwer.controllers.right", "proxy")):
                expected = console.placement.from_page(*hs.emulated(target))

                def arrived(name: str = name, expected: Pose = expected) -> bool:
                    s = console.sample
                    got = None if s is None else getattr(s, name)
                    if got is None:
                        return False
                    turn = min(np.max(np.abs(got.wxyz - expected.wxyz)),
                               np.max(np.abs(got.wxyz + expected.wxyz)))  # fmt: skip
                    return bool(np.max(np.abs(got.position - expected.position)) <= 1e-5
                                and turn <= 1e-5)  # fmt: skip

                wait_for(arrived, 30, f"the {name} in the pipeline")
    finally:
        page.close()
        console.stop()


def test_a_runtime_that_rejects_the_support_question_is_still_offered_vr(chromium: Any) -> None:
    """isSessionSupported may reject (a polyfill, a policy) rather than say no: before,
    the page's "Enter VR" then stayed disabled with no word why."""
    require_iwer()
    # The page's question is rejected; the emulator's own (its requestSession asks too)
    # is answered as before.
    rejects = """
;{ const xr = navigator.xr, asked = xr.isSessionSupported.bind(xr);
  xr.isSessionSupported = (mode) => new Error().stack.includes("offerXR")
    ? Promise.reject(new DOMException("not now", "SecurityError")) : asked(mode); }
"""
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    page = open_xr(chromium, console.xr_url, after=rejects)  # enters: the button is enabled
    try:
        assert page.evaluate("__aaXr.entered") == "immersive-vr"
        wait_for(lambda: console.input.head is not None, 60, "the first XR frame")
    finally:
        page.close()
        console.stop()


def _proxy_at(console: Any, want: Pose, tol: float = 1e-5) -> bool:
    got = console.input.proxy
    return got is not None and bool(np.max(np.abs(got.position - want.position)) <= tol)


def test_the_controller_that_holds_tracking_is_the_proxy(chromium: Any) -> None:
    """A left-handed operator takes the arm with the left hand's grip: that controller
    is the proxy until the other one holds Tracking while it does not."""
    require_iwer()
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    page = open_xr(chromium, console.xr_url)
    try:
        hs = Headset(page, console)
        aim = np.array([0.55, 0.05, 0.1])
        eye = np.array([-0.3, -0.7, 0.85])
        hs.head(Pose(eye, look_rotation(aim - eye)))
        places = {"right": np.array([0.1, -0.45, 0.35]), "left": np.array([-0.1, -0.2, 0.4])}
        for hand, at in places.items():
            hs._set(f"__iwer.controllers.{hand}", Pose(at, look_rotation(aim - at)))
        seen = {
            hand: console.placement.from_page(*hs.emulated(f"__iwer.controllers.{hand}"))
            for hand in places
        }
        wait_for(lambda: _proxy_at(console, seen["right"]), 30, "the right controller first")
        hs.button("squeeze", 1.0, "left")
        wait_for(lambda: console.input.tracking and _proxy_at(console, seen["left"]), 30,
                 "the left controller holding Tracking as the proxy")  # fmt: skip
        assert page.evaluate("__aaXr.proxy") == {"handedness": "left", "hand": False}
        hs.button("trigger", 1.0, "left")  # its trigger closes the gripper
        wait_for(lambda: console.input.gripper_closed, 20, "the left trigger's close")
        hs.button("trigger", 0.0, "left")
        hs.button("squeeze", 0.0, "left")
        wait_for(lambda: not console.input.tracking, 20, "tracking off")
        time.sleep(0.5)  # put down, it stays the proxy
        assert _proxy_at(console, seen["left"]) and not console.input.gripper_closed
        hs.button("squeeze", 1.0, "right")  # the right hand takes it back
        wait_for(lambda: console.input.tracking and _proxy_at(console, seen["right"]), 30,
                 "the right controller again")  # fmt: skip
        hs.button("squeeze", 1.0, "left")  # while the right holds, the left cannot take it
        time.sleep(0.5)
        assert _proxy_at(console, seen["right"])
        hs.button("squeeze", 0.0, "left")
        hs.button("squeeze", 0.0, "right")
    finally:
        page.close()
        console.stop()


#: A runtime whose controllers' gamepads are not laid out as "xr-standard" (mapping "",
#: the grip first and the trigger second): only the select and squeeze events say which
#: is which.
NON_STANDARD = """(() => {
  const pad = { mapping: "", axes: [], buttons: [
    { id: "squeeze", type: "analog", eventTrigger: "squeeze" },
    { id: "trigger", type: "analog", eventTrigger: "select" }] };
  const c = IWER.metaQuest3.controllerConfig;
  return { ...IWER.metaQuest3, name: "non-standard pads", controllerConfig: { ...c,
    profileId: "generic-trigger-squeeze", fallbackProfileIds: [], layout: {
      left: { ...c.layout.left, gamepad: pad }, right: { ...c.layout.right, gamepad: pad } } } };
})()"""


def test_a_gamepad_without_the_standard_layout_is_read_by_its_events(chromium: Any) -> None:
    """Read by index, this pad's trigger would be the grip (Tracking) and its grip the
    trigger: its select and squeeze events say what each is."""
    require_iwer(NON_STANDARD)
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    page = open_xr(chromium, console.xr_url, device=NON_STANDARD)
    try:
        assert page.evaluate("__aaXr.session.inputSources[0].gamepad.mapping") == ""
        hs = Headset(page, console)
        hand = np.array([0.1, -0.45, 0.35])
        hs.controller(Pose(hand, look_rotation(np.array([0.55, 0.05, 0.1]) - hand)))
        wait_for(lambda: console.input.proxy is not None, 30, "the controller")
        hs.button("trigger", 1.0)
        wait_for(lambda: console.input.gripper_closed, 20, "the trigger's close command")
        assert not console.input.tracking
        hs.button("trigger", 0.0)
        wait_for(lambda: not console.input.gripper_closed, 20, "the trigger released")
        hs.button("squeeze", 1.0)
        wait_for(lambda: console.input.tracking, 20, "tracking on (grip held)")
        assert not console.input.gripper_closed
        hs.button("squeeze", 0.0)
        wait_for(lambda: not console.input.tracking, 20, "tracking off")
    finally:
        page.close()
        console.stop()
