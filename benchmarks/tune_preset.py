"""Try other values of a preset's options on a tuning seed (never a reported one): how
the recommended preset's values were chosen (docs/method.md, "Presets").

Two measurements:

- the default: the study (``aa experiment`` without the calibrated variant) on
  ``--seed``, with the preset and the ``--param`` options as its "recommended" variant;
  prints the safety goals, overall and per operator kind;
- ``--paired-focus``: every focused trial of the study's plan run once in I and once in
  D (same subject, seed and link), per kind. The study compares I's focused trials with
  D's, which are other trials, so its ratio carries the spread between trials; this one
  does not.

    .venv/bin/python benchmarks/tune_preset.py --seed 11
    .venv/bin/python benchmarks/tune_preset.py --seed 11 --param gaze_lead_gain=1
    .venv/bin/python benchmarks/tune_preset.py --seed 7 --paired-focus --param still_mps=0.1
    .venv/bin/python benchmarks/tune_preset.py --config examples/goal-first.toml --seed 7
    .venv/bin/python benchmarks/tune_preset.py --seed 7 --i-speed 0.4,0.7
    .venv/bin/python benchmarks/tune_preset.py --seed 7 --import examples/operator_apart.py \
        --config examples/operator-apart.toml --param agreement_m=0
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import defaultdict
from dataclasses import replace

from adaptive_autonomy.arbitration import SpeedPolicy
from adaptive_autonomy.cli.common import (
    UsageError,
    add_import_option,
    import_modules,
    parse_params,
    progress_bar,
)
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.presets import Preset, preset
from adaptive_autonomy.study.experiment import run_experiment
from adaptive_autonomy.study.goals import goals_markdown, kinds_markdown
from adaptive_autonomy.study.runner import run_trial
from adaptive_autonomy.trials.config import StudyConfig, load_config
from adaptive_autonomy.trials.protocol import plan_trials


def paired_times(config: StudyConfig, behaviour: Preset) -> dict[str, list[tuple[float, float]]]:
    """Every focused trial's completion time in I and in D (same trial), per kind."""
    times: dict[str, list[tuple[float, float]]] = defaultdict(list)
    specs = [s for s in plan_trials(config) if not s.distractor]
    progress_bar("focused trials", 0, len(specs))
    for n, spec in enumerate(specs, start=1):
        rows = [run_trial(replace(spec, mode=m), config, "paired", behaviour).row for m in "ID"]
        t = [float(r["completion_time_s"]) for r in rows]
        times[spec.kind].append((t[0], t[1]))
        progress_bar("focused trials", n, len(specs))
    return times


def _ratio(pairs: list[tuple[float, float]]) -> float:
    return sum(i for i, _ in pairs) / sum(d for _, d in pairs)


def paired_focus_ratio(config: StudyConfig, behaviour: Preset) -> float:
    """Focused completion time of I over D on the same trials, all kinds."""
    return _ratio([x for v in paired_times(config, behaviour).values() for x in v])


def paired_focus(config: StudyConfig, behaviour: Preset) -> str:
    """Focused completion time of I over D on the same trials, per kind."""
    times = paired_times(config, behaviour)
    lines = ["| kind | trials | focused time, I / D (same trials) |", "| --- | --- | --- |"]
    every = [x for v in times.values() for x in v]
    for kind, pairs in [*sorted(times.items()), ("all", every)]:
        lines.append(f"| {kind} | {len(pairs)} | {_ratio(pairs):.3f} |")
    return "\n".join(lines)


def speed_policy(text: str) -> SpeedPolicy:
    """A speed policy from "LOW,HIGH" (argparse type)."""
    try:
        low, high = (float(v) for v in text.split(","))
        return SpeedPolicy(low, high)
    except (ValueError, ConfigError) as exc:
        raise argparse.ArgumentTypeError(f"want LOW,HIGH, 0 <= LOW < HIGH <= 1: {exc}") from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=11, help="the plan's seed (default 11)")
    ap.add_argument("--config", help="a study TOML (default: the default study)")
    ap.add_argument("--preset", default="recommended", help="the preset (default recommended)")
    ap.add_argument("--param", action="append", default=[], metavar="OPTION=VALUE",
                    help="an InferenceConfig option over the preset's (repeatable)")  # fmt: skip
    ap.add_argument("--i-speed", type=speed_policy, metavar="LOW,HIGH",
                    help="mode I's speed rule: 0 at alpha <= LOW, 1 at >= HIGH")  # fmt: skip
    ap.add_argument("--s-speed", type=speed_policy, metavar="LOW,HIGH",
                    help="mode S's speed policy over the preset's")  # fmt: skip
    ap.add_argument("--paired-focus", action="store_true",
                    help="the focused trials in I and in D instead of the study")  # fmt: skip
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument(
        "--out",
        metavar="DIR",
        help="keep the study's trials.csv and summary.json here (default: not kept)",
    )
    add_import_option(ap)
    args = ap.parse_args(argv)
    try:
        import_modules(args.imports)  # operator kinds of one's own, before the config
    except UsageError as exc:
        ap.error(str(exc))
    if args.seed in (2020, 2021):
        ap.error("2020 and 2021 are the reported seeds: tune on others")
    try:
        over = parse_params(args.param)
        behaviour = preset(args.preset)
        inference = InferenceConfig(**{**behaviour.inference.to_dict(), **over})
    except (TypeError, ConfigError, UsageError) as exc:
        ap.error(str(exc))
    behaviour = replace(behaviour, inference=inference)
    if args.i_speed is not None:
        behaviour = replace(behaviour, inference_speed=args.i_speed)
    if args.s_speed is not None:
        behaviour = replace(behaviour, shared_speed=args.s_speed)
    try:
        config = replace(load_config(args.config), seed=args.seed, calibrate=False)
    except (ConfigError, OSError) as exc:
        ap.error(str(exc))
    changes = [*args.param]
    changes += [f"I speed {args.i_speed.low}-{args.i_speed.high}"] if args.i_speed else []
    changes += [f"S speed {args.s_speed.low}-{args.s_speed.high}"] if args.s_speed else []
    extra = f" with {', '.join(changes)}" if changes else ""
    print(f"seed {args.seed}, {args.preset}{extra}")
    if args.paired_focus:
        print(paired_focus(config, behaviour))
        return 0
    with tempfile.TemporaryDirectory() as scratch:
        summary = run_experiment(
            config, args.out or scratch, jobs=args.jobs, figures=False, recommended=behaviour,
            progress=progress_bar,
        )  # fmt: skip
    # The tables of docs/study.md: the goals of both variants, then the recommended per kind.
    print(goals_markdown(summary))
    print(kinds_markdown(summary, "recommended"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
