"""Take the README's picture of the console: mode I, the operator's view on the cup, the
proxy dragged part of the way, tracking on. Needs chromium.

    make screenshot       # or: .venv/bin/python benchmarks/console_screenshot.py OUT.png
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from adaptive_autonomy.console import Console, ConsoleConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.headless import headless_chromium  # a test helper of this repo


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "docs/images/console.png")
    console = Console(ConsoleConfig(port=0, mode="I", seed=4)).start()
    try:
        with headless_chromium() as b:
            page = b.new_page(viewport={"width": 1280, "height": 800})
            page.goto(console.url)
            page.wait_for_selector("canvas", timeout=90_000)
            while console.controller_id is None:
                time.sleep(0.1)
            me = console.controller_id
            view = console.clients()[me]
            cup = console.cell.cup_pose().position
            client = view.client
            client.camera.position = (-0.2, -0.85, 0.7)
            client.camera.look_at = tuple(cup + np.array([0.0, 0.0, 0.02]))
            time.sleep(2.0)
            # The proxy dragged halfway to the cup, pointing at it; tracking on.
            start = console.input.proxy
            assert start is not None
            aim = start.position + 0.45 * (cup - start.position)
            console.on_proxy(me, aim, start.wxyz)
            view.gizmo.position = aim
            view.tracking.value = True
            console.on_button(me, "tracking", True)
            time.sleep(2.5)
            close = page.locator(".mantine-Notification-closeButton")
            for i in range(close.count()):  # the "software WebGL" notice of a GPU-less VM
                close.nth(i).click()
            time.sleep(0.5)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
    finally:
        console.stop()
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
