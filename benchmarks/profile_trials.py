"""Where a whole study trial spends its time: cProfile over the default study's first
trials (recommended preset, one core), the functions with the most time of their own and
the stages' cumulative shares. The profiler slows Python more than it slows mj_step, so
read the shares as an order, not as the unprofiled split (bench_sim.py gives the rates).

    .venv/bin/python benchmarks/profile_trials.py --trials 30
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys

from adaptive_autonomy.presets import preset
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.trials.protocol import plan_trials

#: Cumulative figures worth a line of their own: (label, file suffix, function).
STAGES = (
    ("mj_step (the physics)", "~", "<built-in method mujoco._functions.mj_step>"),
    ("Pipeline.step (inference, autonomy, arbitration)", "pipeline.py", "step"),
    ("the operators' sample", "operators/models.py", "sample"),
    ("the IK step", "sim/controller.py", "step"),
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30, help="trials of the default study")
    ap.add_argument("--top", type=int, default=25, help="functions to list")
    args = ap.parse_args(argv)

    cfg = StudyConfig()
    specs = plan_trials(cfg)[: args.trials]
    behaviour = preset("recommended")
    run_trials(specs[:1], cfg, "recommended", behaviour)  # warm: the cell, numba
    prof = cProfile.Profile()
    prof.enable()
    out = run_trials(specs, cfg, "recommended", behaviour)
    prof.disable()
    simulated = sum(float(o.row["completion_time_s"]) for o in out)
    stats = pstats.Stats(prof)
    total = stats.total_tt
    print(f"{len(out)} trials, {simulated:.1f} simulated s, {total:.2f} s profiled")
    table = stats.stats
    for label, suffix, name in STAGES:
        cum = sum(v[3] for (f, _, fn), v in table.items() if fn == name and f.endswith(suffix))
        print(f"  {label:<52} {cum:6.2f} s  {100 * cum / total:5.1f} % (cumulative)")
    print()
    stats.sort_stats("tottime").print_stats(args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
