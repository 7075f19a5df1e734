"""Benchmarks of the simulated work cell: the IK step, and control ticks per second with
the pipeline, the IK and the physics, against bare ``mj_step`` measured in the same run.
Writes the figures to docs/performance.md (``--no-write`` to only print them).

    make bench                  # or: .venv/bin/python benchmarks/bench_sim.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.sim import DT, Cell
from adaptive_autonomy.trials.session import Session, SessionConfig
from bench_inference import machine, write_block


def bench_ik(cell: Cell, n: int) -> list[int]:
    """Time IKController.step alone toward targets that keep the arm moving."""
    rng = np.random.default_rng(0)
    clock = time.perf_counter_ns
    lat = []
    target = np.array([0.6, 0.2, 0.3])
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    for i in range(n):
        if i % 500 == 0:
            target = np.array([0.6, 0.0, 0.35]) + rng.uniform(-0.25, 0.25, 3)
        t0 = clock()
        cell.controller.step(target, quat, 1.0, DT)
        lat.append(clock() - t0)
        mujoco.mj_step(cell.model, cell.data)
    return lat


def bench_bare(cell: Cell, n: int) -> float:
    cell.reset(0)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(cell.model, cell.data)
    return n / (time.perf_counter() - t0)


def bench_session(cell: Cell, seconds: float) -> float:
    cfg = SessionConfig(mode="I", seconds=seconds, stop_on_success=False)
    session = Session(cell, ScriptedReach(), cfg)
    t0 = time.perf_counter()
    result = session.run(seed=0)
    return result.ticks / (time.perf_counter() - t0)


def bench_session_physics(cell: Cell, seconds: float) -> float:
    """mj_step's own time inside a session [s per step]: the arm moving, the fingers and
    the cup in contact, which the bare loop (the arm at rest) does not pay."""
    real = mujoco.mj_step
    spent = [0.0, 0]

    def timed(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        t0 = time.perf_counter()
        real(m, d)
        spent[0] += time.perf_counter() - t0
        spent[1] += 1

    mujoco.mj_step = timed
    try:
        bench_session(cell, seconds)
    finally:
        mujoco.mj_step = real
    return spent[0] / max(spent[1], 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ik-steps", type=int, default=20_000)
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per session")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    cell = Cell()
    lat: list[int] = []
    bare: list[float] = []
    full: list[float] = []
    for _ in range(args.rounds):  # interleaved, so noise falls on all alike
        cell.reset(0)
        lat += bench_ik(cell, args.ik_steps // args.rounds)
        bare.append(bench_bare(cell, int(args.seconds / DT)))
        full.append(bench_session(cell, args.seconds))
    physics = bench_session_physics(cell, args.seconds)
    ik_med = float(np.percentile(lat, 50)) / 1000
    ik_p99 = float(np.percentile(lat, 99)) / 1000
    bare_rate, rate = statistics.median(bare), statistics.median(full)
    rtf = rate * DT
    rows = [
        ("IK step, median", f"{ik_med:.1f} µs", "", ""),
        ("IK step, p99", f"{ik_p99:.1f} µs", "", ""),
        ("Bare mj_step", f"{bare_rate:,.0f} steps/s", "", ""),
        ("Session ticks (operator + pipeline + IK + physics)", f"{rate:,.0f} ticks/s", "", ""),
        (
            "mj_step inside the session (the arm moving, contacts)",
            f"{physics * 1e6:.1f} µs",
            "",
            "",
        ),
        (
            "Session vs bare mj_step",
            f"{rate / bare_rate:.2f}x",
            "≥ 0.3x",
            "met" if rate / bare_rate >= 0.3 else "NOT met",
        ),
        ("Real-time factor at 500 Hz", f"{rtf:.1f}x", "≥ 60x", "met" if rtf >= 60 else "NOT met"),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value, goal, verdict in rows:
        print(f"{name:<{width}}  {value:>18}  {goal:>6}  {verdict}")
    if not args.no_write:
        note = (
            f"Measured on {machine()}, MuJoCo {mujoco.__version__}, by "
            f"`python benchmarks/bench_sim.py` ({args.ik_steps:,} IK steps; {args.rounds} "
            f"rounds of {args.seconds:g} simulated seconds of the scripted reach in mode I "
            "and of bare mj_step, interleaved; one core)."
        )
        write_block("bench_sim", note, rows)
    cell.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
