"""The ``aa`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import AdaptiveAutonomyError


def _infer(args: argparse.Namespace) -> int:
    import numpy as np

    from .batch import infer_batch
    from .config import InferenceConfig
    from .samples_io import read_samples, write_estimates
    from .status import REJECTED

    cfg = InferenceConfig(
        window_s=args.window,
        max_samples=args.max_samples,
        distance_scale=args.distance_scale,
        sigma_scale=args.sigma_scale,
        rays=args.rays,
        forward_axis=args.forward_axis,
    )
    samples = read_samples(args.input)
    est = infer_batch(
        samples.t,
        samples.head_pos,
        samples.head_wxyz,
        samples.proxy_pos,
        samples.proxy_wxyz,
        config=cfg,
    )
    progress = None
    if sys.stderr.isatty() and len(est) > 200_000:

        def progress(done: int, total: int) -> None:
            print(f"\rwriting {done}/{total} rows", end="", file=sys.stderr, flush=True)

    write_estimates(args.output, est, progress)
    if progress is not None:
        print(file=sys.stderr)
    rejected = int(np.count_nonzero(est.status & REJECTED))
    mean_alpha = float(est.alpha.mean()) if len(est) else 0.0
    print(f"{len(est)} samples -> {args.output}: {rejected} rejected, mean alpha {mean_alpha:.3f}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(seed=args.seed, speed=0.0 if args.fast else args.speed)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``aa`` (also used to check the docs)."""
    parser = argparse.ArgumentParser(
        prog="aa",
        description=(
            "adaptive-autonomy: infer where a teleoperator intends to go from where their "
            "head and hand point, score how far they can be trusted (alpha), and slow the "
            "robot when they are distracted."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "infer",
        help="run the head-hand inference over a CSV of samples",
        description=(
            "Run the head-hand inference over a CSV of operator samples and write the "
            "per-sample estimates (inferred point, line distance d, inferred target, "
            "sigma_n, alpha, rubber target, status) as CSV. Input columns: t, head_x, "
            "head_y, head_z, head_qw, head_qx, head_qy, head_qz, proxy_x, ..., proxy_qz "
            "(metres, seconds, quaternions w x y z). The defaults are the thesis's method."
        ),
    )
    p.add_argument("input", type=Path, help="samples CSV")
    p.add_argument("-o", "--output", type=Path, required=True, help="estimates CSV to write")
    p.add_argument("--window", type=float, default=0.5, help="window length [s] (default 0.5)")
    p.add_argument("--max-samples", type=int, default=None, help="cap on samples in the window")
    p.add_argument(
        "--distance-scale", type=float, default=1.0, help="d0 in erf(d0/d) [m] (default 1)"
    )
    p.add_argument(
        "--sigma-scale", type=float, default=1.0, help="s0 in erf(s0/sigma_n) [m] (default 1)"
    )
    p.add_argument(
        "--rays", action="store_true", help="keep closest points in front of head and proxy"
    )
    p.add_argument(
        "--forward-axis", default="+x", help="forward axis of the poses: +x (default), -z, +z, ..."
    )
    p.set_defaults(func=_infer)

    d = sub.add_parser(
        "demo",
        help="show the inference live on a built-in synthetic operator",
        description=(
            "Replay a built-in synthetic operator session (a focused reach, then a "
            "distracted stretch) through the inference and print alpha, d and sigma_n live."
        ),
    )
    d.add_argument("--seed", type=int, default=0, help="seed of the synthetic session")
    d.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    d.add_argument("--fast", action="store_true", help="no waiting: run as fast as possible")
    d.set_defaults(func=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``aa``. Returns the exit code: 0 ok, 2 bad input or usage."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except (AdaptiveAutonomyError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        where = (
            f"{args.input}: "
            if isinstance(exc, AdaptiveAutonomyError) and hasattr(args, "input")
            else ""
        )
        print(f"aa {args.command}: error: {where}{exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
