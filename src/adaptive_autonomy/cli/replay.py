"""``aa replay``: a bag through the pipeline, compared with what it recorded."""

from __future__ import annotations

import argparse
import sys

from .common import add_inference_options, inference_config


def run(args: argparse.Namespace) -> int:
    from ..transport.replay import replay

    report = replay(args.bag, config=inference_config(args), settle_s=args.settle)
    if report.bag.recovered:
        print(f"aa replay: warning: {report.bag.text()}", file=sys.stderr)
    same = report.first_difference_t is None and report.compared > 0
    if same:
        verdict = "identical"
    elif report.first_difference_t is None:
        verdict = "nothing recorded to compare with"
    else:
        verdict = f"first difference at t = {report.first_difference_t:.6f} s"
    print(
        f"{args.bag}: {report.samples} samples replayed, {report.compared} compared with the "
        f"recording: max |alpha diff| {report.max_alpha_diff:.3g}, max target diff "
        f"{report.max_target_diff_m:.3g} m; {verdict}"
    )
    return 0 if same or not args.strict else 1


def add(sub: argparse._SubParsersAction) -> None:
    rp = sub.add_parser(
        "replay",
        help="replay a bag through the user inference and compare with what it recorded",
        description=(
            "Read the head and proxy poses of a bag (a ROS 2 MCAP or SQLite bag folder, a "
            ".mcap file, or a ROS 1 .bag), run them through a fresh user inference as fast "
            "as possible, and report where the recomputed user_alpha and user_target differ "
            "from the recorded ones."
        ),
    )
    rp.add_argument("bag", help="bag folder, .mcap or .bag file")
    rp.add_argument("--strict", action="store_true", help="exit 1 if anything differs")
    rp.add_argument(
        "--settle",
        type=float,
        default=0.0,
        help="skip comparing the first SETTLE seconds (a bag that started mid-stream "
        "differs until one window has passed)",
    )
    add_inference_options(rp)
    rp.set_defaults(func=run)
