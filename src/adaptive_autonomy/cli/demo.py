"""``aa demo``: the inference live on a built-in synthetic operator."""

from __future__ import annotations

import argparse

from .common import positive_float, seed_number


def run(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    run_demo(seed=args.seed, speed=0.0 if args.fast else args.speed)
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser(
        "demo",
        help="show the inference live on a built-in synthetic operator",
        description=(
            "Replay a built-in synthetic operator session (a focused reach, then a "
            "distracted stretch) through the inference and print alpha, d and sigma_n live."
        ),
    )
    d.add_argument("--seed", type=seed_number, default=0, help="seed of the synthetic session")
    d.add_argument(
        "--speed", type=positive_float, default=1.0, help="playback speed (1 = real time; > 0)"
    )
    d.add_argument("--fast", action="store_true", help="no waiting: run as fast as possible")
    d.set_defaults(func=run)
