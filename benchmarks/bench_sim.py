"""Benchmarks of the simulated work cell: the IK step, a session's simulated seconds per
second of CPU time (the pipeline, the IK and the physics) against bare ``mj_step``'s
measured in the same round, and whole study trials on one core, against bare
``mj_step`` in rounds of their own too. Writes the figures to docs/performance.md
(``--no-write`` to only print them).

The rates are of this process's CPU time (``time.process_time``), not the wall clock:
on a shared machine the wall clock also counts the time another tenant held the core,
which moved the session's ratio to bare mj_step between 0.28x and 0.43x from one run to
the next. Each round times bare mj_step and the session back to back; the figures are
the median over the rounds, the ratio the median of each round's own ratio.

    make bench                  # or: .venv/bin/python benchmarks/bench_sim.py
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy import native
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.presets import preset
from adaptive_autonomy.sim import DT, Cell
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.trials.protocol import plan_trials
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
    """Bare mj_step, one physics step per call [steps/s]."""
    cell.reset(0)
    t0 = time.process_time()
    for _ in range(n):
        mujoco.mj_step(cell.model, cell.data)
    return n / (time.process_time() - t0)


def bench_session(cell: Cell, seconds: float) -> float:
    """Session.run of the scripted reach in mode I [simulated s per CPU s]."""
    cfg = SessionConfig(mode="I", seconds=seconds, stop_on_success=False)
    session = Session(cell, ScriptedReach(), cfg)
    t0 = time.process_time()
    result = session.run(seed=0)
    return result.ticks * cell.dt / (time.process_time() - t0)


def bench_session_physics(cell: Cell, seconds: float) -> float:
    """mj_step's own time inside a session [s per physics step]: the arm moving, the
    fingers and the cup in contact, which the bare loop (the arm at rest) does not pay."""
    real = mujoco.mj_step
    spent = [0.0, 0]

    def timed(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = time.perf_counter()
        real(m, d, nstep)
        spent[0] += time.perf_counter() - t0
        spent[1] += nstep

    mujoco.mj_step = timed
    try:
        bench_session(cell, seconds)
    finally:
        mujoco.mj_step = real
    return spent[0] / max(spent[1], 1)


def bench_trials(n: int) -> float:
    """The default study's first ``n`` trials with the recommended preset, in this
    process [simulated s per CPU s]: study operators, the pipeline with the autonomy,
    the meter, each trial to its success or time-out (the study's cell is cached per
    process: the first call also builds it)."""
    cfg = StudyConfig()
    specs = plan_trials(cfg)[:n]
    t0 = time.process_time()
    out = run_trials(specs, cfg, "recommended", preset("recommended"))
    cpu = time.process_time() - t0
    return sum(float(o.row["completion_time_s"]) for o in out) / cpu


#: Bare mj_step's steps before and after each round of whole trials (about half a second
#: each here, against the trials' few seconds).
TRIAL_BARE_STEPS = 50_000


def trial_rounds(cell: Cell, rounds: int, trials: int, seconds: float) -> tuple[float, float]:
    """Whole trials, each round between two rounds of bare mj_step: the issue's 60x of a
    whole trial "that is the session >= 0.3x bare mj_step", on whatever core this is.
    The round's baseline is the mean of the two, so that a core whose speed drifts while
    the trials run is read at its speed before and after, not only before. (the median
    real-time factor, the median of each round's ratio)"""
    del seconds  # (the rounds' length is their trials')
    bench_trials(1)  # warm: the study's cell, numba
    rates: list[float] = []
    ratios: list[float] = []
    for _ in range(rounds):
        before = bench_bare(cell, TRIAL_BARE_STEPS)
        rates.append(bench_trials(trials))
        after = bench_bare(cell, TRIAL_BARE_STEPS)
        ratios.append(rates[-1] / (0.5 * (before + after) * DT))
    return statistics.median(rates), statistics.median(ratios)


def sources_trial_rounds(rounds: int, trials: int, seconds: float) -> tuple[float, float]:
    """:func:`trial_rounds` in a process of its own that runs the Python sources
    (``AA_NATIVE=0``), for a build of the compiled modules to be compared with."""
    code = (
        "import json, sys; sys.path.insert(0, 'benchmarks'); import bench_sim; "
        "from adaptive_autonomy.sim import Cell; "
        f"print(json.dumps(bench_sim.trial_rounds(Cell(), {rounds}, {trials}, {seconds})))"
    )
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "AA_NATIVE": "0"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=root, check=True)  # fmt: skip
    rate, ratio = json.loads(done.stdout.splitlines()[-1])
    return float(rate), float(ratio)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ik-steps", type=int, default=20_000)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per session")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--trials", type=int, default=40, help="study trials to time")
    ap.add_argument("--trial-rounds", type=int, default=3,
                    help="rounds of those trials, each after a round of bare mj_step")  # fmt: skip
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
    trials, trials_ratio = trial_rounds(cell, args.trial_rounds, args.trials, args.seconds)
    compiled = native.in_use()
    build = (
        f"{len(compiled)} modules compiled (`aa native build`)"
        if compiled
        else "the Python sources (no `aa native build`)"
    )
    on = ", compiled (aa native)" if compiled else ""  # (in the held rows' names)
    sources = None
    if compiled:  # the same trials on the sources, for the build's gain
        sources = sources_trial_rounds(args.trial_rounds, args.trials, args.seconds)
    ik_med = float(np.percentile(lat, 50)) / 1000
    ik_p99 = float(np.percentile(lat, 99)) / 1000
    bare_rate = statistics.median(bare)
    bare_rtf, rtf = bare_rate * DT, statistics.median(full)
    ratio = statistics.median(f / (b * DT) for f, b in zip(full, bare, strict=True))
    hz = round(1 / cell.dt)
    rows = [
        ("IK step, median", f"{ik_med:.1f} µs", "", ""),
        ("IK step, p99", f"{ik_p99:.1f} µs", "", ""),
        ("Bare mj_step (2 ms)", f"{bare_rate:,.0f} steps/s = {bare_rtf:.0f}x real time", "", ""),
        (
            f"Session (operator + pipeline + IK at {hz} Hz + physics at 500 Hz)",
            f"{rtf:.1f}x real time = {rtf / cell.dt:,.0f} control ticks/s",
            "",
            "",
        ),
        (
            "mj_step inside the session (the arm moving, contacts)",
            f"{physics * 1e6:.1f} µs",
            "",
            "",
        ),
        (
            f"Session vs bare mj_step (simulated time per CPU time, per round){on}",
            f"{ratio:.3f}x",
            "≥ 0.3x",
            "met" if ratio >= 0.3 else "NOT met",
        ),
        (
            f"Session, real-time factor{on}",
            f"{rtf:.1f}x",
            "≥ 60x",
            "met" if rtf >= 60 else "NOT met",
        ),
        (
            f"Whole study trials ({args.trials}, recommended preset), real-time factor{on}",
            f"{trials:.1f}x",
            "≥ 60x",
            "met" if trials >= 60 else "NOT met",
        ),
        (
            f"Whole study trials vs bare mj_step (per round, {args.trial_rounds} rounds){on}",
            f"{trials_ratio:.3f}x",
            "≥ 0.3x",
            "met" if trials_ratio >= 0.3 else "NOT met",
        ),
    ]
    if sources is not None:
        rows += [
            (
                "The same trials on the Python sources (AA_NATIVE=0), real-time factor",
                f"{sources[0]:.1f}x",
                "",
                "",
            ),
            (
                "The same trials on the Python sources, vs bare mj_step",
                f"{sources[1]:.3f}x (the build: {trials_ratio / sources[1]:.2f}x faster)",
                "",
                "",
            ),
        ]
    print(f"Run on {build}.")
    width = max(len(r[0]) for r in rows)
    for name, value, goal, verdict in rows:
        print(f"{name:<{width}}  {value:>36}  {goal:>6}  {verdict}")
    if not args.no_write:
        note = (
            f"Measured on {machine()}, MuJoCo {mujoco.__version__}, by "
            f"`python benchmarks/bench_sim.py` ({args.ik_steps:,} IK steps; {args.rounds} "
            f"rounds of {args.seconds:g} simulated seconds of the scripted reach in mode I "
            f"and of bare mj_step, interleaved; then {args.trial_rounds} rounds of "
            f"{args.trials} trials of the default study, each between two of "
            f"{TRIAL_BARE_STEPS:,} bare mj_steps; one core; rates of "
            f"CPU time, medians over the rounds). Run on {build}."
        )
        write_block("bench_sim", note, rows)
    cell.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
