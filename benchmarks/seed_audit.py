"""The default study on many fresh seeds: how often each safety goal of the recommended
preset is met, and each of the thesis's pairs reproduced, beyond the two reported seeds
(``study.seed_audit``; docs/study.md, "Where the goals stand"). Each seed is a whole
`aa experiment` (the three variants and the floors, without figures), about 17 s with
``--jobs 2`` with the paired runs.

    .venv/bin/python benchmarks/seed_audit.py --seeds 3000-3029 --jobs 2 \\
        --out docs/results/seed-audit/goals.csv --figure docs/images/seed-audit.png
    .venv/bin/python -m adaptive_autonomy.study.doc_tables --write

Prints the table of docs/study.md, then the pooled goals per operator kind (a row a
kind, ``study.seed_audit.pooled_goals_by_kind``: a weakness of one kind shows), with the
kind's focused I over D on the same trials as a last column and its 95 % interval over
the kind's subjects. ``--out`` also writes the rows (one a seed) that the table is
rendered from, and beside them pooled.json: the goals of all the seeds' trials taken as
one study (``study.seed_audit.pooled_goals``), the best estimate of what the preset does
on this population, and the same per kind; and paired.csv, a row for each paired run:
each seed's focused trials also run once in I and once in D (the same trials), as
``benchmarks/tune_preset.py --paired-focus`` runs them. The reported seeds 2020 and 2021
and the tuning seeds (7, 11, 4000-4019) are refused: the
point is seeds that no choice was made on.

``--param OPTION=VALUE`` (repeatable) runs the recommended variant with other values of
its inference's options, as ``tune_preset.py`` does, to weigh a change on many seeds;
``--tune`` weighs the preset as it is, for the comparison. Then the audit's own seeds
(3000-3029) and the reported ones are refused, and the tuning seeds 4000-4019 are the
ones to use::

    .venv/bin/python benchmarks/seed_audit.py --seeds 4000-4019 --tune
    .venv/bin/python benchmarks/seed_audit.py --seeds 4000-4019 --param still_mps=0.5
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from adaptive_autonomy.cli.common import UsageError, parse_params, progress_bar
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study.analysis import read_samples
from adaptive_autonomy.study.doc_tables import RESULTS
from adaptive_autonomy.study.experiment import run_experiment
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.study.seed_audit import (
    AUDIT_SEEDS,
    RESERVED_SEEDS,
    audit_figure,
    audit_row,
    audit_table,
    kinds_table,
    paired_parts,
    paired_rows,
    pooled_goals,
    pooled_goals_by_kind,
    pooled_record,
    reported_rows,
    write_paired,
    write_pooled,
    write_rows,
)
from adaptive_autonomy.trials.config import StudyConfig, load_config
from adaptive_autonomy.trials.protocol import plan_trials


def parse_seeds(text: str) -> list[int]:
    """``3000-3029`` or ``3000,3005,3010`` (or both, comma-separated)."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.strip().partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return seeds


def paired_focus(config: StudyConfig, jobs: int) -> list[dict[str, Any]]:
    """Every focused trial of the plan run in I and in D with the study's recommended
    variant (the same subject, seed and link): paired.csv's rows of the seed
    (``study.seed_audit.paired_rows``). The study compares I's focused trials with D's,
    which are other trials; this does not."""
    behaviour = replace(preset("recommended"), inference=config.recommended_inference)
    specs = [s for s in plan_trials(config) if not s.distractor]
    runs = [
        [
            o.row
            for o in run_trials(
                [replace(s, mode=m) for s in specs], config, "paired", behaviour, jobs=jobs
            )
        ]
        for m in "ID"
    ]
    return paired_rows(config.seed, runs[0], runs[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seeds", default="3000-3029", help="seeds: 3000-3029 or 1,2,5")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--config", help="a study TOML (default: the default study)")
    ap.add_argument("--out", type=Path, help="write the rows here (CSV)")
    ap.add_argument("--param", action="append", default=[], metavar="OPTION=VALUE",
                    help="an InferenceConfig option over the recommended variant's")  # fmt: skip
    ap.add_argument("--figure", type=Path, help="also draw the audit to this PNG")
    ap.add_argument("--tune", action="store_true",
                    help="weigh the preset on the tuning seeds (implied by --param)")  # fmt: skip
    args = ap.parse_args(argv)
    weigh = args.tune or bool(args.param)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: give 3000-3029 or 1,2,5")
    if not seeds:
        ap.error(f"--seeds {args.seeds!r} names no seed (a range runs low-high)")
    reserved = sorted(set(seeds) & RESERVED_SEEDS)
    if reserved and not weigh:
        ap.error(f"seeds {reserved} are reported or tuned on: audit others")
    taken = sorted(set(seeds) & (AUDIT_SEEDS | {2020, 2021}))
    if taken and weigh:
        ap.error(f"seeds {taken} are reported or the audit's: weigh changes on others")
    try:
        base = load_config(args.config)
        over = parse_params(args.param)
        if over:
            inference = InferenceConfig(**{**base.recommended_inference.to_dict(), **over})
            base = replace(base, recommended_inference=inference)
    except (TypeError, ConfigError, UsageError, OSError) as exc:
        ap.error(str(exc))
    rows: list[dict[str, Any]] = []
    parts, all_paired = [], []
    for n, seed in enumerate(seeds, start=1):

        def progress(
            stage: str, done: int, total: int, at: str = f"seed {seed} ({n}/{len(seeds)})"
        ) -> None:
            progress_bar(f"{at} {stage}", done, total)

        with tempfile.TemporaryDirectory() as scratch:
            summary = run_experiment(replace(base, seed=seed), scratch, jobs=args.jobs,
                                     figures=False, progress=progress)  # fmt: skip
            with (Path(scratch) / "trials.csv").open(newline="") as fh:
                trials = [r for r in csv.DictReader(fh) if r["variant"] == "recommended"]
            samples = read_samples(Path(scratch) / "samples.csv")["recommended"]
        progress("focused trials in I and D", 0, 1)
        mine = paired_focus(replace(base, seed=seed), args.jobs)
        paired = [(r["I_time_s"], r["D_time_s"]) for r in mine]
        failed = (sum(r["I_success"] == 0 for r in mine), sum(r["D_success"] == 0 for r in mine))
        progress("focused trials in I and D", 1, 1)
        rows.append(audit_row(seed, summary, paired, failed))
        parts.append((seed, trials, samples))
        all_paired += mine
    reported = reported_rows(RESULTS)
    total = sum(len(t) for _, t, _ in parts)
    pairs, kinds, subjects = paired_parts(all_paired)
    pooled = pooled_record(
        pooled_goals(parts), seeds, total, pairs, pooled_goals_by_kind(parts), kinds, subjects
    )
    if args.out:
        write_rows(rows, args.out)
        write_pooled(pooled, args.out.with_name("pooled.json"))
        write_paired(all_paired, args.out.with_name("paired.csv"))
    if args.figure:
        audit_figure(rows, reported, args.figure)
    print(audit_table(rows, reported, pooled))
    kinds = kinds_table(pooled)
    if kinds:
        print(f"\nPer operator kind, all {total} trials pooled:\n\n{kinds}", end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
