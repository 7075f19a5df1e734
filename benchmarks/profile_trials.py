"""Where a whole study trial spends its time: cProfile over the default study's first
trials (recommended preset, one core), the functions with the most time of their own and
the stages' cumulative shares. The profiler slows Python more than it slows mj_step, so
read the shares as an order, not as the unprofiled split (bench_sim.py gives the rates).
With ``--split``, no profiler: each stage's own CPU time per simulated second, timed by
wrapping it (a few hundred nanoseconds a call), which is nearer the unprofiled split.

    .venv/bin/python benchmarks/profile_trials.py --trials 30 [--split]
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
    ap.add_argument("--split", action="store_true",
                    help="time each stage by wrapping it instead of profiling")  # fmt: skip
    args = ap.parse_args(argv)
    if args.split:
        return split(args.trials)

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


def split(trials: int) -> int:
    """Each stage's time per simulated second of ``trials`` trials in one process, its
    calls wrapped in timers (``perf_counter``: wall time, on a core the run has to
    itself; the wrapping's own cost is counted in the stage that makes the call)."""
    import collections
    import functools
    import time
    import types

    import mujoco

    from adaptive_autonomy import pipeline
    from adaptive_autonomy.operators import models
    from adaptive_autonomy.sim import cell, controller
    from adaptive_autonomy.trials import rollout

    spent: collections.Counter[str] = collections.Counter()
    calls: collections.Counter[str] = collections.Counter()
    clock = time.perf_counter

    def timed(f, label):  # type: ignore[no-untyped-def]
        @functools.wraps(f)
        def inner(*a, **k):  # type: ignore[no-untyped-def]
            t0 = clock()
            try:
                return f(*a, **k)
            finally:
                spent[label] += clock() - t0
                calls[label] += 1

        return inner

    stages = [
        (pipeline.Pipeline, "step", "Pipeline.step"),
        (controller.IKController, "step", "the IK step"),
        (rollout.Rollout, "tick", "Rollout.tick (IK, physics, watchdog)"),
        (rollout.Rollout, "deliver", "Rollout.deliver (pipeline, listeners)"),
    ]
    stages += [(c, "sample", "the operators' sample") for c in vars(models).values()
               if isinstance(c, type) and "sample" in vars(c)]  # fmt: skip
    for owner, name, label in stages:
        setattr(owner, name, timed(getattr(owner, name), label))
    # The cell's mujoco, with mj_step timed (a built-in: wrapped where the cell calls it).
    names = {n: getattr(mujoco, n) for n in dir(mujoco) if not n.startswith("__")}
    names["mj_step"] = timed(mujoco.mj_step, "mj_step")
    cell.mujoco = types.SimpleNamespace(**names)  # type: ignore[assignment]

    cfg = StudyConfig()
    specs = plan_trials(cfg)[:trials]
    behaviour = preset("recommended")
    run_trials(specs[:1], cfg, "recommended", behaviour)  # warm: the cell, numba
    spent.clear()
    calls.clear()
    t0 = clock()
    out = run_trials(specs, cfg, "recommended", behaviour)
    total = clock() - t0
    simulated = sum(float(o.row["completion_time_s"]) for o in out)
    print(f"{len(out)} trials, {simulated:.1f} simulated s in {total:.2f} s "
          f"({simulated / total:.1f}x real time): {1000 * total / simulated:.2f} ms a "
          "simulated second")  # fmt: skip
    for label, v in spent.most_common():
        print(f"  {label:<40} {1000 * v / simulated:6.2f} ms a simulated second, "
              f"{1e6 * v / calls[label]:6.1f} µs a call")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
