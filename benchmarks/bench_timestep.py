"""What a longer physics step would buy: the default study's first trials (recommended
preset) on one core with the physics at 2 ms (the model's) and at longer steps, the
controller at 125 Hz throughout (substeps = 8 ms / the step). Prints each one's
real-time factor in CPU time, successes and mean completion time; writes nothing. The
cell keeps 2 ms: a longer step changes the contacts, so the study's conclusions would
have to be checked again (docs/sim.md) before one could be adopted.

    .venv/bin/python benchmarks/bench_timestep.py            # 2, 4 and 8 ms
    .venv/bin/python benchmarks/bench_timestep.py --trials 80
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from adaptive_autonomy.presets import preset
from adaptive_autonomy.sim import Cell, CellConfig, scene
from adaptive_autonomy.sim.scene import SceneConfig
from adaptive_autonomy.study import runner
from adaptive_autonomy.trials.config import load_config
from adaptive_autonomy.trials.protocol import plan_trials

CONTROL_S = 0.008


def run(step_s: float, trials: int) -> tuple[float, int, float]:
    """(real-time factor in CPU time, successes, mean completion time [s]) of the first
    ``trials`` trials with the physics at ``step_s``."""
    default = scene.DT
    scene.DT = step_s  # read when the scene's MJCF is written
    try:
        cell = Cell(CellConfig(scene=SceneConfig(cups=1), substeps=round(CONTROL_S / step_s)))
    finally:
        scene.DT = default
    config = load_config(None)
    specs = plan_trials(config)[:trials]
    behaviour = preset("recommended")
    runner.run_trial(specs[0], config, "t", behaviour, cell=cell)  # warm: numba, caches
    t0 = time.process_time()
    rows = [runner.run_trial(s, config, "t", behaviour, cell=cell).row for s in specs]
    cpu = time.process_time() - t0
    times = [float(r["completion_time_s"]) for r in rows]
    return sum(times) / cpu, sum(int(r["success"]) for r in rows), statistics.mean(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=40, help="trials per step (default 40)")
    ap.add_argument("--steps-ms", type=float, nargs="+", default=[2.0, 4.0, 8.0],
                    help="physics steps to try [ms]; each must divide 8 ms")  # fmt: skip
    args = ap.parse_args(argv)
    for ms in args.steps_ms:
        if ms <= 0 or abs(CONTROL_S / (ms / 1000) - round(CONTROL_S / (ms / 1000))) > 1e-9:
            ap.error(f"--steps-ms: {ms:g} ms does not divide the 8 ms control period")
    print("| physics step | real-time factor (CPU time) | successes | mean completion time |")
    print("| --- | --- | --- | --- |")
    for ms in args.steps_ms:
        rtf, ok, mean = run(ms / 1000, args.trials)
        print(f"| {ms:g} ms | {rtf:.1f}x | {ok} of {args.trials} | {mean:.2f} s |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
