"""Helpers for the console's real-browser tests: Debian's chromium through playwright."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..conftest import require_or_skip

#: Where tests leave screenshots (CI keeps the folder).
ARTIFACTS = Path(os.environ.get("AA_ARTIFACTS", Path(__file__).parents[2] / "artifacts"))
VIEWPORT = {"width": 1200, "height": 800}
#: The consoles' input age limit in these tests, [s]: headless chromium renders with
#: SwiftShader, whose frames take 150-400 ms here, so the page's 50 ms heartbeat comes
#: every 0.4 s or so (measured: median 415 ms, at most 560 ms). A page on a GPU keeps the
#: default 0.2 s.
SLOW_PAGE_S = 1.5
#: Playwright's wait for one action (a click, a fill), [ms]. Its 30 s default is too
#: short here when both cores are busy: a click was seen to be done and then to wait
#: over 30 s for the page's busy main thread to finish the frame.
ACTION_TIMEOUT_MS = 90_000


def require_browser() -> None:
    """Skip (or, in CI, fail) without chromium and playwright."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        require_or_skip(False, "python playwright is not installed (pip install playwright)")
    from ..headless import CHROMIUM, chromium_path

    require_or_skip(
        chromium_path() is not None,
        f"chromium not found at {CHROMIUM} (apt-get install -y chromium)",
    )


@contextmanager
def browser() -> Iterator[Any]:
    """A headless chromium that may play sound without a click (the bell test)."""
    from ..headless import headless_chromium

    with headless_chromium(["--autoplay-policy=no-user-gesture-required"]) as b:
        yield b


def wait_for(cond: Callable[[], Any], timeout: float = 30.0, what: str = "condition") -> Any:
    """Poll ``cond`` until it is truthy; fail with ``what`` after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def open_console(b: Any, url: str, requests: list[str] | None = None) -> Any:
    """A page on the console, loaded and connected (the canvas is there)."""
    page = b.new_page(viewport=VIEWPORT)
    page.set_default_timeout(ACTION_TIMEOUT_MS)
    if requests is not None:
        page.on("request", lambda r: requests.append(r.url))
        page.on("websocket", lambda w: requests.append(w.url))
    page.goto(url)
    page.wait_for_selector("canvas", timeout=90_000)
    return page


def project(camera: Any, point: Any, box: dict[str, float]) -> tuple[float, float]:
    """Page coordinates of a world point seen by a viser client's camera (OpenCV
    pinhole: x right, y down, looking along +z; ``fov`` is vertical) on a canvas whose
    bounding box is ``box``. (viser reports its render size, which it lowers when the
    frame rate drops: the canvas's CSS box is what the mouse uses.)"""
    w, x, y, z = (float(v) for v in camera.wxyz)
    r = Rotation.from_quat([x, y, z, w]).as_matrix()
    pc = r.T @ (np.asarray(point, dtype=np.float64) - camera.position)
    f = (box["height"] / 2) / np.tan(camera.fov / 2)
    return (
        float(box["x"] + box["width"] / 2 + f * pc[0] / pc[2]),
        float(box["y"] + box["height"] / 2 + f * pc[1] / pc[2]),
    )


def canvas_box(page: Any) -> dict[str, float]:
    """The bounding box of the page's 3D canvas."""
    box = page.locator("canvas").first.bounding_box()
    assert box is not None, "no canvas on the page"
    return dict(box)


def set_camera(client: Any, position: Any, look_at: Any, settle: Callable[[], bool]) -> None:
    """Move a client's camera from the server and wait until the browser reports it."""
    client.camera.position = tuple(position)
    client.camera.look_at = tuple(look_at)
    wait_for(settle, 30.0, "the browser to report the new camera")


def not_blank(png: Path) -> bool:
    """True when a screenshot has real content: many colours, not one flat fill."""
    from PIL import Image  # comes with matplotlib (the [study] extra)

    with Image.open(png) as im:
        rgb = np.asarray(im.convert("RGB"), dtype=np.uint8)
    colours = np.unique(rgb[::4, ::4].reshape(-1, 3), axis=0)
    return bool(rgb.std() > 10 and len(colours) > 200)


def controller(console: Any) -> Any:
    return console.clients()[console.controller_id].client  # type: ignore[index]


def show_gizmo(console: Any, axis_dir: np.ndarray) -> Any:
    """Point the controller's camera at the gizmo from a side square to ``axis_dir`` (so
    that arrow is seen at full length) and wait until the browser reports it."""
    client = controller(console)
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


def drag_axis(page: Any, console: Any, axis: int, metres: float, tries: int = 3) -> None:
    """Drag the proxy gizmo along one of its arrows by about ``metres``.

    A drag on a page that has not yet drawn a frame from the new camera grabs nothing
    (the gizmo's hit test uses the last frame's matrices; SwiftShader's frames take up
    to half a second, more when both cores are busy). So each try hovers and waits
    between the mouse's steps, then checks that the proxy moved; a try that grabbed
    nothing is made again from a fresh view, at most ``tries`` times."""
    from adaptive_autonomy.console.views import GIZMO_SCALE

    for _ in range(tries):
        proxy = console.input.proxy
        assert proxy is not None
        before = proxy.position.copy()
        direction = axes_of(proxy.wxyz)[:, axis]
        client = show_gizmo(console, direction)
        grab = before + 0.75 * GIZMO_SCALE * direction
        to = grab + metres * direction
        box = canvas_box(page)
        a, b = project(client.camera, grab, box), project(client.camera, to, box)
        page.mouse.move(*a)
        time.sleep(0.3)  # the hover reaches the gizmo in a frame
        page.mouse.down()
        time.sleep(0.2)
        for k in range(1, 13):
            page.mouse.move(a[0] + (b[0] - a[0]) * k / 12, a[1] + (b[1] - a[1]) * k / 12)
            time.sleep(0.03)
        page.mouse.up()

        def moved(before: np.ndarray = before) -> bool:
            now = console.input.proxy.position
            return bool(np.linalg.norm(now - before) > 0.3 * abs(metres))

        try:
            wait_for(moved, 5.0, "the proxy to move")
            return
        except AssertionError:
            continue
    raise AssertionError(f"{tries} drags of the gizmo's axis {axis} did not move the proxy")


def axes_of(wxyz: np.ndarray) -> np.ndarray:
    """The columns are the pose's x, y, z axes in the world."""
    w, x, y, z = wxyz.tolist()
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def drive_to(page: Any, console: Any, goal: np.ndarray, tol: float = 0.012) -> None:
    """Drag the gizmo axis by axis until the proxy is within ``tol`` of ``goal``."""
    for _ in range(12):
        proxy = console.input.proxy
        assert proxy is not None
        err = goal - proxy.position
        if np.linalg.norm(err) < tol:
            return
        local = axes_of(proxy.wxyz).T @ err
        axis = int(np.argmax(np.abs(local)))
        drag_axis(page, console, axis, float(local[axis]))
        time.sleep(0.3)
    raise AssertionError(f"could not drive the proxy to {goal}: at {console.input.proxy}")


def one_trial_row(results: Path, spec: Any) -> dict[str, str]:
    """The one row an experiment trial of subject p01 (answers 4 and 5, the colour
    named) writes to results/trials.csv, checked as both front ends write it."""
    import csv
    import math

    with (results / "trials.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1
    row = rows[0]
    assert row["subject"] == "p01" and row["variant"] == "console" and row["operator"] == "human"
    assert row["q1_ease"] == "4" and row["q2_quality"] == "5"
    assert row["condition"] == spec.condition and row["success"] == "1"
    assert row["colour_answer"] == spec.distraction.colour == row["distractor_colour"]
    assert math.isfinite(float(row["distracted_path_m"]))
    assert (results / "samples.csv").stat().st_size > 0
    return row
