"""``aa view``: a session as a Rerun recording (.rrd) for the Rerun viewer."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from .common import MissingData, UsageError


def run(args: argparse.Namespace) -> int:
    from ..study.view import view_bag, view_trial
    from ..transport.record import holds_a_bag

    source = Path(args.source)
    out = Path(args.output)
    if (source / "trials.csv").exists() or (source / "config.toml").exists():
        if args.trial is None:
            raise UsageError("a results folder needs --trial SUBJECT-TRIAL (e.g. --trial 2-5)")
        m = re.fullmatch(r"(\d+)-(\d+)", args.trial)
        if m is None:
            raise UsageError(f"--trial takes SUBJECT-TRIAL, e.g. 2-5, got {args.trial!r}")
        row = view_trial(source, int(m[1]), int(m[2]), args.variant, out)
        ok = "success" if str(row.get("success")) in ("1", "True") else "time-out"
        print(
            f"trial {args.trial} ({args.variant}) run again: {ok} after "
            f"{float(row['completion_time_s']):.2f} s, as in {source / 'trials.csv'} -> {out}"
        )
        return 0
    if args.trial is not None:
        raise UsageError(f"{source} is not a results folder (no trials.csv): --trial is for one")
    if source.is_dir() and not holds_a_bag(source):
        raise MissingData(
            f"{source} is neither a bag (a ROS 2 bag folder holds metadata.yaml and its .mcap or"
            " .db3) nor a results folder (trials.csv)"
        )
    n = view_bag(source, out)
    print(f"{n} messages of {source} -> {out}")
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="write a session as a Rerun recording (.rrd) to open in the Rerun viewer",
        description=(
            "Write a session as a Rerun recording: the arm's bodies, the head and proxy rays, "
            "the inferred and rubber targets, the cups, alpha and the speed on the timeline "
            "t. SOURCE is a bag (aa console --record, aa experiment --record) or a results "
            "folder of aa experiment with --trial SUBJECT-TRIAL, which is run again in the "
            "simulator (each trial is a function of its seed) and checked against "
            "trials.csv. Open the file with `rerun OUT.rrd`. Needs the [view] extra "
            "(rerun-sdk)."
        ),
    )
    p.add_argument("source", type=Path, help="a bag, or a results folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="the .rrd file to write")
    p.add_argument("--trial", help="SUBJECT-TRIAL of a results folder, e.g. 2-5")
    p.add_argument(
        "--variant",
        default="recommended",
        choices=("thesis", "calibrated", "recommended"),
        help="which variant of the trial (default recommended)",
    )
    p.set_defaults(func=run)
