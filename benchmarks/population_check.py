"""The recommended preset on populations other than the one it was tuned on, on a tuning
seed (never a reported one): the default study with one [population] range changed at a
time (docs/study.md, "The simulated population"), or the distractor placed nearer the
work (``distractor_azimuth_deg``), its safety goals, and focused I over D on the same
trials (``tune_preset.py --paired-focus``). A held-out operator will differ from ours in
ways we cannot know; these are the ways we can name.

    .venv/bin/python benchmarks/population_check.py --seed 7 --seed 11
    .venv/bin/python benchmarks/population_check.py --seed 7 --variant "head gain 0.3-0.6"
    .venv/bin/python benchmarks/population_check.py --seed 7 --param still_mps=0.8
    .venv/bin/python benchmarks/population_check.py --seed 7 --white-jitter 3 \
        --variant "the default population"
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import replace

from adaptive_autonomy.cli.common import UsageError, parse_params
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study.experiment import run_experiment
from adaptive_autonomy.study.goals import goal_cell
from adaptive_autonomy.trials.config import StudyConfig
from tune_preset import paired_focus_ratio

DEG = math.pi / 180
#: Each variant: the [population] ranges it changes.
VARIANTS: dict[str, dict[str, list[float]]] = {
    "the default population": {},
    "head noise 1-3 deg": {"head_noise_rad": [1 * DEG, 3 * DEG]},
    "head noise 3-6 deg": {"head_noise_rad": [3 * DEG, 6 * DEG]},
    "head gain 0.3-0.6": {"head_gain": [0.3, 0.6]},
    "slow head turns 0.5-0.9 s": {"turn_s": [0.5, 0.9]},
    "fast reactions and turns": {"reaction_s": [0.15, 0.3], "turn_s": [0.15, 0.25]},
    "noisy hand 4-10 mm, 2.5-5 deg": {
        "hand_noise_m": [0.004, 0.01],
        "aim_noise_rad": [2.5 * DEG, 5 * DEG],
    },
    "distractor 50-70 deg left": {},
    "distractor 70-100 deg left": {},
}
#: The variants that change the study's other parameters: (name, [study] keys).
STUDY_VARIANTS: dict[str, dict[str, tuple[float, float]]] = {
    "distractor 50-70 deg left": {"distractor_azimuth_deg": (50.0, 70.0)},
    "distractor 70-100 deg left": {"distractor_azimuth_deg": (70.0, 100.0)},
}
#: The columns: (goal key, heading).
COLUMNS = (
    ("path_I_over_D", "path I / D"),
    ("path_S_over_D", "path S / D"),
    ("focused_time_I_over_D", "focused I / D"),
    ("focused_time_S_over_D", "focused S / D"),
    ("success_1I", "success 1I"),
    ("success_1S", "success 1S"),
    ("alpha_drop_after_turn_s", "drop [s]"),
    ("focused_false_alarms", "false alarms"),
    ("auc", "AUC"),
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, action="append", help="a tuning seed (default 7)")
    ap.add_argument("--variant", action="append", choices=list(VARIANTS),
                    help="a variant (default: all)")  # fmt: skip
    ap.add_argument("--param", action="append", default=[], metavar="OPTION=VALUE",
                    help="an InferenceConfig option over the recommended preset's")  # fmt: skip
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--white-jitter", type=float, metavar="DEG",
                    help="every kind's head with white noise of DEG a sample on its yaw and "
                    "pitch (benchmarks/white_jitter.py; the kinds' own parameters at their "
                    "defaults)")  # fmt: skip
    args = ap.parse_args(argv)
    kinds: dict[str, tuple[str, ...]] = {}
    if args.white_jitter is not None:
        from white_jitter import register

        kinds["operators"] = register(args.white_jitter)
        print(f"every kind's head with {args.white_jitter:g}° of white jitter a sample")
    seeds = args.seed or [7]
    if {2020, 2021} & set(seeds):
        ap.error("2020 and 2021 are the reported seeds: check on others")
    behaviour = preset("recommended")
    try:
        over = parse_params(args.param)
        inference = InferenceConfig(**{**behaviour.inference.to_dict(), **over})
    except (TypeError, ConfigError, UsageError) as exc:
        ap.error(str(exc))
    behaviour = replace(behaviour, inference=inference)
    if args.param:
        print(f"recommended with {', '.join(args.param)}")
    heads = [h for _, h in COLUMNS]
    heads += ["focused I / D, same trials", "goals met"]
    print("| population | seed | " + " | ".join(heads) + " |")
    print("| --- | --- |" + " --- |" * len(heads))
    for name in args.variant or list(VARIANTS):
        for seed in seeds:
            config = StudyConfig(
                seed=seed, calibrate=False, population=VARIANTS[name],
                **STUDY_VARIANTS.get(name, {}), **kinds,  # type: ignore[arg-type]
            )  # fmt: skip
            with tempfile.TemporaryDirectory() as out:
                summary = run_experiment(
                    config, out, jobs=args.jobs, figures=False, recommended=behaviour
                )
            goals = summary["variants"]["recommended"]["safety_goals"]["goals"]
            cells = [goal_cell(k, goals[k], digits=3) for k, _ in COLUMNS]
            met = sum(bool(g["met"]) for g in goals.values())
            paired = paired_focus_ratio(replace(config, seed=seed), behaviour)
            cells += [f"{paired:.3f}", f"{met} of {len(goals)}"]
            print(f"| {name} | {seed} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
