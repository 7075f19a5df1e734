"""Benchmarks of the console: browser event to pipeline command on loopback, against a
bare viser server's event-to-callback time measured in the same run; and the server's
CPU while streaming at 60 Hz to one client, against the same console with no client.
Needs chromium (apt-get install -y chromium). Writes docs/performance.md.

    make bench            # or: .venv/bin/python benchmarks/bench_console.py
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.headless
from bench_inference import machine, write_block

VIEWPORT = {"width": 1000, "height": 700}
#: The console runs measured: (shadows, viewport). A smaller page renders faster in
#: software, which shows how the latency follows the browser's frame time.
CASES = ((True, VIEWPORT), (False, VIEWPORT), (False, {"width": 640, "height": 360}))
# Times of 40 animation frames [ms].
RAF = """() => new Promise(done => { const ts = [];
  const f = t => { ts.push(t); if (ts.length < 40) requestAnimationFrame(f); else done(ts); };
  requestAnimationFrame(f); })"""
# Records every pointermove (on the page, before the 3D view sees it) with its time on
# the epoch clock [ms].
LISTEN = """() => {
  window.__aa = [];
  window.addEventListener('pointermove',
    e => window.__aa.push(performance.timeOrigin + e.timeStamp), {capture: true});
}"""


def clock_offset(page: Any, rounds: int = 20) -> tuple[float, float]:
    """Browser epoch clock minus Python's ``time.time()`` [s], and its uncertainty
    (half the best round trip). Measure it on a quiet page: a page busy rendering
    answers late."""
    best = (float("inf"), 0.0)
    for _ in range(rounds):
        t0 = time.time()
        b = page.evaluate("() => performance.timeOrigin + performance.now()") / 1000.0
        t1 = time.time()
        if t1 - t0 < best[0]:
            best = (t1 - t0, b - (t0 + t1) / 2)
    return best[1], best[0] / 2


def quiet_offset(b: Any) -> tuple[float, float]:
    """The clock offset measured on a blank page of the same browser."""
    page = b.new_page()
    try:
        return clock_offset(page)
    finally:
        page.close()


def orbit_steps(page: Any, n: int, pause: float) -> list[float]:
    """Drag the camera in ``n`` small steps; the browser's event time of each [s]."""
    page.evaluate(LISTEN)
    size = page.viewport_size or VIEWPORT
    # Left of viser's panel (about 330 px wide, at the right), in the lower part.
    x0, y0 = 0.05 * size["width"], 0.85 * size["height"]
    step = max(0.3 * size["width"] / max(n, 1), 1.0)
    page.mouse.move(x0, y0)
    page.mouse.down()
    for i in range(n):
        page.mouse.move(x0 + step * (i + 1), y0 - (i % 2))
        time.sleep(pause)
    page.mouse.up()
    stamps = page.evaluate("() => window.__aa")
    return [s / 1000.0 for s in stamps]


def match(events: list[float], arrivals: list[float], offset: float) -> list[float]:
    """For each browser event, the time until the first arrival after it [s]."""
    arr = np.sort(np.asarray(arrivals))
    out = []
    for e in events:
        e_local = e - offset
        i = int(np.searchsorted(arr, e_local))
        if i < len(arr) and arr[i] - e_local < 0.5:
            out.append(float(arr[i] - e_local))
    return out


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def bare_viser(b: Any, n: int) -> list[float]:
    """Baseline: a bare viser server with an empty scene, browser event to its camera
    callback [s]."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        bare = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    arrivals: list[float] = []
    bare.on_client_connect(lambda c: c.camera.on_update(lambda cam: arrivals.append(time.time())))
    page = b.new_page(viewport=VIEWPORT)
    page.goto(f"http://127.0.0.1:{bare.get_port()}/")
    page.wait_for_selector("canvas", timeout=90_000)
    time.sleep(3.0)
    offset, _ = quiet_offset(b)
    events = orbit_steps(page, n, 0.15)
    page.close()
    with contextlib.redirect_stdout(io.StringIO()):
        bare.stop()
    return match(events, arrivals, offset)


def console_latency(
    b: Any, n: int, shadows: bool, viewport: dict[str, int] = VIEWPORT
) -> tuple[list[float], list[float], float]:
    """Browser event to the server's receipt and to the first pipeline command that uses
    the new head pose [s]; and the clock offset's uncertainty [s]."""
    from adaptive_autonomy.console import Console, ConsoleConfig

    console = Console(ConsoleConfig(port=0, mode="D", shadows=shadows)).start()
    page = b.new_page(viewport=viewport)
    page.goto(console.url)
    page.wait_for_selector("canvas", timeout=90_000)
    time.sleep(3.0)
    offset, unc = quiet_offset(b)
    console.latency.clear()
    events = orbit_steps(page, n, 0.15)
    records = sorted((r for r in console.latency if r.kind == "head"), key=lambda r: r.received)
    received = [r.received for r in records]
    to_receipt, to_command = [], []
    for e in events:
        e_local = e - offset
        i = int(np.searchsorted(received, e_local))
        if i < len(received) and received[i] - e_local < 1.0:
            to_receipt.append(records[i].received - e_local)
            to_command.append(records[i].applied - e_local)
    page.close()
    console.stop()
    return to_receipt, to_command, unc


def frame_time(b: Any, shadows: bool, viewport: dict[str, int] = VIEWPORT) -> float:
    """The browser's median time between frames on the console [s]."""
    from adaptive_autonomy.console import Console, ConsoleConfig

    console = Console(ConsoleConfig(port=0, shadows=shadows)).start()
    page = b.new_page(viewport=viewport)
    page.goto(console.url)
    page.wait_for_selector("canvas", timeout=90_000)
    time.sleep(3.0)
    ts = page.evaluate(RAF)
    page.close()
    console.stop()
    return float(np.median(np.diff(ts))) / 1000.0


def cpu_share(console: Any, seconds: float) -> float:
    """Process CPU time over wall time while the console runs [cores]."""
    c0, w0 = time.process_time(), time.perf_counter()
    time.sleep(seconds)
    return (time.process_time() - c0) / (time.perf_counter() - w0)


def bench_cpu(b: Any, seconds: float) -> tuple[float, float, float]:
    from adaptive_autonomy.console import Console, ConsoleConfig

    console = Console(ConsoleConfig(port=0, stream_hz=60.0)).start()
    time.sleep(1.0)
    alone = cpu_share(console, seconds)
    page = b.new_page(viewport=VIEWPORT)
    page.goto(console.url)
    page.wait_for_selector("canvas", timeout=90_000)
    time.sleep(3.0)
    frames0 = console.view.frames
    streaming = cpu_share(console, seconds)
    fps = (console.view.frames - frames0) / seconds
    page.close()
    console.stop()
    return alone, streaming, fps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=120, help="camera steps timed per server")
    ap.add_argument("--seconds", type=float, default=10.0, help="CPU measurement length [s]")
    ap.add_argument("--no-write", action="store_true", help="do not update docs/performance.md")
    args = ap.parse_args(argv)
    from tests.headless import chromium_path, headless_chromium

    if chromium_path() is None:
        print("bench_console: needs chromium (apt-get install -y chromium)", file=sys.stderr)
        return 2
    with headless_chromium() as b:
        base = bare_viser(b, args.events)
        runs = [console_latency(b, args.events, sh, view) for sh, view in CASES]
        frames = [frame_time(b, sh, view) for sh, view in CASES]
        alone, streaming, fps = bench_cpu(b, args.seconds)
    ms = 1000.0

    def p50_99(xs: list[float]) -> str:
        return f"{pct(xs, 50) * ms:.1f} / {pct(xs, 99) * ms:.1f} ms"

    rows = [
        (
            f"baseline: browser event -> bare viser callback, empty scene, p50 / p99 "
            f"({len(base)} events)",
            p50_99(base),
            "",
            "",
        ),
    ]
    uncertainty = 0.0
    for k, (sh, view) in enumerate(CASES):
        receipt, command, unc = runs[k]
        uncertainty = max(uncertainty, unc)
        label = ("shadows on (default)" if sh else "--no-shadows") + (
            f", {view['width']}x{view['height']}"
        )
        p99 = pct(command, 99) * ms
        rows += [
            (
                f"console, {label}: browser frame time, median",
                f"{frames[k] * ms:.0f} ms",
                "",
                "",
            ),
            (f"console, {label}: browser event -> server receives", p50_99(receipt), "", ""),
            (
                f"console, {label}: browser event -> pipeline command ({len(command)} events)",
                p50_99(command),
                "p99 ≤ 50 ms",
                "met" if p99 <= 50 else "NOT met",
            ),
            (
                f"console, {label}: (command - receipt) / receipt, p50",
                f"{(pct(command, 50) - pct(receipt, 50)) / pct(receipt, 50) * 100:.0f} %",
                "",
                "",
            ),
        ]
    rows += [
        ("clock offset uncertainty (browser vs server)", f"± {uncertainty * ms:.1f} ms", "", ""),
        ("server CPU, no client (sim + pipeline in real time)", f"{alone * 100:.0f} %", "", ""),
        (
            f"server CPU, one client, streaming at 60 Hz ({fps:.0f} frames/s sent)",
            f"{streaming * 100:.0f} %",
            "",
            "",
        ),
        ("streaming / no client", f"{streaming / alone:.2f}x", "", ""),
    ]
    for name, value, goal, verdict in rows:
        print(f"{name:<86}  {value:>18}  {goal:>11}  {verdict}")
    if not args.no_write:
        write_block(
            "bench_console",
            f"Measured on {machine()} with Debian's chromium (headless, software WebGL: "
            "SwiftShader), by `python benchmarks/bench_console.py`. CPU is the server "
            "process's share of one core.",
            rows,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
