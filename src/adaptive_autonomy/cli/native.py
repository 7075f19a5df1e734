"""``aa native``: build, remove or check the compiled modules (mypyc; docs/performance.md,
"Compiled modules")."""

from __future__ import annotations

import argparse

from .common import MissingTool


def run(args: argparse.Namespace) -> int:
    from .. import native

    if args.action == "build":
        try:
            native.build()
        except native.BuildError as exc:
            raise MissingTool(str(exc)) from None
        print(f"compiled {len(native.MODULES)} modules: {', '.join(native.MODULES)}")
    elif args.action == "clean":
        print(f"removed {native.clean()} files")
    print(native.status())
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "native",
        help="compile the per-sample modules with mypyc (same numbers, faster trials)",
        description=(
            "Compile the modules a simulated trial runs per sample and per control tick "
            "with mypyc (mypy's compiler, in the test extras; needs a C compiler), beside "
            "their sources: the same statements without the interpreter's dispatch, so "
            "the same numbers bit for bit, and whole trials about 1.3 times faster. A "
            "source changed after the build sets the whole build aside (a note on "
            "stderr; the sources run) until it is rebuilt; AA_NATIVE=0 sets it aside "
            "too. `make native` runs `aa native build`."
        ),
    )
    p.add_argument(
        "action", nargs="?", default="status", choices=("build", "clean", "status"),
        help="build (about two minutes), clean (remove the compiled files) or status "
        "(the default: whether they are built and current)",
    )  # fmt: skip
    p.set_defaults(func=run)
