"""Where a distracted trial's gripper path goes, on a tuning seed (never a reported one):
each distracted trial of the study's plan in mode I (or S) with the recommended preset,
its path while the operator looks away split at the pipeline's samples into the stretch
before alpha first falls below 0.5, the stretch while it is below, and the stretch after
it rose again (the operator still away or turning back). Per operator kind.

    .venv/bin/python benchmarks/path_split.py --seed 7
    .venv/bin/python benchmarks/path_split.py --seed 11 --mode S
    .venv/bin/python benchmarks/path_split.py --seed 7 --mode S \
        --config examples/distractor-near.toml
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from collections import defaultdict
from dataclasses import replace

from adaptive_autonomy.cli.common import progress_bar
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study.runner import cell_for, run_trial
from adaptive_autonomy.trials.config import load_config
from adaptive_autonomy.trials.protocol import plan_trials

PARTS = ("before alpha < 0.5", "while below", "after it rose")


def split_trial(spec, config, behaviour, threshold):  # type: ignore[no-untyped-def]
    """The trial's distracted path [m] in the three stretches of ``PARTS``."""
    cell = cell_for(config.cups)
    log: list[tuple[float, float, list[float]]] = []

    def listen(sample, command, robot) -> None:  # type: ignore[no-untyped-def]
        log.append((float(cell.t), command.user.alpha, cell.tcp_position().tolist()))

    out = run_trial(spec, config, "split", behaviour, cell=cell, listeners=[listen])
    start, end = out.row["distraction_start_s"], out.row["distraction_end_s"]
    parts = [0.0, 0.0, 0.0]
    fell = False
    for (_, a0, p0), (t1, _, p1) in itertools.pairwise(log):
        if not start <= t1 <= end:
            continue
        fell = fell or a0 < threshold
        parts[0 if not fell else (1 if a0 < threshold else 2)] += math.dist(p0, p1)
    return parts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7, help="the plan's seed (default 7)")
    ap.add_argument("--mode", default="I", choices=("I", "S"), help="the mode (default I)")
    ap.add_argument("--config", help="a study TOML (default: the default study)")
    args = ap.parse_args(argv)
    if args.seed in (2020, 2021):
        ap.error("2020 and 2021 are the reported seeds: measure on others")
    try:
        config = replace(load_config(args.config), seed=args.seed, calibrate=False)
    except (ConfigError, OSError) as exc:
        ap.error(str(exc))
    behaviour = preset("recommended")
    sums: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
    specs = [s for s in plan_trials(config) if s.distractor and s.mode == args.mode]
    progress_bar("trials", 0, len(specs))
    for n, spec in enumerate(specs, start=1):
        parts = split_trial(spec, config, behaviour, config.alpha_threshold)
        for kind in (spec.kind, "all"):
            sums[kind] = [a + b for a, b in zip(sums[kind], parts, strict=True)]
        progress_bar("trials", n, len(specs))
    print(f"seed {args.seed}, mode {args.mode}, recommended: distracted path [m] and share")
    print("| kind | " + " | ".join(PARTS) + " |")
    print("| --- |" + " --- |" * len(PARTS))
    for kind in [*sorted(k for k in sums if k != "all"), "all"]:
        total = sum(sums[kind]) or 1.0
        cells = [f"{v:.3f} ({100 * v / total:.0f} %)" for v in sums[kind]]
        print(f"| {kind} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
