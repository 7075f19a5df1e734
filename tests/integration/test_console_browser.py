"""The console in a real browser: Debian's chromium driven by playwright.

The page, the camera as the head, the proxy gizmo, the buttons, a watcher, the token
(the experiment trial is in test_console_experiment.py, away from this module's live
console, whose loop would share the process with it).
"""

from __future__ import annotations

import time
import urllib.error
import urllib.request
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest

pytest.importorskip("mujoco")
viser = pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig  # noqa: E402
from adaptive_autonomy.frames import from_opencv_camera  # noqa: E402
from adaptive_autonomy.sim.scene import FINGER_OPEN  # noqa: E402
from adaptive_autonomy.watchdog import WatchdogConfig  # noqa: E402

from .browser import (  # noqa: E402
    ARTIFACTS,
    SLOW_PAGE_S,
    controller,
    drag_axis,
    not_blank,
    open_console,
    wait_for,
)

LOCAL_SCHEMES = ("data", "about", "chrome")


@pytest.fixture(scope="module")
def live(chromium: Any) -> Any:
    cfg = ConsoleConfig(port=0, mode="D", seed=3, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    console = Console(cfg).start()
    requests: list[str] = []
    page = open_console(chromium, console.url, requests)
    wait_for(lambda: console.controller_id is not None, 60, "the page to connect")
    wait_for(lambda: console.input.head is not None, 60, "the first camera report")
    try:
        yield console, page, requests
    finally:
        page.close()
        console.stop()


def _host_ok(url: str) -> bool:
    parts = urlsplit(url)
    if parts.scheme in LOCAL_SCHEMES:
        return True
    if parts.scheme == "blob":
        return urlsplit(parts.path).hostname == "127.0.0.1"
    return parts.hostname == "127.0.0.1"


def test_page_loads_from_loopback_only_and_renders(live: Any) -> None:
    _, page, requests = live
    time.sleep(2.0)  # a few frames of the arm
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "console-test.png"
    page.screenshot(path=str(shot))
    assert not_blank(shot), "the console's screenshot is blank"
    assert requests, "the browser made no requests"
    assert any(u.startswith("ws://127.0.0.1") for u in requests), requests
    outside = [u for u in requests if not _host_ok(u)]
    assert outside == [], f"requests left 127.0.0.1: {outside}"
    # The page shows the arm's controls and the live read-out.
    assert page.get_by_text("In control").count() == 1
    wait_for(lambda: page.get_by_text("alpha").count() > 0, 20, "the read-out")


def test_moving_the_camera_changes_the_head_the_pipeline_receives(live: Any) -> None:
    console, page, _ = live
    client = controller(console)
    before = console.sample.head.position.copy()  # type: ignore[union-attr]
    page.mouse.move(250, 650)
    page.mouse.down()
    page.mouse.move(420, 560, steps=15)
    page.mouse.up()
    wait_for(
        lambda: np.linalg.norm(console.sample.head.position - before) > 0.05,  # type: ignore[union-attr]
        30,
        "the head pose to follow the camera",
    )

    seen: list[Any] = []

    def caught_up() -> bool:  # the orbit's damping moves the camera on for a while
        with console.lock:
            head = console.sample.head  # type: ignore[union-attr]
            expected = from_opencv_camera(client.camera.position, client.camera.wxyz)
            look = client.camera.look_at - client.camera.position
        seen[:] = [head, expected, look]
        return bool(np.allclose(head.position, expected.position, rtol=0.0, atol=1e-9))

    wait_for(caught_up, 30, "the pipeline's head to be the camera's latest pose")
    head, expected, look = seen
    np.testing.assert_allclose(head.position, expected.position, atol=1e-9)
    # The head's forward axis (+x) is where the camera looks.
    cos = float(head.forward() @ look / np.linalg.norm(look))
    assert cos > 0.999


def test_tracking_gates_the_arm_and_the_gizmo_drives_it(live: Any) -> None:
    console, page, _ = live
    cell = console.cell

    def tcp() -> np.ndarray:  # read under the lock: the console's loop steps the cell
        with console.lock:
            return cell.tcp_position().copy()

    def opening() -> float:
        with console.lock:
            return float(cell.state().opening)

    checkbox = page.locator("input[type=checkbox]:visible").first
    # Tracking off: the arm holds whatever the proxy does.
    assert console.input.tracking is False
    drag_axis(page, console, 0, 0.15)
    wait_for(lambda: console.command.hold_reason == "tracking off", 10, "a hold")  # type: ignore[union-attr]
    still = tcp()
    time.sleep(0.6)
    assert np.linalg.norm(tcp() - still) < 2e-3
    gap = float(np.linalg.norm(tcp() - console.input.proxy.position))  # type: ignore[union-attr]
    assert gap > 0.1, "the drag did not move the proxy"

    def near() -> bool:
        p = console.input.proxy.position  # type: ignore[union-attr]
        return bool(np.linalg.norm(tcp() - p) < 0.01)

    # Tracking on: the arm goes to the proxy (mode D: target = proxy pose) ...
    checkbox.click()
    wait_for(lambda: console.input.tracking, 10, "tracking to turn on")
    wait_for(near, 30, "the arm to reach the proxy")
    # ... and follows it while it is dragged.
    start = tcp()
    drag_axis(page, console, 1, 0.12)
    wait_for(lambda: np.linalg.norm(tcp() - start) > 0.1, 30, "the arm to follow")
    wait_for(near, 30, "the arm to reach the dragged proxy")
    # The gripper button closes and opens the fingers.
    page.get_by_role("button", name="Close gripper").click()
    wait_for(lambda: console.command.gripper_closed, 10, "the close command")  # type: ignore[union-attr]
    wait_for(lambda: opening() < 0.3 * FINGER_OPEN, 10, "the fingers to close")
    page.get_by_role("button", name="Open gripper").click()
    wait_for(lambda: opening() > 0.8 * FINGER_OPEN, 10, "the fingers to open")
    # Tracking off again: the arm stops following.
    checkbox.click()
    wait_for(lambda: not console.input.tracking, 10, "tracking to turn off")
    held = tcp()
    drag_axis(page, console, 0, -0.1)
    time.sleep(1.0)
    assert np.linalg.norm(tcp() - held) < 2e-3


def test_the_page_keeps_itself_fresh_and_a_frozen_page_stops_the_arm(live: Any) -> None:
    console, page, _ = live
    # Nobody touches the page: its heartbeat alone keeps the input fresh.
    wait_for(lambda: not console.rollout.watchdog.stale, 20, "fresh input")
    ages = []
    for _ in range(40):
        ages.append(time.monotonic() - console.input.last_at)
        time.sleep(0.05)
    assert max(ages) < SLOW_PAGE_S, ages
    # The page freezes (its main thread busy for 4 s): no heartbeat, stale input, stop.
    page.evaluate(
        "() => { setTimeout(() => { const t = Date.now(); while (Date.now() - t < 4000); }, 0); }"
    )
    wait_for(lambda: console.rollout.watchdog.stale, 4, "stale input")
    assert console.rollout.applied_speed < 1.0
    wait_for(lambda: console.rollout.applied_speed == 0.0, 3, "the controlled stop")
    # It thaws: fresh input again.
    wait_for(lambda: not console.rollout.watchdog.stale, 20, "fresh input after the freeze")


def test_the_share_tunnel_request_is_refused_on_the_server(live: Any, caplog: Any) -> None:
    console, page, _ = live
    with caplog.at_level("WARNING", logger="adaptive_autonomy.console"):
        # What viser's share button sends (the button is hidden; the message is not).
        page.evaluate("() => window.__viserMutable.sendMessage({type: 'ShareUrlRequest'})")
        wait_for(
            lambda: any("share URL" in r.getMessage() for r in caplog.records), 20, "the refusal"
        )
    assert console.server._share_tunnel is None


def test_a_page_of_another_site_cannot_open_the_websocket(live: Any, chromium: Any) -> None:
    console, _, _ = live
    before = console._gate.refused
    other = chromium.new_page()
    try:
        other.set_content("<html><body>another site</body></html>")  # origin: not ours
        opened = other.evaluate(
            """port => new Promise(res => {
                 const ws = new WebSocket(`ws://127.0.0.1:${port}/`);
                 ws.onopen = () => res(true);
                 ws.onerror = () => res(false);
                 setTimeout(() => res(null), 10000);
               })""",
            console.port,
        )
    finally:
        other.close()
    assert opened is False
    assert console._gate.refused > before


def test_the_mode_control_switches_to_shared_and_back(live: Any) -> None:
    console, page, _ = live
    for mode in ("S", "D"):
        page.get_by_role("combobox").first.click()
        page.get_by_role("option", name=mode, exact=True).click()
        wait_for(lambda m=mode: console.pipeline.mode.value == m, 10, f"mode {mode}")
        wait_for(lambda m=mode: console.command.mode.value == m, 10, f"a mode-{mode} command")  # type: ignore[union-attr]
        if mode == "S":
            assert console.command.shared is not None  # type: ignore[union-attr]
            # The autonomy's side in the read-out: its cup, its alpha, the shared speed.
            wait_for(lambda: page.get_by_text("autonomy: cup").count() > 0, 20, "mode S text")
            assert page.get_by_text("shared speed", exact=False).count() > 0


def test_a_second_client_watches_and_cannot_take_control(live: Any, chromium: Any) -> None:
    console, _, _ = live
    first = console.controller_id
    head = console.input.head
    other = open_console(chromium, console.url)
    try:
        wait_for(lambda: len(console.clients()) == 2, 60, "the second client")
        wait_for(lambda: other.get_by_text("Watching").count() > 0, 30, "the watcher's notice")
        assert console.controller_id == first
        assert other.get_by_text("Tracking", exact=True).count() == 0  # no tracking button
        assert other.get_by_role("button", name="Close gripper").count() == 0
        other.mouse.move(300, 600)
        other.mouse.down()
        other.mouse.move(500, 500, steps=10)
        other.mouse.up()
        time.sleep(1.0)
        # (The controller's page resends its camera as a heartbeat: the same pose.)
        np.testing.assert_allclose(console.input.head.position, head.position, atol=1e-9)
        watcher = next(k for k in console.clients() if k != first)
        assert console.on_button(watcher, "tracking", True) is False
        assert console.input.tracking is False
    finally:
        other.close()
    wait_for(lambda: len(console.clients()) == 1, 30, "the watcher to leave")
    assert console.controller_id == first


def test_the_view_starts_aligned_resets_and_stays_above_the_table(chromium: Any) -> None:
    cfg = ConsoleConfig(port=0, mode="I", seed=6, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S))
    with Console(cfg) as console:
        page = open_console(chromium, console.url)
        try:
            wait_for(lambda: console.input.head is not None, 60, "the first camera report")
            # Untouched, head and hand agree: alpha begins high (the view starts on the
            # proxy's ray), and the read-out names the preset.
            wait_for(lambda: console.command is not None and console.sample is not None
                     and console.sample.head is console.input.head, 30, "a command")  # fmt: skip
            assert console.command.user.alpha > 0.9, console.command.user  # type: ignore[union-attr]
            wait_for(lambda: page.get_by_text("preset recommended").count() > 0, 20, "preset")
            assert page.get_by_text("arrows", exact=False).count() > 0  # the hints
            # The controls sit above the read-out, whose height changes as it runs.
            reset = page.get_by_role("button", name="Reset view").bounding_box()
            readout = page.get_by_text("preset recommended").first.bounding_box()
            assert reset is not None and readout is not None
            assert reset["y"] + reset["height"] <= readout["y"], (reset, readout)
            client = controller(console)
            start = np.asarray(console.start_view[0])
            # Orbit under the table: the console lifts the camera back above it.
            client.camera.position = (0.3, -1.0, -0.4)
            top = float(console.cell.config.scene.table_top)
            wait_for(lambda: client.camera.position[2] >= top + 0.04, 20, "the camera lifted")
            client.camera.position = (1.5, 1.5, 2.0)
            wait_for(lambda: np.linalg.norm(client.camera.position - start) > 1.0, 20, "moved")
            page.get_by_role("button", name="Reset view").click()
            wait_for(lambda: np.allclose(client.camera.position, start, atol=1e-3), 20,
                     "the view back at the start")  # fmt: skip
        finally:
            page.close()


def test_a_wrong_or_missing_token_is_refused(chromium: Any) -> None:
    token = "s3cret-token-for-the-test"
    console = Console(ConsoleConfig(port=0, token=token)).start()
    try:
        base = f"http://127.0.0.1:{console.port}/"
        for url in (base, base + "?token=wrong-token-123"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(url, timeout=10)
            assert err.value.code == 403
            err.value.close()
        err.value.close()
        page = chromium.new_page()
        try:
            page.goto(base + "?token=nope-nope-nope")
            assert "403" in page.content()
            time.sleep(1.0)
            assert console.clients() == {}
            page.goto(console.url)  # the right token: a cookie, a redirect, the console
            page.wait_for_selector("canvas", timeout=90_000)
            wait_for(lambda: console.controller_id is not None, 60, "the client to connect")
            assert "token" not in page.url  # the token left the address bar
        finally:
            page.close()
        assert console._gate is not None and console._gate.refused >= 3
    finally:
        console.stop()
