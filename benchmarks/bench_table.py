"""What the table's collision costs: the cell with its top as a plane (the default,
``SceneConfig.table = "plane"``) against the table as its box and the floor
(``table="box"``), measured in one process, the rounds interleaved, in CPU time.

- *mj_step on a study's states*: the physics states (positions, velocities, controls,
  warm starts) of every control tick of the default study's first trials are recorded
  once, and each model steps from each of them: the same contacts for both, the cup
  standing, pushed and held.
- *Whole trials*: the same trials run to their success or time-out in each cell
  (recommended preset), as simulated seconds per CPU second.

Writes the figures to docs/performance.md (``--no-write`` to only print them).

    .venv/bin/python benchmarks/bench_table.py [--trials 12] [--rounds 9]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy.presets import preset
from adaptive_autonomy.sim import Cell, CellConfig
from adaptive_autonomy.sim.scene import SceneConfig
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trial
from adaptive_autonomy.trials.protocol import plan_trials
from bench_inference import machine, write_block

TABLES = ("plane", "box")


def record_states(cell: Cell, specs, cfg) -> list[tuple]:  # type: ignore[no-untyped-def]
    """Every mj_step call's starting state while the trials run in ``cell``."""
    states: list[tuple] = []
    real = mujoco.mj_step

    def recording(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        states.append((d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.qacc_warmstart.copy(), nstep))
        real(m, d, nstep)

    mujoco.mj_step = recording
    try:
        for spec in specs:
            run_trial(spec, cfg, "recommended", preset("recommended"), cell=cell)
    finally:
        mujoco.mj_step = real
    return states


def time_steps(cell: Cell, states: list[tuple]) -> float:
    """CPU time per physics step from each recorded state [s]."""
    m, d = cell.model, cell.data
    spent, steps = 0.0, 0
    for qpos, qvel, ctrl, warm, n in states:
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.ctrl[:] = ctrl
        d.qacc_warmstart[:] = warm
        t0 = time.process_time()
        mujoco.mj_step(m, d, n)
        spent += time.process_time() - t0
        steps += n
    return spent / steps


def time_trials(cell: Cell, specs, cfg) -> float:  # type: ignore[no-untyped-def]
    """The trials' simulated seconds per CPU second in ``cell``."""
    t0 = time.process_time()
    sim = sum(
        float(
            run_trial(s, cfg, "recommended", preset("recommended"), cell=cell).row[
                "completion_time_s"
            ]
        )
        for s in specs
    )
    return sim / (time.process_time() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=12, help="study trials (default 12)")
    ap.add_argument("--rounds", type=int, default=9, help="interleaved rounds (default 9)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)

    cfg = StudyConfig()
    specs = plan_trials(cfg)[: args.trials]
    cells = {t: Cell(CellConfig(scene=SceneConfig(table=t))) for t in TABLES}
    states = record_states(cells["plane"], specs, cfg)
    step: dict[str, list[float]] = {t: [] for t in TABLES}
    rtf: dict[str, list[float]] = {t: [] for t in TABLES}
    for _ in range(args.rounds):
        for t in TABLES:
            step[t].append(time_steps(cells[t], states))
            rtf[t].append(time_trials(cells[t], specs, cfg))
    step_ratio = statistics.median(p / b for p, b in zip(step["plane"], step["box"], strict=True))
    rtf_ratio = statistics.median(p / b for p, b in zip(rtf["plane"], rtf["box"], strict=True))
    med = {t: (statistics.median(step[t]) * 1e6, statistics.median(rtf[t])) for t in TABLES}
    rows = [
        (f"mj_step on the study's states, table {t}", f"{med[t][0]:.1f} µs a step", "", "")
        for t in TABLES
    ]
    rows.append(
        ("mj_step, plane over box (median of the rounds' ratios)", f"{step_ratio:.2f}x", "", "")
    )
    rows += [(f"whole trials, table {t}", f"{med[t][1]:.1f}x real time", "", "") for t in TABLES]
    rows.append(
        ("whole trials, plane over box (median of the rounds' ratios)", f"{rtf_ratio:.2f}x", "", "")
    )
    for a, b, _, _ in rows:
        print(f"{a}: {b}")
    if not args.no_write:
        note = (
            f"Measured on {machine()}, by `python benchmarks/bench_table.py` (the default "
            f"study's first {args.trials} trials, {len(states):,} recorded control ticks, "
            f"{args.rounds} interleaved rounds, CPU time)."
        )
        write_block("bench_table", note, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
