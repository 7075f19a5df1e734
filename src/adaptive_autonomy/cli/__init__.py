"""The ``aa`` command: a module per command, each with its options beside its run
function."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import (
    AdaptiveAutonomyError,
    ClusterError,
    ConfigError,
    DataFormatError,
    InputShapeError,
    InvalidPoseError,
    TrialError,
)
from . import console, demo, experiment, infer, native, replay, ros1, sim, sweep, view, zenoh
from .common import (
    EXIT_BROKEN_PIPE,
    EXIT_DATA,
    EXIT_ENVIRONMENT,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    MissingData,
    MissingTool,
    UsageError,
)

__all__ = ["UsageError", "build_parser", "exit_code", "main"]

_COMMANDS = (infer, demo, sim, zenoh, replay, ros1, console, experiment, sweep, view, native)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``aa`` (also used to check the docs)."""
    parser = argparse.ArgumentParser(
        prog="aa",
        description=(
            "adaptive-autonomy: infer where a teleoperator intends to go from where their "
            "head and hand point, score how far they can be trusted (alpha), and slow the "
            "robot when they are distracted."
        ),
        epilog=(
            "exit codes: 0 done; 1 a check failed (aa replay: the replay differs); "
            "2 usage (the command line or a configuration is wrong); 3 data (an input file "
            "is missing, unreadable or malformed); 4 environment (a module or tool the "
            "command needs is not installed, or a Ray worker cannot run its task); 130 "
            "interrupted (Ctrl-C); 141 what read the output went away (aa ... | head)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in _COMMANDS:
        command.add(sub)
    return parser


#: What each kind of error exits with (the first match counts).
_CODES: tuple[tuple[tuple[type[BaseException], ...], int], ...] = (
    ((UsageError, ConfigError, TrialError), EXIT_USAGE),
    ((MissingTool, ClusterError), EXIT_ENVIRONMENT),
    (
        (
            MissingData,
            DataFormatError,
            InputShapeError,
            InvalidPoseError,
            FileNotFoundError,
            IsADirectoryError,
            PermissionError,
        ),
        EXIT_DATA,
    ),
    ((AdaptiveAutonomyError,), EXIT_DATA),
)


def exit_code(exc: BaseException) -> int:
    """The exit code of an error (``EXIT_USAGE``, ``EXIT_DATA`` or ``EXIT_ENVIRONMENT``)."""
    for kinds, code in _CODES:
        if isinstance(exc, kinds):
            return code
    return EXIT_DATA


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``aa``. Returns the exit code: 0 ok, 1 a check failed, 2 usage
    (the command line or a configuration), 3 data (an input missing, unreadable or
    malformed), 4 environment (a module or tool not installed), 130 interrupted, 141
    stdout's reader went away."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except (AdaptiveAutonomyError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        where = (
            f"{args.input}: "
            if isinstance(exc, AdaptiveAutonomyError)
            and hasattr(args, "input")
            and not str(exc).startswith(f"{args.input}: ")  # (the message names it already)
            else ""
        )
        print(f"aa {args.command}: error: {where}{exc}", file=sys.stderr)
        return exit_code(exc)
    except ModuleNotFoundError as exc:
        extra = {
            "mujoco": "sim",
            "matplotlib": "study",
            "rosbags": "record",
            "mcap": "record",
            "zenoh": "zenoh",
            "numba": "fast",
            "pyarrow": "io",
            "rerun": "view",
            "rospy": "ros1",
            "viser": "console",
            "trimesh": "console",
        }.get(exc.name or "", "")
        hint = f": pip install 'adaptive-autonomy[{extra}]'" if extra else ""
        print(f"aa {args.command}: error: needs the module {exc.name!r}{hint}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader of stdout went away (``aa ... | head``): stop quietly, as a process
        # that SIGPIPE ends would, and keep Python's last flush from raising again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
