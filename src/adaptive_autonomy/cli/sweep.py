"""``aa sweep``: the study over a grid of parameters, locally or on a Ray cluster."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from .common import (
    MissingTool,
    add_import_option,
    import_modules,
    positive_int,
    progress_bar,
    warn_operator_kinds,
)


def executor_from(args: argparse.Namespace, chunk: int, modules: list[str] | None = None) -> Any:
    """The executor the options name: ``--ray ADDRESS`` or ``--jobs`` local processes;
    a cluster's workers get ``modules`` (what ``--import`` loaded from files of one's own)."""
    from ..study.executors import ClusterUnavailable, make_executor

    try:
        return make_executor(args.jobs, args.ray, chunk, modules or ())
    except ClusterUnavailable as e:
        raise MissingTool(str(e)) from None


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--jobs`` and ``--ray``."""
    p.add_argument(
        "--jobs", type=positive_int, default=2, help="local worker processes (default 2)"
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the trials on a Ray cluster instead (extra [ray]): auto (the cluster "
        "this machine joined with `ray start`), local (a cluster of this machine alone, "
        "--jobs workers; Ray's servers listen on every interface: docs/sweep.md) or the "
        "head's host:port",
    )


def run(args: argparse.Namespace) -> int:
    from ..study.sweep import (
        FIGURES,
        load_spec,
        pending,
        plan,
        read_environments,
        read_rows,
        run_sweep,
    )

    modules = import_modules(args.imports)
    spec = load_spec(args.spec)
    chunk = args.chunk or spec.options.chunk
    jobs = plan(spec)
    out = Path(args.out)
    have = read_rows(out) if out.exists() else {}
    reuse = len(jobs) - len(pending(jobs, have))
    floors = sum(1 for j in jobs if j[6])
    print(
        f"aa sweep: {len(spec.points)} points, {len(jobs)} trials"
        + (f" and {floors} floors" if spec.options.floors else "")
        + (f" ({reuse} already in {out}, not run again)" if reuse else ""),
        flush=True,
    )
    warn_operator_kinds("aa sweep", [(j[2], j[3].cups, j[5].inference) for j in jobs])
    if args.dry_run:
        for p in spec.points:
            print(f"  point {p.index}: {p.label()} ({p.config.subjects * p.config.trials} trials)")
        return 0
    executor = executor_from(args, chunk, modules)
    t0 = time.monotonic()
    try:
        print(f"running on {executor.describe()}, {chunk} trials per task", flush=True)
        result = run_sweep(spec, out, executor, lambda d, n: progress_bar("sweep", d, n))
    except KeyboardInterrupt:
        saved = len(read_rows(out))
        print(
            f"\naa sweep: interrupted; {saved} trials are saved in {out}/rows.jsonl: run the "
            "same command to go on",
            file=sys.stderr,
        )
        raise
    finally:
        executor.close()
    took = time.monotonic() - t0
    rate = f", {result.ran / took:.1f} trials/s" if result.ran and took > 0 else ""
    print(f"ran {result.ran} trials in {took:.1f} s{rate}; {result.reused} reused")
    _print_summary(result.summary, spec.swept, list(FIGURES)[:4])
    figs = f", figures/ ({len(result.figures)})" if result.figures else ""
    print(
        f"wrote {out}/: trials.parquet, summary.csv{figs}, rows.jsonl, spec.toml, environment.json"
    )
    if len(result.environments) > 1:
        print(mixed_environments(result.environments, read_environments(out)), file=sys.stderr)
    return 0


def mixed_environments(counts: dict[str, int], known: dict[str, dict[str, str]]) -> str:
    """The warning for a table whose rows more than one environment computed: how many
    rows each, and the versions in which they differ."""
    envs = {eid: known.get(eid, {}) for eid in counts if eid != "unknown"}
    names = sorted({k for e in envs.values() for k in e})
    differ = [k for k in names if len({e.get(k, "?") for e in envs.values()}) > 1]
    parts = []
    for eid, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        if eid == "unknown":
            parts.append(f"{n} rows written before environments were recorded")
        else:
            what = ", ".join(f"{k} {envs[eid].get(k, '?')}" for k in differ)
            parts.append(f"{n} rows with {what}" if what else f"{n} rows of environment {eid}")
    return (
        f"aa sweep: warning: the table's rows come from {len(counts)} environments "
        f"({'; '.join(parts)}): their last bits, and the outcome of a trial that depends "
        "on them, may differ from one environment's run (docs/sweep.md, \"Reproducible "
        'on any machine"); run the sweep in a new folder in one environment to compare'
    )


def _print_summary(summary: list[dict], swept: tuple[str, ...], figures: list[str]) -> None:
    cols = [f"p_{n.replace('.', '_')}" for n in swept]
    head = [*swept, "mode", "n", *figures]
    lines = [head]
    for s in summary:
        cells = [str(s.get(c, "")) for c in cols] + [s["mode"], str(s["trials"])]
        for f in figures:
            m, lo, hi = s[f], s[f"{f}_lo"], s[f"{f}_hi"]
            cells.append("-" if not math.isfinite(m) else f"{m:.3g} [{lo:.3g}, {hi:.3g}]")
        lines.append(cells)
    widths = [max(len(row[k]) for row in lines) for k in range(len(head))]
    for row in lines:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run the simulated study over a grid of presets, modes, operator kinds, link "
        "conditions and seeds, locally or on a Ray cluster (resumable)",
        description=(
            "Run the simulated study at every point of a grid or list of parameters (SPEC, "
            "a TOML file: [base], [grid], [[points]], [sweep]; docs/sweep.md) and write "
            "OUT/trials.parquet (every trials.csv column plus the point's parameters), "
            "OUT/summary.csv (each figure per point and mode with a bootstrap 95 % "
            "interval), OUT/figures/ and OUT/environment.json (the versions that "
            "computed the rows). Trials already in OUT are not run again, so an "
            "interrupted sweep goes on where it stopped. Needs the [sim], [study] and [io] "
            "extras; --ray needs [ray]."
        ),
    )
    p.add_argument("spec", type=Path, help="the sweep's TOML file (see examples/sweep-*.toml)")
    p.add_argument("--out", required=True, type=Path, help="results folder (resumed if it exists)")
    add_executor_options(p)
    add_import_option(p)
    p.add_argument(
        "--chunk", type=positive_int, help="trials per task (default: the spec's, else 4)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the points and count the trials; run none"
    )
    p.set_defaults(func=run)
