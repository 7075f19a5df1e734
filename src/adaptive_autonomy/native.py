"""The per-sample modules compiled to C with mypyc (``make native``; mypy's compiler,
from the test extras, and a C compiler): the same statements, run without the
interpreter's dispatch, so the same numbers bit for bit (tested), and whole simulated
trials about 1.3 times faster (docs/performance.md, "Compiled modules").

``aa native build`` compiles :data:`MODULES` next to their
sources (``src/adaptive_autonomy/**.so``, which Python imports before the ``.py``) and
writes a manifest of the sources' hashes; ``clean`` removes them; ``status`` says which
are in use. On import the package compares the manifest with the sources
(:func:`guard`): if a source has changed since the build (an edit, a checkout), the
compiled modules are all set aside for the Python sources (said on stderr), so a stale
build never runs in place of the code in the tree. ``AA_NATIVE=0`` sets a build aside
too.

Without a build nothing changes: the sources run as they always have.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

_T = TypeVar("_T")

#: The modules compiled, relative to the package: those a simulated trial runs per
#: sample and per control tick. Compiled code checks the types its annotations declare
#: (a TypeError), so the records user code makes and fills stay Python classes in their
#: compiled modules (``mypyc_attr(native_class=False)``: the pipeline's Sample,
#: RobotState and Command, the Pose), their fields read through ``Any`` where the caller
#: gives them; and :mod:`~.stamps` and :mod:`~.sim.cell` are not compiled (they check
#: the types of what they are given, with their own errors). The operator classes and
#: the Pipeline take subclasses written in Python (``mypyc_attr``), as users write theirs.
MODULES = (
    "geometry",
    "pipeline",
    "attention",
    "inference",
    "quaternion",
    "stages",
    "arbitration",
    "autonomy",
    "trials/session",
    "trials/rollout",
    "trials/meter",
    "sim/controller",
    "operators/models",
    "operators/kinds",
    "operators/scripted",
)
#: The name of the shared library mypyc makes for them (a top-level module beside the
#: package).
GROUP = "adaptive_autonomy_native"

_PACKAGE = Path(__file__).resolve().parent
_MANIFEST = _PACKAGE / "_native.json"


class BuildError(RuntimeError):
    """The compiled modules cannot be built here (a tool is missing)."""


try:  # the compiled classes' options, read by mypyc at the build; else a no-op
    from mypy_extensions import mypyc_attr
except ImportError:  # (mypy not installed: the sources run, and nothing reads them)

    def mypyc_attr(*_args: object, **_options: object) -> Callable[[_T], _T]:  # type: ignore[misc]
        """mypy_extensions.mypyc_attr, for a checkout without mypy: changes nothing."""
        return lambda cls: cls


def _name(module: str) -> str:
    return "adaptive_autonomy." + module.replace("/", ".")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _compiled_files() -> list[Path]:
    """Every compiled file of the package's modules (for any interpreter, of this build
    or an older one) and the shared library beside the package."""
    return sorted(_PACKAGE.rglob("*.cpython-*.so")) + sorted(
        _PACKAGE.parent.glob(GROUP + "__mypyc.*")
    )


def _state() -> tuple[dict[str, Any] | None, list[str]]:
    """(the manifest or None, the reasons the build is stale: empty when it is current)."""
    try:
        manifest = json.loads(_MANIFEST.read_text())
    except FileNotFoundError:
        if _compiled_files():
            return {}, ["compiled files lie beside the sources without a manifest"]
        return None, []
    except (OSError, ValueError) as exc:
        return {}, [f"its manifest {_MANIFEST} is unreadable ({exc})"]
    stale = []
    if manifest.get("python") != sys.implementation.cache_tag:
        built_for, this = manifest.get("python"), sys.implementation.cache_tag
        stale.append(f"it was built for {built_for}, this is {this}")
    sources = manifest.get("sources", {})
    for module in MODULES:
        src = _PACKAGE / (module + ".py")
        if sources.get(module) != (_digest(src) if src.exists() else None):
            stale.append(f"{module}.py changed since the build")
    return manifest, stale


class _Sources(importlib.abc.MetaPathFinder):
    """Imports the package's modules from their Python sources, never a compiled file."""

    def find_spec(
        self, fullname: str, path: Any = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        head, _, rest = fullname.partition(".")
        if head != "adaptive_autonomy" or not rest:
            return None
        source = _PACKAGE.joinpath(*rest.split(".")).with_suffix(".py")
        if not source.is_file():  # (a subpackage: its __init__.py, found as usual)
            return None
        return importlib.util.spec_from_file_location(fullname, source)


def guard() -> None:
    """Set a stale build aside (see the module's text), or any build with the
    environment variable ``AA_NATIVE=0``; called by the package on import, before any
    compiled module is. A stale build is said on stderr, once a process."""
    if os.environ.get("AA_NATIVE") == "0":
        _use_sources()
        return
    manifest, stale = _state()
    if manifest is None or not stale:
        return
    _use_sources()
    if sys.argv[1:2] == ["native"] and Path(sys.argv[0]).name in ("aa", "__main__.py"):
        return  # (`aa native ...`, about to say it itself)
    print(
        f"adaptive_autonomy: the compiled modules are stale ({stale[0]}): the Python "
        "sources run instead (`aa native build` rebuilds them, `aa native clean` "
        "removes them)",
        file=sys.stderr,
    )


def _use_sources() -> None:
    if not any(isinstance(f, _Sources) for f in sys.meta_path):
        sys.meta_path.insert(0, _Sources())


def in_use() -> list[str]:
    """The compiled modules this process imported (loaded from a compiled file)."""
    out = []
    for module in MODULES:
        m = sys.modules.get(_name(module))
        if m is not None and str(getattr(m, "__file__", "")).endswith(".so"):
            out.append(module)
    return out


def clean() -> int:
    """Remove the compiled files and the manifest; the number of files removed."""
    gone = 0
    for f in _compiled_files():
        f.unlink()
        gone += 1
    if _MANIFEST.exists():
        _MANIFEST.unlink()
        gone += 1
    return gone


def build(quiet: bool = True) -> None:
    """Compile :data:`MODULES` in place with mypyc and write the manifest (a minute or
    two). Needs mypy (the test extras), setuptools and a C compiler."""
    import contextlib
    import io
    import tempfile

    try:
        from mypyc.build import mypycify
        from setuptools import setup
    except ImportError as exc:
        raise BuildError(
            f"building the compiled modules needs mypy and setuptools ({exc}): "
            "pip install 'adaptive-autonomy[test]'"
        ) from None
    clean()
    sources = {m: _digest(_PACKAGE / (m + ".py")) for m in MODULES}
    root = _PACKAGE.parent
    cwd = os.getcwd()
    os.chdir(root)  # (mypyc names the modules by their paths from here)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            paths = ["adaptive_autonomy/" + m + ".py" for m in MODULES]
            dirs = ["--build-temp", os.path.join(tmp, "t"), "--build-lib", os.path.join(tmp, "l")]
            out = io.StringIO()
            quietly = contextlib.redirect_stdout(out) if quiet else contextlib.nullcontext()
            try:
                with quietly:
                    extensions = mypycify(
                        ["--ignore-missing-imports", *paths],
                        group_name=GROUP,
                        target_dir=os.path.join(tmp, "c"),
                    )
                    setup(
                        name=GROUP,
                        ext_modules=extensions,
                        script_args=["-q", "build_ext", "--inplace", *dirs],
                    )
            except (Exception, SystemExit) as exc:  # (mypyc and setuptools exit on errors)
                clean()
                said = out.getvalue().strip().splitlines()[-3:]
                raise BuildError(f"mypyc failed: {exc} {' '.join(said)}".strip()) from None
    finally:
        os.chdir(cwd)
    _MANIFEST.write_text(
        json.dumps({"python": sys.implementation.cache_tag, "sources": sources}, indent=1) + "\n"
    )


def status() -> str:
    """One line: whether the compiled modules are built, current, and so in use."""
    manifest, stale = _state()
    if manifest is None:
        return "not built: the Python sources run (`aa native build` compiles them)"
    if stale:
        return f"stale ({'; '.join(stale)}): the Python sources run (`aa native build`)"
    return f"built: {len(MODULES)} compiled modules run in place of their sources"


# Imported by the package first of all (adaptive_autonomy/__init__.py).
guard()
