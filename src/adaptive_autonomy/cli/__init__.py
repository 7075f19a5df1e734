"""The ``aa`` command: a module per command, each with its options beside its run
function."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import AdaptiveAutonomyError
from . import console, demo, experiment, infer, replay, ros1, sim, zenoh
from .common import UsageError

__all__ = ["UsageError", "build_parser", "main"]

_COMMANDS = (infer, demo, sim, zenoh, replay, ros1, console, experiment)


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
    for command in _COMMANDS:
        command.add(sub)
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
    except ModuleNotFoundError as exc:
        extra = {
            "mujoco": "sim",
            "matplotlib": "study",
            "rosbags": "record",
            "mcap": "record",
            "zenoh": "zenoh",
            "numba": "fast",
            "rospy": "ros1",
            "viser": "console",
            "trimesh": "console",
        }.get(exc.name or "", "")
        hint = f": pip install 'adaptive-autonomy[{extra}]'" if extra else ""
        print(f"aa {args.command}: error: needs the module {exc.name!r}{hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
