"""Take the docs' picture of the headset page (docs/images/xr.png): the emulated Quest 3
(iwer, `npm ci`) in immersive VR, mode I, the head on the cup, the controller part of the
way there with tracking held. Needs chromium.

    .venv/bin/python benchmarks/xr_screenshot.py [OUT.png]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.headless import headless_chromium
from tests.integration.xr import Headset, open_xr

from adaptive_autonomy.console import Console, ConsoleConfig
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.quaternion import look_rotation


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "docs/images/xr.png")
    console = Console(ConsoleConfig(port=0, mode="I", seed=4)).start()
    try:
        with headless_chromium() as b:
            page = open_xr(b, console.xr_url)
            page.set_viewport_size({"width": 1280, "height": 720})
            hs = Headset(page, console)
            with console.lock:
                cup = console.cell.cup_pose().position.copy()
                grip = console.cell.robot_state().gripper
            eye = np.array([-0.3, -0.75, 0.85])
            hs.head(Pose(eye, look_rotation(cup + np.array([-0.25, -0.55, 0.05]) - eye)))
            hs.controller(Pose(grip.position + 0.5 * (cup - grip.position), grip.wxyz))
            hs.button("squeeze", 1.0)
            time.sleep(6.0)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
    finally:
        console.stop()
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
