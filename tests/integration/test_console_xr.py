"""The headset page (/xr) in headless chromium with Meta's WebXR emulator (iwer): the
head and the controller reach the pipeline, the arm follows, a turned head drops alpha,
the link survives drops and refuses zeros, TLS, the token. (The experiment trial in the
headset is in test_console_xr_experiment.py, with a console of its own.)"""

from __future__ import annotations

import math
import time
import urllib.error
import urllib.request
from collections import deque
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig
from adaptive_autonomy.console.xr import FRAME_VALUES
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.pipeline import Command, Sample
from adaptive_autonomy.quaternion import look_rotation
from adaptive_autonomy.sim.scene import FINGER_OPEN
from adaptive_autonomy.watchdog import WatchdogConfig

from .browser import SLOW_PAGE_S, wait_for
from .xr import Headset, open_xr, require_iwer


@pytest.fixture(scope="module")
def live(chromium: Any) -> Any:
    require_iwer()
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    page = open_xr(chromium, console.xr_url)
    wait_for(lambda: console.input.head is not None, 60, "the first XR frame")
    try:
        yield console, page, Headset(page, console)
    finally:
        page.close()
        console.stop()


def _same_rotation(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return bool(min(np.max(np.abs(a - b)), np.max(np.abs(a + b))) <= tol)


def _near_pose(console: Any, expected: Pose, tol: float = 1e-6) -> bool:
    s = console.sample
    return (
        s is not None
        and bool(np.max(np.abs(s.head.position - expected.position)) <= tol)
        and _same_rotation(s.head.wxyz, expected.wxyz, tol)
    )


def test_the_head_pose_reaches_the_pipeline_after_the_documented_conversion(live: Any) -> None:
    console, _page, hs = live
    assert console.controller_id is not None and console.controller_id < 0  # the headset
    aim = np.array([0.55, 0.05, 0.1])
    for eye in ((-0.35, -0.65, 0.9), (-0.2, -0.8, 0.75)):
        hs.head(Pose(np.array(eye), look_rotation(aim - np.array(eye))))
        p, q = hs.emulated()  # as the emulator holds it (float32)
        expected = console.placement.from_page(p, q)
        wait_for(lambda e=expected: _near_pose(console, e), 20, "the head in the pipeline")
        s = console.sample
        assert np.max(np.abs(s.head.position - expected.position)) <= 1e-6
        assert _same_rotation(s.head.wxyz, expected.wxyz, 1e-6)


def test_grip_enables_tracking_the_arm_follows_the_controller_and_the_trigger_closes(
    live: Any,
) -> None:
    console, _page, hs = live
    with console.lock:
        tcp = console.cell.robot_state().gripper
    start = tcp.position.copy()
    hs.head(Pose(np.array([-0.3, -0.7, 0.85]), look_rotation(start - np.array([-0.3, -0.7, 0.85]))))
    hs.controller(Pose(start + np.array([0.08, 0.0, 0.0]), tcp.wxyz))
    wait_for(lambda: console.input.proxy is not None, 20, "the controller")
    time.sleep(1.0)
    with console.lock:  # not tracking yet: the arm holds
        assert np.linalg.norm(console.cell.tcp_position() - start) < 0.01
        assert not console.input.tracking
    # The proxy is the controller's pose after the conversion.
    p, q = hs.emulated("__iwer.controllers.right")
    want = console.placement.from_page(p, q)
    assert np.max(np.abs(console.input.proxy.position - want.position)) < 1e-6
    hs.button("squeeze", 1.0)
    wait_for(lambda: console.input.tracking, 20, "tracking on (grip held)")
    path = [start + np.array(d) for d in ((0.08, 0.0, 0.0), (0.08, 0.08, 0.0),
                                          (0.0, 0.08, 0.06), (0.0, 0.0, 0.0))]  # fmt: skip
    errors = []
    for point in path:
        hs.controller(Pose(point, tcp.wxyz))

        def err(pt: np.ndarray = point) -> float:
            with console.lock:
                return float(np.linalg.norm(console.cell.tcp_position() - pt))

        wait_for(lambda e=err: e() < 0.01, 30, f"the arm at {point}")
        time.sleep(0.5)
        errors.append(err())
    assert max(errors) < 0.01, errors

    def opening() -> float:
        with console.lock:
            return float(console.cell.state().opening)

    hs.button("trigger", 1.0)
    wait_for(lambda: console.command.gripper_closed, 20, "the trigger's close command")
    wait_for(lambda: opening() < 0.3 * FINGER_OPEN, 20, "the fingers to close")
    hs.button("trigger", 0.0)
    wait_for(lambda: opening() > 0.8 * FINGER_OPEN, 20, "the fingers to open")
    hs.button("squeeze", 0.0)
    wait_for(lambda: not console.input.tracking, 20, "tracking off (grip released)")
    held = console.cell.tcp_position().copy()
    hs.controller(Pose(start + np.array([0.1, 0.0, 0.0]), tcp.wxyz))
    time.sleep(1.0)
    with console.lock:
        assert np.linalg.norm(console.cell.tcp_position() - held) < 2e-3


def test_turning_the_head_away_drops_alpha_and_slows_the_arm(live: Any) -> None:
    console, _page, hs = live
    assert console.on_button(console.controller_id, "mode", "I")
    with console.lock:
        cup = console.cell.cup_pose().position.copy()
        tcp = console.cell.robot_state().gripper
    eye = np.array([-0.3, -0.7, 0.85])
    hs.head(Pose(eye, look_rotation(cup - eye)))
    hs.controller(Pose(cup - np.array([0.12, 0.0, 0.0]), tcp.wxyz))
    hs.button("squeeze", 1.0)

    def focused() -> bool:  # the command's own speed: input.tracking may be a step ahead
        c = console.command
        return c is not None and c.user.alpha > 0.8 and c.speed > 0.9

    wait_for(focused, 30, "a high alpha and full speed while the head looks at the work")
    forward = (cup - eye) / np.linalg.norm(cup - eye)
    away = np.cross(forward, [0.0, 0.0, 1.0])  # 90 degrees to the side
    steps: deque[str] = deque(maxlen=40)  # what the pipeline saw, for a failure's message

    def seen(s: Sample, c: Command, _robot: Any) -> None:
        angle = math.degrees(math.acos(np.clip(np.dot(s.head.forward(), away), -1.0, 1.0)))
        steps.append(
            f"t={s.t:.3f} {c.mode.value} alpha={c.user.alpha:.3f} speed={c.speed:.2f} "
            f"tracking={s.tracking} status={c.user.status!r} dropped={c.dropped} "
            f"head off 'away' by {angle:.0f} deg"
        )

    console.rollout.sample_listeners.append(seen)
    try:
        hs.head(Pose(eye, look_rotation(away)))
        wait_for(lambda: console.command.user.alpha < 0.5, 10, "alpha to drop")
        wait_for(lambda: console.command.speed < 0.45, 10, "the arm to slow")
    except AssertionError as e:
        raise AssertionError(f"{e}; the last steps:\n" + "\n".join(steps)) from None
    finally:
        console.rollout.sample_listeners.remove(seen)
    hs.head(Pose(eye, look_rotation(cup - eye)))
    hs.button("squeeze", 0.0)
    console.on_button(console.controller_id, "mode", "D")


def test_a_dropped_link_reconnects_and_control_comes_back(live: Any) -> None:
    console, page, _hs = live
    xr_id = console.controller_id
    before = page.evaluate("__aaXr.reconnects")
    console._xr.drop()  # the network drops the connection (no close frame)
    wait_for(lambda: page.evaluate("__aaXr.reconnects") > before, 30, "the page to notice")
    wait_for(lambda: page.evaluate("__aaXr.connected"), 30, "the page to reconnect")
    wait_for(lambda: console.controller_id == xr_id, 20, "the same headset back in control")
    t = time.monotonic()
    wait_for(lambda: console.input.last_at > t, 20, "fresh frames again")
    # The round trip is shown in the headset's page and in the console's state.
    wait_for(lambda: page.evaluate("__aaXr.rtt") is not None, 20, "a round trip")
    wait_for(lambda: console.xr_clients[xr_id].rtt_ms is not None, 20, "the round trip reported")
    assert "round trip" in page.inner_text("#link")


def test_all_zero_and_non_finite_poses_are_rejected(live: Any) -> None:
    console, page, hs = live
    with console.lock:
        head = console.input.head
    ignored = console.ignored_inputs
    for values in ("0", "NaN"):
        page.evaluate(
            f"""() => {{ const b = new Float64Array({FRAME_VALUES});
                b[0] = 1; b[1] = 1e9; b[2] = performance.timeOrigin + performance.now();
                b[3] = 3; for (let i = 4; i < 18; i++) b[i] = {values};
                __aaXr.ws.send(b.buffer); }}"""
        )
    wait_for(lambda: console.ignored_inputs >= ignored + 4, 20, "both poses of both frames refused")
    # The page hears why, in its state: on the page and on the headset's panel.
    # (Each frame's refusal is told as it comes: wait for both frames', not the first.)
    wait_for(
        lambda: (page.evaluate("__aaXr.rejected") or {}).get("count", 0) >= 4, 20, "the page told"
    )
    told = page.evaluate("__aaXr.rejected")
    assert told["count"] >= 4 and "pose" in told["why"], told
    assert "refused this headset's input" in page.inner_text("#notice")
    with console.lock:
        now = console.input.head
    assert now is not None and head is not None
    assert np.all(np.isfinite(now.position)) and np.linalg.norm(now.position) > 0.1
    # An emulated headset at the exact origin with no rotation (a tracking dropout).
    hs.page.evaluate("__iwer.position.set(0, 0, 0)")
    time.sleep(1.0)
    with console.lock:
        assert np.linalg.norm(console.input.head.position) > 0.1
    hs.head(Pose(np.array([-0.3, -0.7, 0.85]), look_rotation(np.array([1.0, 0.7, -0.5]))))


def test_lost_tracking_holds_the_arm(live: Any) -> None:
    console, page, _hs = live
    # The page sends frames without a head pose: no fresh input, the watchdog stops.
    page.evaluate("__aaXr.dropHead = true")
    try:
        wait_for(lambda: console.rollout.watchdog.stale, 20, "the watchdog to stop the arm")
    finally:
        page.evaluate("__aaXr.dropHead = false")
    wait_for(lambda: not console.rollout.watchdog.stale, 20, "fresh input again")


def test_a_tracked_hand_is_the_proxy_and_a_pinch_holds_tracking(live: Any) -> None:
    """A headset without controllers (hand tracking): the right hand's ray is the proxy,
    a pinch held is Tracking."""
    console, page, hs = live
    page.evaluate("__iwer.primaryInputMode = 'hand'")
    try:
        with console.lock:
            g = console.cell.robot_state().gripper
        a = Pose(g.position + np.array([0.05, 0.0, 0.0]), g.wxyz)
        hs._set("__iwer.hands.right", a)

        def proxy_at_rest() -> tuple[np.ndarray] | None:
            p1 = console.input.proxy.position.copy()
            time.sleep(0.5)
            p2 = console.input.proxy.position.copy()
            return (p2,) if np.allclose(p1, p2, atol=1e-9) else None

        (first,) = wait_for(proxy_at_rest, 20, "the hand's proxy")
        b = Pose(a.position + np.array([0.0, 0.1, 0.05]), g.wxyz)
        hs._set("__iwer.hands.right", b)
        wait_for(lambda: np.linalg.norm(console.input.proxy.position - first) > 0.05, 20,
                 "the proxy to follow the hand")  # fmt: skip
        (second,) = wait_for(proxy_at_rest, 20, "the hand at rest")
        np.testing.assert_allclose(second - first, b.position - a.position, atol=1e-4)
        assert not console.input.tracking
        page.evaluate("__iwer.hands.right.updatePinchValue(1)")
        wait_for(lambda: console.input.tracking, 20, "a pinch to hold tracking")
        page.evaluate("__iwer.hands.right.updatePinchValue(0)")
        wait_for(lambda: not console.input.tracking, 20, "tracking off on release")
    finally:
        page.evaluate("__iwer.primaryInputMode = 'controller'")


def test_the_console_prints_both_urls(live: Any) -> None:
    console, _, _ = live
    assert console.xr_url.endswith("/xr") and console.url.endswith("/")
    assert console.xr_url.rsplit("/", 1)[0] == console.url.rstrip("/")


def test_the_xr_page_over_tls_is_a_secure_context(chromium: Any) -> None:
    require_iwer()
    cfg = ConsoleConfig(port=0, tls_self_signed=True, seed=4)
    console = Console(cfg).start()
    context = chromium.new_context(ignore_https_errors=True)
    try:
        assert console.xr_url.startswith("https://") and console.fingerprint
        page = open_xr(context, console.xr_url, enter=False)
        assert page.evaluate("window.isSecureContext") is True
        assert page.evaluate("location.protocol") == "https:"
    finally:
        context.close()
        console.stop()


def test_xr_without_the_token_is_refused(chromium: Any) -> None:
    require_iwer()
    console = Console(ConsoleConfig(port=0, token="a-test-token-0123456789", seed=5)).start()
    try:
        base = f"http://127.0.0.1:{console.port}"
        for path in ("/xr", "/xr/static/xr.js", "/xr/ws"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(base + path, timeout=10)
            assert err.value.code == 403
            err.value.close()
        page = open_xr(chromium, console.xr_url, enter=False)  # with the token: served
        assert page.evaluate("__aaXr.hello.id") < 0
        page.close()
    finally:
        console.stop()
    assert math.isfinite(console.port)
