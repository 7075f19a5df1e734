"""``aa experiment`` and ``aa analyze``: the simulated study and its statistics."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from .common import (
    MissingData,
    UsageError,
    add_import_option,
    import_modules,
    parse_params,
    positive_int,
    progress_bar,
    seed_number,
    warn_operator_kinds,
)
from .sweep import add_executor_options, executor_from

if TYPE_CHECKING:
    from ..config import InferenceConfig
    from ..trials.config import StudyConfig


def run(args: argparse.Namespace) -> int:
    from ..study.experiment import run_experiment
    from ..trials.config import StudyConfig, load_config
    from ..trials.protocol import plan_trials

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.force:
        raise UsageError(
            f"{out} exists and is not empty: choose another --out, or --force to overwrite it"
        )
    if args.record and (out / "bags").exists() and any((out / "bags").iterdir()):
        # (--force does not delete recordings, and a bag needs a new folder)
        raise UsageError(
            f"{out}/bags holds an earlier study's bags: move or remove it, or choose another --out"
        )
    modules = import_modules(args.imports)
    config = load_config(args.config)
    if args.config is not None and config == StudyConfig():
        print(
            f"aa experiment: {args.config} sets nothing but the defaults: running the default "
            f"study ({config.subjects} subjects x {config.trials} trials, modes "
            f"{' '.join(config.modes)}, seed {config.seed}; all of it is written to "
            f"{args.out}/config.toml)",
            flush=True,
        )
    if args.seed is not None:
        config = replace(config, seed=args.seed)
    if args.subjects is not None:
        config = replace(config, subjects=args.subjects)
    if args.trials is not None:
        config = replace(config, trials=args.trials)
    if args.no_calibration:
        config = replace(config, calibrate=False)
    if args.option:
        config = replace(config, recommended_inference=_with_options(config, args.option))
    t0 = time.monotonic()
    lead = config.recommended_inference  # (the variant whose gaze lead a jitter fools)
    warn_operator_kinds("aa experiment", [(s, config.cups, lead) for s in plan_trials(config)])
    executor = executor_from(args, 2, modules) if args.ray is not None else None
    try:
        summary = run_experiment(
            config, args.out, jobs=args.jobs, progress=progress_bar, record=args.record,
            samples_format=args.format, executor=executor,
        )  # fmt: skip
    finally:
        if executor is not None:
            executor.close()
    took = time.monotonic() - t0
    print_summary(summary)
    print(
        f"wrote {args.out}/: trials.csv, samples.{args.format}, summary.json, report.html "
        f"({took:.1f} s)"
    )
    return 0


def _with_options(config: StudyConfig, items: list[str]) -> InferenceConfig:
    """The recommended variant's inference with the ``--option`` items over it."""
    from ..config import InferenceConfig
    from ..errors import ConfigError

    try:
        values = {**config.recommended_inference.to_dict(), **parse_params(items, "--option")}
        return InferenceConfig.from_dict(values)
    except ConfigError as exc:
        raise UsageError(f"--option: {exc}") from None


def run_analyze(args: argparse.Namespace) -> int:
    from ..study.analysis import analyze

    folder = Path(args.folder)
    if not (folder / "trials.csv").exists():
        raise MissingData(f"{folder} has no trials.csv (run aa experiment first)")
    sampled = (folder / "samples.csv").exists() or (folder / "samples.parquet").exists()
    if not sampled:
        if _read_from_samples(folder / "summary.json") and not args.force:
            raise MissingData(
                f"{folder} has no samples.csv or samples.parquet, and its summary.json holds "
                "figures read from them (detection AUC, the drop after the head turns, "
                "false alarms) that this analysis could not recompute: put the samples "
                "back, or give --force to replace it with a summary without them"
            )
        print(
            f"{folder} has no samples.csv or samples.parquet: the figures read from "
            "per-sample alpha (detection AUC, the drop after the head turns, false "
            "alarms) are left out"
        )
    summary = analyze(folder, figures=not args.no_figures)
    if summary.get("lacking_columns"):
        print(
            f"{folder}/trials.csv lacks {', '.join(summary['lacking_columns'])} (written by an "
            "earlier version): the figures of those columns are left out"
        )
    print_summary(summary)
    print(f"wrote {folder}/summary.json" + ("" if args.no_figures else " and report.html"))
    return 0


def _read_from_samples(path: Path) -> bool:
    """Whether a summary.json holds figures that were read from per-sample alpha (a
    variant's detection AUC); False for no file, or one that is not a summary."""
    try:
        variants = json.loads(path.read_text()).get("variants", {})
        return any(isinstance(v, dict) and v.get("auc") is not None for v in variants.values())
    except (OSError, ValueError, AttributeError):
        return False


def _f(x: object, fmt: str) -> str:
    return format(x, fmt) if isinstance(x, (int, float)) else "-"


def print_summary(summary: dict) -> None:
    """One line per variant: the study's headline figures."""
    options = summary.get("recommended_options")
    if options and "recommended" in summary["variants"]:
        said = ", ".join(f"{k}={v}" for k, v in options.items())
        print(f"[recommended] the recommended preset with {said}")
    for name, v in summary["variants"].items():
        ct = {(t["a"], t["b"]): t for t in v["completion_time"]}
        ma = {(t["a"], t["b"]): t for t in v["mean_alpha"]}
        t_11 = ct[("1D", "1I")]
        a_01 = ma[("0I", "1I")]
        auc = v.get("auc")
        auc_text = f"{auc:.3f}" if isinstance(auc, float) else "-"
        sa = v["safety"]
        print(
            f"[{name}] {v['trials']} trials ({counts_text(v['counts'])}): completion 1D "
            f"{_f(t_11['mean_a'], '.2f')} s vs 1I {_f(t_11['mean_b'], '.2f')} s "
            f"(p {_f(t_11['p_student'], '.3g')}); mean alpha 0I {_f(a_01['mean_a'], '.3f')} vs "
            f"1I {_f(a_01['mean_b'], '.3f')} (p {_f(a_01['p_student'], '.3g')}); detection AUC "
            f"{auc_text}; distracted path 1I {_f(sa['path_1I_mean_m'], '.3f')} m vs 1D "
            f"{_f(sa['path_1D_mean_m'], '.3f')} m"
        )
        sg = v.get("safety_goals")
        if sg:
            from ..study.goals import LABELS as GOAL_LABELS  # (scipy: not at start-up)

            bits = [
                f"{GOAL_LABELS.get(k, k)} {_f(g['value'], '.3f')} "
                f"({'met' if g['met'] else 'NOT met'})"
                for k, g in sg["goals"].items()
            ]
            print(f"  safety goals {sg['met']}/{sg['of']} met: " + "; ".join(bits))
        by_kind = v.get("safety_goals_by_kind") or {}
        if len(by_kind) > 1:
            print("  by operator kind (goals met; report.html has the figures): " + ", ".join(
                f"{kind} {g['met']}/{g['of']}" for kind, g in by_kind.items()
            ))  # fmt: skip


def counts_text(counts: dict[str, int]) -> str:
    """Trials per condition, in words: "0D 21, 0I 21, ..."."""
    return ", ".join(f"{c} {n}" for c, n in counts.items() if n)


def add(sub: argparse._SubParsersAction) -> None:
    ex = sub.add_parser(
        "experiment",
        help="run the thesis's 2x2 study (and the shared mode S) on simulated operators and "
        "write a report",
        description=(
            "Run the thesis's study in silico: simulated subjects x trials with the "
            "conditions (distractor 0/1 x mode D/I/S) drawn at random per trial and hidden "
            "from the operator model, in the MuJoCo cell, with the thesis preset, the "
            "thesis with d0 and s0 calibrated on separate trials, and the recommended "
            "preset, on the same trials; the floor of each distracted trial and the safety "
            "goals; write trials.csv, samples.csv, summary.json, figures and report.html. "
            "Needs the [sim] and [study] extras."
        ),
    )
    ex.add_argument("--config", help="study TOML (default: the built-in thesis study)")
    add_import_option(ex)
    ex.add_argument("--out", default="results", help="results folder (default results/)")
    ex.add_argument(
        "--force", action="store_true", help="overwrite the results folder if it exists"
    )
    add_executor_options(ex)
    ex.add_argument("--seed", type=seed_number, help="override the study's seed (default 2020)")
    ex.add_argument("--subjects", type=positive_int, help="override the number of subjects")
    ex.add_argument("--trials", type=positive_int, help="override the trials per subject")
    ex.add_argument("--no-calibration", action="store_true", help="skip the calibrated variant")
    ex.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an option of the recommended variant's inference, over the recommended preset "
        "and the study file's [recommended_inference] (for example release_s=0.4, or "
        "surface_z=null); repeat for more. Written to OUT/config.toml, which aa view reads",
    )
    ex.add_argument(
        "--record", action="store_true", help="also record every trial to a bag under OUT/bags/"
    )
    ex.add_argument(
        "--format",
        choices=("csv", "parquet"),
        default="csv",
        help="the per-sample table: samples.csv (default) or samples.parquet (a tenth of "
        "the size, read faster; needs the [io] extra: pyarrow); aa analyze reads either",
    )
    ex.set_defaults(func=run)

    an = sub.add_parser(
        "analyze",
        help="rerun the statistics and the report on a results folder",
        description=(
            "Read trials.csv (and samples.csv) of a results folder, from aa experiment or "
            "from the console's experiment mode, and write summary.json, figures and "
            "report.html."
        ),
    )
    an.add_argument("folder", help="results folder with trials.csv")
    an.add_argument("--no-figures", action="store_true", help="statistics only (no matplotlib)")
    an.add_argument(
        "--force",
        action="store_true",
        help="without samples.csv, replace a summary.json that holds figures read from "
        "the samples (by default the command refuses, so that they are not lost)",
    )
    an.set_defaults(func=run_analyze)
