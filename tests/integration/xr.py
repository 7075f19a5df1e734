"""Helpers for the headset page's tests: headless chromium with Meta's WebXR emulation
runtime (npm ``iwer``, pinned in package.json; ``npm ci`` installs it) injected before
the page's scripts, and a driver that sets the emulated headset's and controller's poses
and buttons."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from adaptive_autonomy.geometry import Pose

from ..conftest import require_or_skip
from .browser import ACTION_TIMEOUT_MS, VIEWPORT, wait_for

ROOT = Path(__file__).parents[2]
IWER = ROOT / "node_modules" / "iwer" / "build" / "iwer.min.js"
#: Runs before the page's own scripts: the emulated headset (a JavaScript expression of
#: an iwer device config; the Quest 3 by default) replaces navigator.xr.
DEVICE = """
;window.__iwer = new IWER.XRDevice({device});
window.__iwer.installRuntime({{forceInstall: true}});
"""
QUEST_3 = "IWER.metaQuest3"


def require_iwer(device: str = QUEST_3) -> str:
    """The emulator's script (skip, or in CI fail, without it)."""
    require_or_skip(IWER.exists(), f"{IWER} is missing (run `npm ci` in the project root)")
    return IWER.read_text() + DEVICE.format(device=device)


def open_xr(
    context: Any, url: str, enter: bool = True, device: str = QUEST_3, after: str = ""
) -> Any:
    """A page on ``/xr`` with the emulator (``device``: an iwer device config; ``after``:
    a script run once it is installed), connected and (``enter``) in immersive VR."""
    page = context.new_page()  # a Browser's or a BrowserContext's
    page.set_viewport_size(VIEWPORT)
    page.set_default_timeout(ACTION_TIMEOUT_MS)
    page.add_init_script(require_iwer(device) + after)
    page.goto(url)
    page.wait_for_function("window.__aaXr && window.__aaXr.connected", timeout=90_000)
    if enter:
        page.wait_for_function("!document.getElementById('enterVR').disabled", timeout=30_000)
        page.click("#enterVR")
        page.wait_for_function("window.__aaXr.entered === 'immersive-vr'", timeout=30_000)
    return page


class Headset:
    """The emulated headset and right controller of one page, posed in the robot's
    world through the console's placement (:meth:`Placement.to_page`)."""

    def __init__(self, page: Any, console: Any):
        self.page, self.console = page, console

    def _set(self, target: str, pose: Pose) -> tuple[list[float], list[float]]:
        p, q = self.console.placement.to_page(pose)
        self.page.evaluate(
            f"([p, q]) => {{ {target}.position.set(...p); {target}.quaternion.set(...q); }}",
            [p.tolist(), q.tolist()],
        )
        return p.tolist(), q.tolist()

    def head(self, pose: Pose) -> tuple[list[float], list[float]]:
        """Put the headset at a world pose; returns the page-frame pose that was set."""
        return self._set("__iwer", pose)

    def controller(self, pose: Pose) -> tuple[list[float], list[float]]:
        """Put the right controller at a world pose."""
        return self._set("__iwer.controllers.right", pose)

    def emulated(self, target: str = "__iwer") -> tuple[np.ndarray, np.ndarray]:
        """The emulator's own pose of the headset (or ``__iwer.controllers.right``), as
        it holds it (float32), page frame: position, quaternion xyzw."""
        v = self.page.evaluate(
            f"() => {{ const t = {target}; return [t.position.x, t.position.y, t.position.z,"
            " t.quaternion.x, t.quaternion.y, t.quaternion.z, t.quaternion.w]; }"
        )
        return np.asarray(v[:3], dtype=np.float64), np.asarray(v[3:], dtype=np.float64)

    def button(self, name: str, value: float, hand: str = "right") -> None:
        """Press (1) or release (0) a button of the right (or left) controller
        ("trigger", "squeeze", "a-button", "b-button"; on the left "x-button",
        "y-button")."""
        self.page.evaluate(
            f"([n, v]) => __iwer.controllers.{hand}.updateButtonValue(n, v)", [name, value]
        )

    def pick(self, action: str, at: Pose) -> None:
        """Point the controller (held at ``at``'s position) at a panel button and pull
        the trigger: the page's own ray picks it."""
        wait_for(lambda: action in self.page.evaluate("__aaXr.actions()"), 30, f"button {action}")
        p, _ = self.console.placement.to_page(at)
        q = self.page.evaluate("([a, p]) => __aaXr.aim(a, p)", [action, p.tolist()])
        assert q is not None, action
        self.page.evaluate(
            "([p, q]) => { const c = __iwer.controllers.right; c.position.set(...p);"
            " c.quaternion.set(...q); }",
            [p.tolist(), q],
        )
        n = len(self.page.evaluate("__aaXr.picks"))
        time.sleep(0.4)  # a few frames aimed before the pull
        self.button("trigger", 1.0)
        wait_for(lambda: len(self.page.evaluate("__aaXr.picks")) > n, 20, f"the pick of {action}")
        self.button("trigger", 0.0)
        time.sleep(0.3)
        picked = self.page.evaluate("__aaXr.picks")[-1]
        assert picked == action, (picked, action)
