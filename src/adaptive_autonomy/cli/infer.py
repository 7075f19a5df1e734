"""``aa infer``: the head-hand inference over a CSV or Parquet file of samples, or a
bag."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

from .common import UsageError, add_inference_options, inference_config


def run(args: argparse.Namespace) -> int:
    from ..infer_io import rejected_by, rejected_text
    from ..status import REJECTED
    from ..transport.record import is_bag as bag_path

    cfg = inference_config(args)
    source = Path(args.input)
    is_bag = bag_path(source)
    if args.label is not None and is_bag:
        raise UsageError("--label needs a CSV or Parquet input (a bag has no label column)")
    if args.frame != "ros" and is_bag:
        raise UsageError("--frame is for a CSV or Parquet input (a bag's poses are ROS's)")
    away = None
    if args.label is not None:  # read first: a bad label fails before any output
        from ..samples_io import read_label

        away = read_label(source, args.label)
    progress = None
    if sys.stderr.isatty():

        def progress(done: int, total: int) -> None:
            if total > 200_000:
                print(f"\rinferred {done}/{total} rows", end="", file=sys.stderr, flush=True)

    if is_bag:
        import numpy as np

        from ..infer_io import surface_hints
        from ..samples_io import axis_hints, jitter_hints, write_estimates
        from ..transport.record import ReadReport
        from ..transport.replay import infer_bag

        bag = ReadReport()
        stream, est = infer_bag(source, cfg, engine=args.engine, report=bag)
        if bag.recovered:
            print(f"aa infer: warning: {bag.text()}", file=sys.stderr)
        axes = axis_hints(cfg.axis, stream.head_pos, stream.head_wxyz, stream.proxy_pos)
        jitter = jitter_hints(cfg, stream.head_wxyz, stream.t)
        for hint in (*axes, *jitter, *surface_hints(cfg, est.target[:, 2], est.status)):
            print(f"aa infer: warning: {hint}", file=sys.stderr)
        write_estimates(args.output, est, progress)
        n, rejected = len(est), int(np.count_nonzero(est.status & REJECTED))
        mean_alpha = float(est.alpha.mean()) if n else 0.0
        why = rejected_by(est.status)
    else:
        from ..infer_io import infer_file

        done = infer_file(
            source, args.output, cfg, engine=args.engine, progress=progress, frame=args.frame
        )
        n, rejected, mean_alpha = done.samples, done.rejected, done.mean_alpha
        why = done.rejected_by
        for hint in done.hints:
            print(f"aa infer: warning: {hint}", file=sys.stderr)
    if progress is not None and n > 200_000:
        print(file=sys.stderr)
    print(
        f"{n} samples -> {args.output}: {rejected} rejected{rejected_text(why)}, mean alpha "
        f"{mean_alpha:.3f}"
    )
    if away is not None:
        print(score_label(away, args.output, args.label))
    return 0


def _share(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.1f} %"


def _number(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.3f}"


def score_label(away: np.ndarray, output: Path, column: str) -> str:
    """The detection figures of the estimates in ``output`` against ``away`` (the 0/1
    column ``column`` of the input), as one line."""
    import numpy as np

    from ..attention import LOW
    from ..errors import DataFormatError
    from ..samples_io import read_estimates
    from ..status import Status
    from ..study.stats import detection

    est = read_estimates(output)
    if away.size != est["alpha"].size:
        raise DataFormatError(
            f"the label has {away.size} rows and the estimates {est['alpha'].size}"
        )
    # A sample dropped for its stamp (a repeat, a late one) changes nothing live: the
    # pipeline keeps the command before it. Its alpha of 0 is no alarm, so it is not
    # scored (a sample rejected for its poses is: the arm holds then).
    taken = (est["status"] & int(Status.BAD_TIME)) == 0
    dropped = int(taken.size - np.count_nonzero(taken))
    d = detection(est["t"][taken], est["alpha"][taken], away[taken], LOW)
    never = sum(1 for x in d.drop_s if x == float("inf"))
    drop = f"median {d.median_drop_s:.3f} s" if d.looks and never * 2 < d.looks else "never"
    return (
        f"detection against {column!r}: {d.away} of {d.samples} samples away, looks away: "
        f"{d.looks}; AUC {_number(d.auc)}; focused samples with alpha < {LOW}: "
        f"{_share(d.false_alarms)} ({_share(d.settled_false_alarms)} outside the first "
        f"{d.settle_s:g} s back from each look away, the recovery); alpha < {LOW} after a "
        f"look away starts: {drop} "
        f"(never in {never} of {d.looks})"
        + (f"; {dropped} samples dropped for their stamps are not scored" if dropped else "")
    )


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "infer",
        help="run the head-hand inference over a CSV or Parquet file of samples, or a bag",
        description=(
            "Run the head-hand inference over a CSV or Parquet file of operator samples (or "
            "the head and proxy topics of a bag) and write the per-sample estimates "
            "(inferred point, line distance d, inferred target, sigma_n, alpha, rubber "
            "target, status) as CSV, or Parquet for an -o ending in .parquet (Parquet and the "
            "fast CSV engine need the [io] extra: pyarrow). Input columns: t, head_x, "
            "head_y, head_z, head_qw, head_qx, head_qy, "
            "head_qz, proxy_x, ..., proxy_qz (metres, seconds, quaternions w x y z); an empty "
            "value or nan is a missing one, and that sample is rejected with its reason. "
            "Optional: gripper_x, gripper_y, gripper_z, the robot's gripper at each sample, "
            "read for --option gaze_gripper=true. The "
            "default is the recommended preset; --preset thesis is the thesis's method."
        ),
    )
    p.add_argument(
        "input",
        type=Path,
        help="samples CSV or .parquet, or a bag (ROS 2 folder, .mcap, ROS 1 .bag)",
    )
    p.add_argument(
        "-o", "--output", type=Path, required=True, help="estimates to write (.csv or .parquet)"
    )
    p.add_argument(
        "--engine",
        default="auto",
        choices=("auto", "numpy", "compiled"),
        help="batch engine: numpy, compiled (needs the [fast] extra: numba), or auto "
        "(compiled for long files when numba is installed; the default)",
    )
    p.add_argument(
        "--label", metavar="COLUMN",
        help="a 0/1 column of the input saying when the operator looks away: also print "
        "the detection AUC, the focused samples with alpha < 0.5 (also without the first "
        "0.5 s back from each look away, the recovery) and the median time from the start "
        "of each look away to alpha < 0.5 (the study's goals, for a recording)",
    )  # fmt: skip
    p.add_argument(
        "--frame",
        default="ros",
        choices=("ros", "threejs", "unity"),
        help="the convention of the input's poses, converted into ours as they are read: "
        "ros (ours: z up, poses look along +x; the default), threejs (three.js and WebXR: "
        "y up, look along -z) or unity (left-handed, y up, look along +z); "
        "docs/conventions.md",
    )
    add_inference_options(p)
    p.set_defaults(func=run)
