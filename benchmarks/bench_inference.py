"""Benchmarks of the head-hand inference: streaming latency and batch throughput.

Each figure comes with a baseline measured in the same run, and the ratio between them,
so that a shared, noisy machine still gives comparable numbers. Writes the figures to
docs/performance.md (``--no-write`` to only print them).

    make bench                      # or: .venv/bin/python benchmarks/bench_inference.py
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np
import scipy
from scipy.spatial.transform import Rotation
from scipy.special import erf

from adaptive_autonomy import HeadHandInference, Pose, infer_batch
from adaptive_autonomy.batch import compiled_available
from adaptive_autonomy.samples_io import SampleArrays
from adaptive_autonomy.synthetic import synthetic_session

sys.path.insert(0, str(Path(__file__).resolve().parent))
import perf_goals

ROOT = Path(__file__).resolve().parents[1]


class BaselineInference:
    """The straightforward way: scipy Rotation for the forward axes, numpy.linalg.solve
    for the 2x2 system, and numpy mean/std over a deque of points. Same method (thesis
    defaults), written plainly; checked against ours below."""

    def __init__(self, window_s: float = 0.5):
        self.window_s = window_s
        self.window: deque[tuple[float, np.ndarray]] = deque()

    def update(self, t: float, head: Pose, proxy: Pose) -> tuple[float, np.ndarray]:
        rot = Rotation.from_quat(np.stack([head.xyzw, proxy.xyzw]))
        vh, vp = rot.apply(np.array([1.0, 0.0, 0.0]))
        h0, p0 = head.position, proxy.position
        a = np.array([[vp @ vh, -(vh @ vh)], [vp @ vp, -(vp @ vh)]])
        b = np.array([(h0 - p0) @ vh, (h0 - p0) @ vp])
        u, s = np.linalg.solve(a, b)
        ph, pp = h0 + s * vh, p0 + u * vp
        d = float(np.linalg.norm(pp - ph))
        self.window.append((t, (ph + pp) / 2))
        while self.window[0][0] <= t - self.window_s:
            self.window.popleft()
        pts = np.array([p for _, p in self.window])
        target = pts.mean(axis=0)
        sigma = float(np.std(pts, axis=0).mean())
        alpha = (erf(1 / d) if d > 0 else 1.0) * (erf(1 / sigma) if sigma > 0 else 1.0)
        d_i = float(np.linalg.norm(target - p0))
        rubber = p0 + (target - p0) * (np.arctan(d_i) / np.pi / d_i if d_i > 0 else 0.0)
        return float(alpha), rubber


def session_of(n: int, seed: int = 0) -> SampleArrays:
    """The synthetic session repeated (with time running on) to n samples."""
    s = synthetic_session(seed=seed).samples
    reps = -(-n // len(s))
    span = s.t[-1] + (s.t[1] - s.t[0])
    t = np.concatenate([s.t + i * span for i in range(reps)])[:n]

    def tile(a: np.ndarray) -> np.ndarray:
        return np.tile(a, (reps, 1))[:n]

    return SampleArrays(
        t, tile(s.head_pos), tile(s.head_wxyz), tile(s.proxy_pos), tile(s.proxy_wxyz)
    )


def poses(s: SampleArrays) -> list[tuple[float, Pose, Pose]]:
    return [
        (float(s.t[i]), Pose(s.head_pos[i], s.head_wxyz[i]), Pose(s.proxy_pos[i], s.proxy_wxyz[i]))
        for i in range(len(s))
    ]


def latencies(update, items) -> list[int]:
    clock = time.perf_counter_ns
    out = []
    for t, h, p in items:
        t0 = clock()
        update(t, h, p)
        out.append(clock() - t0)
    return out


def pct(values: list[int], q: float) -> float:
    return float(np.percentile(values, q)) / 1000.0  # [us]


def bench_streaming(n: int, n_base: int) -> dict[str, float]:
    items = poses(session_of(n))
    # Check the baseline computes the same thing before timing it.
    ours, base = HeadHandInference(), BaselineInference()
    for t, h, p in items[:2000]:
        a, r = base.update(t, h, p)
        e = ours.update(t, h, p)
        assert abs(a - e.alpha) < 1e-9 and np.allclose(r, e.rubber.position, atol=1e-9), "mismatch"
    # Interleave rounds of ours and of the baseline so that the machine's noise falls on
    # both alike.
    rounds = 5
    lat: list[int] = []
    lat_base: list[int] = []
    loop_times: list[float] = []
    per, per_base = n // rounds, n_base // rounds
    for r in range(rounds):
        chunk = items[r * per : (r + 1) * per]
        ours = HeadHandInference()
        lat += latencies(ours.update, chunk)
        base = BaselineInference()
        lat_base += latencies(base.update, items[r * per_base : (r + 1) * per_base])
        loop = HeadHandInference()
        t0 = time.perf_counter()
        for t, h, p in chunk:
            loop.update(t, h, p)
        loop_times.append((time.perf_counter() - t0) / len(chunk))
    loop_rate = 1.0 / statistics.median(loop_times)
    return {
        "n": n,
        "n_base": n_base,
        "median_us": pct(lat, 50),
        "p99_us": pct(lat, 99),
        "base_median_us": pct(lat_base, 50),
        "base_p99_us": pct(lat_base, 99),
        "loop_rate": loop_rate,
    }


def gripper_latencies(update, items, grips) -> list[int]:
    """:func:`latencies` with a gripper position (x, y, z) given with each sample."""
    clock = time.perf_counter_ns
    out = []
    for (t, h, p), g in zip(items, grips, strict=True):
        t0 = clock()
        update(t, h, p, g)
        out.append(clock() - t0)
    return out


def bench_recommended(n: int) -> dict[str, float]:
    """The recommended preset's streaming update as it is, without ``gaze_lead_wander``
    (the lead that also reads the head's wander), without ``gaze_lead_adapt`` (the lead
    that reads the head's jitter, and so the wander), without ``pull_ahead`` (the pull
    that keeps no part back against the hand's motion) and with ``gaze_gripper`` (given a
    gripper 5 cm from the proxy with each sample), interleaved in 5 rounds: medians
    [us]."""
    from dataclasses import replace

    from adaptive_autonomy.config import InferenceConfig

    items = poses(session_of(n))
    on = InferenceConfig.preset("recommended")
    jitter = replace(on, gaze_lead_wander=False)
    off = replace(on, gaze_lead_adapt=False)
    behind = replace(on, pull_ahead=False)
    gripper = replace(on, gaze_gripper=True)
    grips = [tuple(np.add(p.position, (0.05, 0.0, 0.0)).tolist()) for _, _, p in items]
    lat: dict[str, list[int]] = {"on": [], "jitter": [], "off": [], "behind": [], "gripper": []}
    per = n // 5
    for r in range(5):
        chunk = items[r * per : (r + 1) * per]
        for name, cfg in (("off", off), ("jitter", jitter), ("behind", behind), ("on", on)):
            lat[name] += latencies(HeadHandInference(cfg).update, chunk)
        lat["gripper"] += gripper_latencies(
            HeadHandInference(gripper).update, chunk, grips[r * per : (r + 1) * per]
        )
    return {name: pct(v, 50) for name, v in lat.items()}


def bench_batch(n: int, repeats: int, engine: str) -> dict[str, float]:
    s = session_of(n)
    args = (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    infer_batch(*args, engine=engine)  # warm up (and compile, for the compiled engine)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        infer_batch(*args, engine=engine)
        times.append(time.perf_counter() - t0)
    return {"n": n, "best_s": min(times), "median_s": statistics.median(times)}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=100_000, help="streaming updates timed")
    ap.add_argument("--baseline-updates", type=int, default=20_000)
    ap.add_argument("--batch", type=int, default=1_000_000, help="samples per batch call")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-write", action="store_true", help="do not update docs/performance.md")
    args = ap.parse_args(argv)

    st = bench_streaming(args.updates, args.baseline_updates)
    speedup = st["base_median_us"] / st["median_us"]
    rows = [
        (
            "Streaming update, median",
            f"{st['median_us']:.2f} µs",
            "≤ 10 µs",
            "met" if st["median_us"] <= 10 else "NOT met",
        ),
        ("Streaming update, p99", f"{st['p99_us']:.2f} µs", "", ""),
        (
            "Baseline update, median (linalg.solve + Rotation)",
            f"{st['base_median_us']:.2f} µs",
            "",
            "",
        ),
        (
            "Streaming vs baseline (median)",
            f"{speedup:.1f}x faster",
            "≥ 5x",
            "met" if speedup >= 5 else "NOT met",
        ),
        ("Streaming loop throughput", f"{st['loop_rate'] / 1e3:.0f} k samples/s", "", ""),
    ]
    rec = bench_recommended(args.updates // 2)
    rows += [
        ("Streaming update, recommended preset, median", f"{rec['on']:.2f} µs", "", ""),
        (
            "The same without gaze_lead_wander (its cost)",
            f"{rec['jitter']:.2f} µs ({rec['on'] - rec['jitter']:+.2f} µs)",
            "",
            "",
        ),
        (
            "The same without gaze_lead_adapt (its cost, with the wander's)",
            f"{rec['off']:.2f} µs ({rec['on'] - rec['off']:+.2f} µs)",
            "",
            "",
        ),
        (
            "The same without pull_ahead (its cost)",
            f"{rec['behind']:.2f} µs ({rec['on'] - rec['behind']:+.2f} µs)",
            "",
            "",
        ),
        (
            "The same with gaze_gripper and a gripper position (its cost)",
            f"{rec['gripper']:.2f} µs ({rec['gripper'] - rec['on']:+.2f} µs)",
            "",
            "",
        ),
    ]
    engines = ["numpy"] + (["compiled"] if compiled_available() else [])
    bt: dict[str, float] = {}
    for engine in engines:
        bt = bench_batch(args.batch, args.repeats, engine)
        rate = bt["n"] / bt["best_s"]
        vs_loop = rate / st["loop_rate"]
        label = f"engine={engine!r}"
        rows += [
            (
                f"Batch throughput, {label} ({bt['n']:,} samples, best of {args.repeats})",
                f"{rate / 1e6:.2f} M samples/s",
                "≥ 10 M/s",
                "met" if rate >= 1e7 else "NOT met",
            ),
            (
                f"Batch vs streaming loop, {label}",
                f"{vs_loop:.0f}x",
                "≥ 100x",
                "met" if vs_loop >= 100 else "NOT met",
            ),
        ]
    width = max(len(r[0]) for r in rows)
    for name, value, goal, verdict in rows:
        print(f"{name:<{width}}  {value:>22}  {goal:>9}  {verdict}")
    if not args.no_write:
        write_doc(rows, st, bt, args)
    return 0


def write_doc(rows, st, bt, args) -> None:
    note = (
        f"Measured on {machine()}, by `python benchmarks/bench_inference.py` "
        f"({st['n']:,} streaming updates, {st['n_base']:,} baseline updates, batch of "
        f"{bt['n']:,}; input: the synthetic session repeated)."
    )
    write_block("bench_inference", note, rows)


def write_block(name: str, note: str, rows) -> None:
    """Replace the block between this benchmark's markers in docs/performance.md."""
    path = ROOT / "docs" / "performance.md"
    text = path.read_text() if path.exists() else ""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    table = ["| figure | measured | goal | |", "| --- | --- | --- | --- |"]
    table += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    stamp = f"{datetime.date.today().isoformat()}: {note}"
    block = "\n".join([start, stamp, "", *table, end])
    if start in text and end in text:
        text = text[: text.index(start)] + block + text[text.index(end) + len(end) :]
    else:
        text = (text.rstrip() + "\n\n" + block + "\n") if text else block + "\n"
    path.write_text(perf_goals.refresh(text))  # the goals at a glance, from every block
    print(f"wrote {path.relative_to(ROOT)}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
