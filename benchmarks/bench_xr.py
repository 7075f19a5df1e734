"""Benchmark of the headset link on loopback: from the XR frame's timestamp to the
pipeline's command and to the arm's first motion, p50/p99, against a baseline measured in
the same run on the same websocket: an echo (the page's ping, answered by the server
before any pipeline work), half its round trip. Headless chromium with Meta's WebXR
emulator (npm ``iwer``: ``npm ci``). Writes docs/performance.md.

    .venv/bin/python benchmarks/bench_xr.py [--seconds 20] [--no-write]
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.*
from bench_console import quiet_offset
from bench_inference import machine, write_block

#: Round trips of the echo, awaited one after the other.
ECHO = """async (n) => { const ws = window.__aaXr.ws, out = [];
  for (let i = 0; i < n; i++) {
    const id = 'echo' + i, t0 = performance.now();
    await new Promise(done => { const f = ev => { if (typeof ev.data === 'string' &&
        ev.data.includes(id)) { ws.removeEventListener('message', f); done(); } };
      ws.addEventListener('message', f);
      ws.send(JSON.stringify({type: 'ping', id, t: t0})); });
    out.push(performance.now() - t0);
    await new Promise(r => setTimeout(r, 20));
  }
  return out; }"""


def pct(xs: Any, q: float) -> float:
    return float(np.percentile(np.asarray(xs, dtype=np.float64), q))


def run(seconds: float, steps: int, viewport: dict[str, int]) -> dict[str, Any]:
    from tests.headless import headless_chromium
    from tests.integration.xr import Headset, open_xr

    from adaptive_autonomy.console import Console, ConsoleConfig
    from adaptive_autonomy.console.xr import FRAME_FORMAT
    from adaptive_autonomy.geometry import Pose
    from adaptive_autonomy.quaternion import look_rotation
    from adaptive_autonomy.watchdog import WatchdogConfig

    console = Console(ConsoleConfig(port=0, mode="D", seed=3,
                                    watchdog=WatchdogConfig(max_age_s=1.5))).start()  # fmt: skip
    jumps: list[float] = []  # browser frame time of each frame whose controller jumped [s]
    moved: list[float] = []  # server time of the first tick that moved the arm after it
    state: dict[str, Any] = {"last": None, "armed": None}
    take = console.on_xr_frame

    def on_frame(xr_id: int, data: bytes) -> bool:
        v = struct.unpack(FRAME_FORMAT, data)
        c = np.asarray(v[11:14])
        if state["last"] is not None and np.linalg.norm(c - state["last"]) > 0.03:
            jumps.append(v[2] / 1000.0)
            with console.lock:
                state["armed"] = console.cell.tcp_position().copy()
        state["last"] = c
        return bool(take(xr_id, data))

    console.on_xr_frame = on_frame  # type: ignore[method-assign]

    def on_tick(t: float, tcp: np.ndarray) -> None:
        a = state["armed"]
        if a is not None and np.linalg.norm(tcp - a) > 1e-5:  # 10 µm: it has begun
            moved.append(time.time())
            state["armed"] = None

    console.on_tick(on_tick)
    try:
        with headless_chromium() as b:
            offset, unc = quiet_offset(b)
            page = open_xr(b, console.xr_url)
            page.set_viewport_size(viewport)
            hs = Headset(page, console)
            with console.lock:
                grip = console.cell.robot_state().gripper
            eye = np.array([-0.3, -0.7, 0.85])
            hs.head(Pose(eye, look_rotation(grip.position - eye)))
            hs.controller(grip)
            hs.button("squeeze", 1.0)
            time.sleep(2.0)
            frame_rate = (
                page.evaluate(
                    "() => new Promise(d => { const s = __aaXr.framesSent;"
                    " setTimeout(() => d(__aaXr.framesSent - s), 3000); })"
                )
                / 3.0
            )
            console.latency.clear()
            for c in console.xr_clients.values():
                c.received.clear()
            for k in range(steps):  # the controller jumps 5 cm back and forth
                d = np.array([0.0, 0.05 if k % 2 == 0 else 0.0, 0.0])
                hs.controller(Pose(grip.position + d, grip.wxyz))
                time.sleep(max(0.6, seconds / steps))
            lat = console.xr_latencies()
            echo = page.evaluate(ECHO, 100)
            page.close()
    finally:
        console.stop()
    motion = []
    arr = np.sort(np.asarray(moved))
    for j in jumps:
        local = j - offset
        i = int(np.searchsorted(arr, local))
        if i < len(arr) and arr[i] - local < 1.0:
            motion.append(float(arr[i] - local))
    return {
        "receipt": (lat["receipt"] - offset) * 1000.0,
        "server": (lat["command_received"]) * 1000.0,
        "command": (lat["command"] - offset) * 1000.0,
        "motion": np.asarray(motion) * 1000.0,
        "echo_half": np.asarray(echo) / 2.0,
        "frame_rate": frame_rate,
        "uncertainty_ms": unc * 1000.0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="how long to move [s]")
    ap.add_argument("--steps", type=int, default=30, help="controller jumps for first motion")
    ap.add_argument("--width", type=int, default=640, help="the page's width [px]")
    ap.add_argument("--height", type=int, default=360, help="the page's height [px]")
    ap.add_argument("--no-write", action="store_true", help="do not update docs/performance.md")
    args = ap.parse_args(argv)
    r = run(args.seconds, args.steps, {"width": args.width, "height": args.height})
    base99 = pct(r["echo_half"], 99)
    cmd50, cmd99 = pct(r["command"], 50), pct(r["command"], 99)
    rows = [
        ("XR frames sent per second (emulated Quest 3, software WebGL)",
         f"{r['frame_rate']:.0f}", "", ""),
        (f"baseline: the same websocket's echo, half the round trip, p50 / p99 "
         f"({len(r['echo_half'])} echoes)",
         f"{pct(r['echo_half'], 50):.1f} / {base99:.1f} ms", "", ""),
        (f"XR frame -> server receives, p50 / p99 ({len(r['receipt'])} frames)",
         f"{pct(r['receipt'], 50):.1f} / {pct(r['receipt'], 99):.1f} ms", "", ""),
        (f"XR frame -> pipeline command, p50 / p99 ({len(r['command'])} frames)",
         f"{cmd50:.1f} / {cmd99:.1f} ms", "p99 ≤ 30 ms", "met" if cmd99 <= 30 else "NOT met"),
        ("pipeline command p99 / echo baseline p99", f"{cmd99 / base99:.1f}x", "", ""),
        (f"server's share: receipt -> pipeline command, p50 / p99 ({len(r['server'])} frames)",
         f"{pct(r['server'], 50):.1f} / {pct(r['server'], 99):.1f} ms", "", ""),
        (f"XR frame -> the arm's first motion, p50 / p99 ({len(r['motion'])} jumps of 5 cm)",
         f"{pct(r['motion'], 50):.1f} / {pct(r['motion'], 99):.1f} ms", "", ""),
        ("clock offset uncertainty (browser vs server)", f"± {r['uncertainty_ms']:.1f} ms", "",
         ""),
    ]  # fmt: skip
    for row in rows:
        print(" | ".join(row))
    if not args.no_write:
        write_block(
            "bench_xr",
            f"Measured on {machine()} with Debian's chromium (headless, software WebGL: "
            "SwiftShader) and iwer's emulated Meta Quest 3, by `python benchmarks/bench_xr.py`.",
            rows,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
