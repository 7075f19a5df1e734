"""The console in a real browser: Debian's chromium driven by playwright.

The page, the camera as the head, the proxy gizmo, the buttons, a watcher, the token,
and one experiment trial end to end.
"""

from __future__ import annotations

import csv
import math
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest

pytest.importorskip("mujoco")
viser = pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig  # noqa: E402
from adaptive_autonomy.frames import from_opencv_camera  # noqa: E402
from adaptive_autonomy.sim.scene import FINGER_OPEN  # noqa: E402

from .browser import (  # noqa: E402
    ARTIFACTS,
    browser,
    canvas_box,
    not_blank,
    open_console,
    project,
    require_browser,
    wait_for,
)

LOCAL_SCHEMES = ("data", "about", "chrome")


@pytest.fixture(scope="module")
def chromium() -> Any:
    require_browser()
    with browser() as b:
        yield b


@pytest.fixture(scope="module")
def live(chromium: Any) -> Any:
    console = Console(ConsoleConfig(port=0, mode="D", seed=3)).start()
    requests: list[str] = []
    page = open_console(chromium, console.url, requests)
    wait_for(lambda: console.controller_id is not None, 60, "the page to connect")
    wait_for(lambda: console.input.head is not None, 60, "the first camera report")
    try:
        yield console, page, requests
    finally:
        page.close()
        console.stop()


def _controller(console: Console) -> Any:
    return console.clients()[console.controller_id].client  # type: ignore[index]


def _show_gizmo(console: Console, axis_dir: np.ndarray) -> Any:
    """Point the controller's camera at the gizmo from a side square to ``axis_dir`` (so
    that arrow is seen at full length) and wait until the browser reports it."""
    client = _controller(console)
    p = console.input.proxy.position  # type: ignore[union-attr]
    a = axis_dir / np.linalg.norm(axis_dir)
    for cand in ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0)):
        v = np.asarray(cand) - (np.asarray(cand) @ a) * a
        if np.linalg.norm(v) > 0.7:
            break
    v /= np.linalg.norm(v)
    up = np.array([0.0, 0.0, 1.0]) - (a[2] * a) - (v[2] * v)
    up = up / np.linalg.norm(up) if np.linalg.norm(up) > 0.3 else np.zeros(3)
    eye = p + 0.9 * v + 0.3 * up
    client.camera.position = tuple(eye)
    client.camera.look_at = tuple(p)
    wait_for(
        lambda: (
            np.allclose(client.camera.position, eye, atol=1e-3)
            and np.allclose(client.camera.look_at, p, atol=1e-3)
        ),
        30,
        "the browser to report the camera",
    )
    time.sleep(0.5)  # a few frames so the gizmo is drawn where the camera now sees it
    return client


def drag_axis(page: Any, console: Console, axis: int, metres: float) -> None:
    """Drag the proxy gizmo along one of its arrows by about ``metres``."""
    from adaptive_autonomy.console.views import GIZMO_SCALE

    proxy = console.input.proxy
    assert proxy is not None
    direction = _axes(proxy.wxyz)[:, axis]
    client = _show_gizmo(console, direction)
    grab = proxy.position + 0.75 * GIZMO_SCALE * direction
    to = grab + metres * direction
    box = canvas_box(page)
    a, b = project(client.camera, grab, box), project(client.camera, to, box)
    page.mouse.move(*a)
    page.mouse.down()
    page.mouse.move(*b, steps=12)
    page.mouse.up()


def _axes(wxyz: np.ndarray) -> np.ndarray:
    """The columns are the pose's x, y, z axes in the world."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = wxyz.tolist()
    return Rotation.from_quat([x, y, z, w]).as_matrix()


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
    client = _controller(console)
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
    time.sleep(0.5)  # let the orbit settle
    with console.lock:
        head = console.sample.head  # type: ignore[union-attr]
        expected = from_opencv_camera(client.camera.position, client.camera.wxyz)
    np.testing.assert_allclose(head.position, expected.position, atol=1e-9)
    # The head's forward axis (+x) is where the camera looks.
    look = client.camera.look_at - client.camera.position
    cos = float(head.forward() @ look / np.linalg.norm(look))
    assert cos > 0.999


def test_tracking_gates_the_arm_and_the_gizmo_drives_it(live: Any) -> None:
    console, page, _ = live
    cell = console.cell
    checkbox = page.locator("input[type=checkbox]:visible").first
    # Tracking off: the arm holds whatever the proxy does.
    assert console.input.tracking is False
    drag_axis(page, console, 0, 0.15)
    wait_for(lambda: console.command.hold_reason == "tracking off", 10, "a hold")  # type: ignore[union-attr]
    still = cell.tcp_position().copy()
    time.sleep(0.6)
    assert np.linalg.norm(cell.tcp_position() - still) < 2e-3
    gap = float(np.linalg.norm(cell.tcp_position() - console.input.proxy.position))  # type: ignore[union-attr]
    assert gap > 0.1, "the drag did not move the proxy"

    def near() -> bool:
        p = console.input.proxy.position  # type: ignore[union-attr]
        return bool(np.linalg.norm(cell.tcp_position() - p) < 0.01)

    # Tracking on: the arm goes to the proxy (mode D: target = proxy pose) ...
    checkbox.click()
    wait_for(lambda: console.input.tracking, 10, "tracking to turn on")
    wait_for(near, 30, "the arm to reach the proxy")
    # ... and follows it while it is dragged.
    start = cell.tcp_position().copy()
    drag_axis(page, console, 1, 0.12)
    wait_for(lambda: np.linalg.norm(cell.tcp_position() - start) > 0.1, 30, "the arm to follow")
    wait_for(near, 30, "the arm to reach the dragged proxy")
    # The gripper button closes and opens the fingers.
    page.get_by_role("button", name="Close gripper").click()
    wait_for(lambda: console.command.gripper_closed, 10, "the close command")  # type: ignore[union-attr]
    wait_for(lambda: cell.state().opening < 0.3 * FINGER_OPEN, 10, "the fingers to close")
    page.get_by_role("button", name="Open gripper").click()
    wait_for(lambda: cell.state().opening > 0.8 * FINGER_OPEN, 10, "the fingers to open")
    # Tracking off again: the arm stops following.
    checkbox.click()
    wait_for(lambda: not console.input.tracking, 10, "tracking to turn off")
    held = cell.tcp_position().copy()
    drag_axis(page, console, 0, -0.1)
    time.sleep(1.0)
    assert np.linalg.norm(cell.tcp_position() - held) < 2e-3


def test_the_mode_control_switches_to_shared_and_back(live: Any) -> None:
    console, page, _ = live
    for mode in ("S", "D"):
        page.get_by_role("combobox").first.click()
        page.get_by_role("option", name=mode, exact=True).click()
        wait_for(lambda m=mode: console.pipeline.mode.value == m, 10, f"mode {mode}")
        wait_for(lambda m=mode: console.command.mode.value == m, 10, f"a mode-{mode} command")  # type: ignore[union-attr]
        if mode == "S":
            assert console.command.shared is not None  # type: ignore[union-attr]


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
        assert console.input.head is head, "a watcher's camera moved the head"
        watcher = next(k for k in console.clients() if k != first)
        assert console.on_button(watcher, "tracking", True) is False
        assert console.input.tracking is False
    finally:
        other.close()
    wait_for(lambda: len(console.clients()) == 1, 30, "the watcher to leave")
    assert console.controller_id == first


def test_a_wrong_or_missing_token_is_refused(chromium: Any) -> None:
    token = "s3cret-token-for-test"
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


def _drive_to(page: Any, console: Console, goal: np.ndarray, tol: float = 0.012) -> None:
    """Drag the gizmo axis by axis until the proxy is within ``tol`` of ``goal``."""
    for _ in range(12):
        proxy = console.input.proxy
        assert proxy is not None
        err = goal - proxy.position
        if np.linalg.norm(err) < tol:
            return
        local = _axes(proxy.wxyz).T @ err
        axis = int(np.argmax(np.abs(local)))
        drag_axis(page, console, axis, float(local[axis]))
        time.sleep(0.3)
    raise AssertionError(f"could not drive the proxy to {goal}: at {console.input.proxy}")


def test_one_experiment_trial_end_to_end(chromium: Any, tmp_path: Path) -> None:
    from adaptive_autonomy.cli import main

    results = tmp_path / "results"
    # Seed 17 plans a distractor trial in mode I first for subject "p01" (checked below).
    cfg = ConsoleConfig(
        port=0, experiment=True, trials=1, seed=17, results=str(results), time_limit_s=90.0
    )
    console = Console(cfg).start()
    try:
        page = open_console(chromium, console.url)
        wait_for(lambda: console.controller_id is not None, 60, "the page to connect")
        exp = console.experiment
        # The condition is never shown: no mode control, no read-out of alpha.
        assert page.get_by_text("Mode", exact=True).count() == 0
        assert "alpha" not in page.inner_text("body")
        page.get_by_role("textbox").first.fill("p01")
        page.get_by_role("button", name="Start experiment").click()
        wait_for(lambda: exp.state == "ready", 20, "the first trial")
        spec = exp.spec
        assert spec.condition == "1I", "seed 17 no longer plans a 1I trial first"
        page.get_by_role("button", name="Start trial").click()
        wait_for(lambda: exp.state == "running", 20, "the trial to start")
        page.locator("input[type=checkbox]:visible").first.click()
        wait_for(lambda: console.input.tracking, 10, "tracking on")
        # The bell: a real sound element that plays, a banner, the sphere.
        wait_for(lambda: exp.rung_at is not None, 30, "the bell")
        audio = page.locator("audio[data-bell]")
        wait_for(lambda: audio.count() == 1, 20, "the bell's audio element")
        # It played (or is playing): some of it has been heard, without a media error.
        played = (
            "() => { const a = document.querySelector('audio[data-bell]');"
            " return a !== null && a.error === null && a.played.length > 0"
            " && a.played.end(0) > 0.1; }"
        )
        wait_for(lambda: page.evaluate(played), 20, "the bell to play")
        assert page.get_by_text("Bell!").count() >= 1
        page.get_by_role("button", name=spec.distraction.colour, exact=True).click()
        wait_for(lambda: exp.answered_at is not None, 10, "the colour answer")
        # Look at the cup and drive the proxy there: the arm follows and the trial ends.
        cup = console.cell.cup_pose().position.copy()
        client = _controller(console)
        client.camera.look_at = tuple(cup)  # a focused operator looks at the cup first
        _drive_to(page, console, cup - np.array([0.15, 0.0, 0.0]), tol=0.03)  # behind it
        _drive_to(page, console, cup)  # then in along the gripper's approach (+x)
        client.camera.look_at = tuple(cup)
        wait_for(lambda: exp.state == "questions", 60, "the trial to end")
        assert exp.success
        for label, value in (("Q1", "4"), ("Q2", "5")):
            page.get_by_text(label, exact=False).first.wait_for()
            select = page.get_by_role("combobox").nth(0 if label == "Q1" else 1)
            select.click()
            page.get_by_role("option", name=value, exact=True).click()
        page.get_by_role("button", name="Submit answers").click()
        wait_for(lambda: exp.state == "done", 20, "the experiment to finish")
        wait_for(lambda: page.get_by_text("All 1 trials done").count() > 0, 20, "the thanks")
    finally:
        console.stop()
    with (results / "trials.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1
    row = rows[0]
    assert row["subject"] == "p01" and row["variant"] == "console" and row["operator"] == "human"
    assert row["q1_ease"] == "4" and row["q2_quality"] == "5"
    assert row["condition"] == spec.condition and row["success"] == "1"
    assert row["colour_answer"] == spec.distraction.colour == row["distractor_colour"]
    assert 0 < float(row["completion_time_s"]) < 90
    assert math.isfinite(float(row["distracted_path_m"]))
    assert (results / "samples.csv").stat().st_size > 0
    assert main(["analyze", str(results), "--no-figures"]) == 0
