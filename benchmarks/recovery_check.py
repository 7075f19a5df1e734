"""How soon the confidence is back once the operator has looked back: for every
distracted trial in I and S of a study on a tuning seed (never a reported one), the time
from the end of the operator's look away (its ``distraction_interval``) to the first
sample with alpha at or above 0.5, per value of ``gaze_return_deg`` (docs/method.md,
"Presets"). A rule that ends a look away when the head comes back, not when it stops,
must not hold the arm after the operator is back for longer than the release ramp.

    .venv/bin/python benchmarks/recovery_check.py --seed 7
    .venv/bin/python benchmarks/recovery_check.py --seed 7 --config examples/distractor-near.toml
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study.runner import run_trial
from adaptive_autonomy.trials.config import load_config
from adaptive_autonomy.trials.protocol import plan_trials


def recoveries(config, behaviour) -> dict[str, list[float]]:  # type: ignore[no-untyped-def]
    """Per operator kind, each distracted I and S trial's time from the end of its look
    away to alpha >= 0.5 [s] (inf: never, before the trial ended)."""
    out: dict[str, list[float]] = {}
    for spec in plan_trials(config):
        if not spec.distractor or spec.mode == "D":
            continue
        seen: list[tuple[float, float]] = []

        def keep(sample, command, robot, seen=seen):  # type: ignore[no-untyped-def]
            seen.append((sample.t, command.user.alpha))

        row = run_trial(spec, config, "recovery", behaviour, listeners=[keep]).row
        end = float(row["distraction_end_s"])
        t = np.array([a for a, _ in seen])
        alpha = np.array([b for _, b in seen])
        if not end == end or t[-1] < end:  # no look away, or the trial ended before it did
            continue
        back = np.flatnonzero((t >= end) & (alpha >= 0.5))
        out.setdefault(spec.kind, []).append(float(t[back[0]] - end) if back.size else np.inf)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7, help="the plan's seed (default 7)")
    ap.add_argument("--config", help="a study TOML (default: the default study)")
    ap.add_argument("--values", default="0,10,15", help="gaze_return_deg values (default 0,10,15)")
    args = ap.parse_args(argv)
    if args.seed in (2020, 2021):
        ap.error("2020 and 2021 are the reported seeds: check on others")
    config = replace(load_config(args.config), seed=args.seed, calibrate=False)
    base = preset("recommended")
    print("| gaze_return_deg | trials | median [s] | 90th percentile [s] | longest [s] | "
          "longest per kind [s] |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- |")
    for value in (float(v) for v in args.values.split(",")):
        inference = InferenceConfig(**{**base.inference.to_dict(), "gaze_return_deg": value})
        by_kind = recoveries(config, replace(base, inference=inference))
        allv = np.array([v for vs in by_kind.values() for v in vs])
        kinds = ", ".join(f"{k} {max(v):.2f}" for k, v in sorted(by_kind.items()))
        print(f"| {value:g} | {allv.size} | {np.median(allv):.3f} | {np.percentile(allv, 90):.3f} "
              f"| {allv.max():.3f} | {kinds} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
