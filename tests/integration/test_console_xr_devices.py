"""The headset page with runtimes other than test_console_xr.py's Quest 3: an older Meta
headset (its own controller model in iwer), a runtime that rejects the question whether
it supports VR instead of answering it, and a runtime without the "local-floor"
reference space. There the page falls back to "local" (origin at the eyes) and lifts its
poses by the eye height it assumes, 1.6 m; iwer puts its local origin at its default
headset height, 1.6 m over the floor, so the poses arrive where the headset holds them
(without the lift they would be 1.6 m low; without the fallback the page would not
enter)."""

from __future__ import annotations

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
    [("IWER.oculusQuest1", "local-floor"), (WITHOUT_FLOOR, "local")],
    ids=["quest-1", "no-local-floor"],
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
