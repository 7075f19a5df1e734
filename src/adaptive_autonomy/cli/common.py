"""What the commands share: the usage error, the one set of inference options, progress."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import AdaptiveAutonomyError, ConfigError

#: ``aa``'s exit codes (docs: README, "Exit codes").
EXIT_OK = 0
EXIT_FAILED = 1  # a check the command makes failed (aa replay: the replay differs)
EXIT_USAGE = 2  # the command line or a configuration is wrong
EXIT_DATA = 3  # an input file is missing, unreadable or malformed
EXIT_ENVIRONMENT = 4  # something the command needs is not installed or not running
EXIT_INTERRUPTED = 130  # Ctrl-C
EXIT_BROKEN_PIPE = 141  # stdout's reader went away (as SIGPIPE would end a process)


class UsageError(AdaptiveAutonomyError):
    """A problem with the command line, reported without a traceback (exit 2)."""


class MissingData(AdaptiveAutonomyError):
    """An input the command needs is not there (exit 3)."""


class MissingTool(AdaptiveAutonomyError):
    """Something the command needs is not installed or not running (exit 4)."""


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0 (checked before any work starts)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def positive_int(text: str) -> int:
    """An argparse type: a whole number > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def seed_number(text: str) -> int:
    """An argparse type: a seed, a whole number >= 0 (numpy's seeds are)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {text}")
    return value


def add_inference_options(p: argparse.ArgumentParser) -> None:
    """The inference options of every command that infers: ``--preset`` and the
    options that change it."""
    from ..presets import DEFAULT_PRESET, preset_names

    g = p.add_argument_group("inference options (a preset, and any of its options)")
    g.add_argument(
        "--preset",
        choices=preset_names(),
        default=DEFAULT_PRESET,
        help=f"a whole behaviour: recommended (the default) or thesis (the thesis's "
        f"method exactly); the options below change it (default {DEFAULT_PRESET})",
    )
    g.add_argument("--window", type=float, help="window length [s]")
    g.add_argument("--max-samples", type=int, help="cap on samples in the window")
    g.add_argument("--distance-scale", type=float, help="d0 in erf(d0/d) [m]")
    g.add_argument("--sigma-scale", type=float, help="s0 in erf(s0/sigma_n) [m]")
    g.add_argument(
        "--rays",
        action="store_true",
        default=None,
        help="keep the closest points in front of head and proxy",
    )
    g.add_argument(
        "--forward-axis",
        metavar="AXIS",
        help="forward axis of the poses: +x (default), -z, +z, ...; write a sign with '=', "
        "as in --forward-axis=-z",
    )
    g.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any other option of the inference, by its name in docs/method.md (for "
        "example gaze_lead_noise=2 or release_s=0.4); repeat for more",
    )


_FIELDS = {
    "window": "window_s",
    "max_samples": "max_samples",
    "distance_scale": "distance_scale",
    "sigma_scale": "sigma_scale",
    "rays": "rays",
    "forward_axis": "forward_axis",
}


def inference_values(args: argparse.Namespace) -> dict[str, Any]:
    """The inference options given on the command line, by InferenceConfig field: the
    ``--option`` items, then the named flags (which win).

    Raises:
        UsageError: for an ``--option`` item without ``=``.
    """
    named = {f: getattr(args, a) for a, f in _FIELDS.items() if getattr(args, a, None) is not None}
    return {**parse_params(getattr(args, "option", None), "--option"), **named}


def inference_config(args: argparse.Namespace) -> Any:
    """The InferenceConfig of the command line: the preset's, with the options given."""
    from ..config import InferenceConfig

    base = InferenceConfig.preset(args.preset).to_dict()
    return InferenceConfig.from_dict({**base, **inference_values(args)})


def parse_params(items: list[str] | None, flag: str = "--param") -> dict[str, Any]:
    """``NAME=VALUE`` items as a dict; values read as JSON where they parse (numbers,
    true/false, lists), else as text.

    Raises:
        UsageError: for an item without ``=``.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{flag} takes NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(text)
        except ValueError:
            out[name] = text
    return out


class StageProgress:
    """Progress of a long command's stages: on a terminal a tqdm bar per stage (rate,
    elapsed time, ETA); elsewhere (a log, CI) a line every ``every_s`` seconds and one at
    the end of each stage, each with the elapsed time and the ETA.

    Call it as ``progress(stage, done, total)``; a call with ``done`` 0 starts the
    stage's clock (the rate and the ETA count from it) and prints nothing off a
    terminal. Without it the clock starts at the first call: after the first trial, or
    after the first chunk of trials, whose rate would then be read too high.
    """

    def __init__(self, every_s: float = 10.0, stream: Any = None):
        self.every_s = every_s
        self._stream = stream
        self._stage: str | None = None
        self._bar: Any = None
        self._t0 = 0.0
        self._last = 0.0

    @property
    def stream(self) -> Any:
        """The stream given, else sys.stderr as it is now (the CLI's one progress object
        lives as long as the process, and whoever runs it may replace sys.stderr)."""
        return self._stream if self._stream is not None else sys.stderr

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if stage != self._stage:
            self._close()
            self._stage, self._t0, self._last = stage, now, -math.inf
            if self.stream.isatty():
                from tqdm import tqdm

                self._bar = tqdm(total=total, desc=f"{stage:<12}", unit="trial",
                                 file=self.stream, dynamic_ncols=True)  # fmt: skip
        if self._bar is not None:
            self._bar.update(done - self._bar.n)
        elif done == total or (done and now - self._last >= self.every_s):
            self._last = now
            elapsed = now - self._t0
            eta = elapsed / done * (total - done) if done else math.nan
            left = f", ETA {eta:.0f} s" if done < total and math.isfinite(eta) else ""
            rate = f", {done / elapsed:.2f} trials/s" if done and elapsed > 0 else ""
            print(f"{stage}: {done}/{total} trials, {elapsed:.0f} s{rate}{left}",
                  file=self.stream, flush=True)  # fmt: skip
        if done == total:
            self._close()

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar, self._stage = None, None


def progress_bar(stage: str, done: int, total: int) -> None:
    """The CLI's progress (:class:`StageProgress` on stderr)."""
    _PROGRESS(stage, done, total)


_PROGRESS = StageProgress()


def add_import_option(p: argparse.ArgumentParser) -> None:
    """``--import MODULE``: a module of the user's to import first."""
    p.add_argument(
        "--import", dest="imports", action="append", default=[], metavar="MODULE",
        help="import this Python module (or .py file) first, repeatable: where operator "
        "kinds of your own are registered with operators.register_kind (docs/study.md); "
        "with --ray it is shipped to the cluster's workers (docs/sweep.md)",
    )  # fmt: skip


def import_modules(names: list[str]) -> list[str]:
    """Import each module by name (the current folder on the path) or ``.py`` file (its
    folder on the path).

    Returns:
        The sources a cluster's workers need to import the same modules: each ``.py``
        file, and each module by name found in the current folder (its file, or its
        package's folder). A module found elsewhere on the path (an installed package)
        is left to the cluster's own environment.

    Raises:
        UsageError: naming the module and what went wrong importing it.
    """
    import importlib
    import os

    sources: list[str] = []
    for name in names:
        folder, module = os.getcwd(), name
        if name.endswith(".py"):
            path = Path(name).resolve()
            if not path.is_file():
                raise UsageError(f"--import {name}: no such file")
            folder, module = str(path.parent), path.stem
        if folder not in sys.path:
            sys.path.insert(0, folder)
        try:
            loaded = importlib.import_module(module)
        except Exception as exc:  # the user's code: any error is theirs, said in one line
            raise UsageError(f"--import {name}: {type(exc).__name__}: {exc}") from None
        source = _source_of(loaded, Path(folder))
        if source is not None and source not in sources:
            sources.append(source)
    return sources


def _source_of(module: Any, folder: Path) -> str | None:
    """The file (or the package's folder) a module was loaded from, if it lies in
    ``folder``; else None."""
    origin = getattr(module, "__file__", None)
    if origin is None:
        return None
    path = Path(origin).resolve()
    if getattr(module, "__path__", None) is not None:  # a package: its folder
        path = path.parent
    return str(path) if path.parent == folder.resolve() else None


#: ROS 2's domain ids (the DDS port mapping's bound; rmw_zenoh keeps it).
MAX_DOMAIN = 232


def domain_id(text: str) -> int:
    """A ROS domain id for argparse: an integer in [0, 232]."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_DOMAIN:
        raise argparse.ArgumentTypeError(f"a ROS domain id is 0-{MAX_DOMAIN}, got {text!r}")
    return value


def domain_of(args: argparse.Namespace) -> int:
    """``--domain``, else $ROS_DOMAIN_ID as ROS 2 reads it (unset or empty: 0).

    Raises:
        ConfigError: for a $ROS_DOMAIN_ID that is not a domain id.
    """
    if args.domain is not None:
        return int(args.domain)
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        return domain_id(text)
    except argparse.ArgumentTypeError as e:
        raise ConfigError(f"$ROS_DOMAIN_ID: {e}") from None


def distro_of(args: argparse.Namespace) -> str:
    """``--ros-distro``, else $ROS_DISTRO when it names a ROS 2 distribution (a ROS 1
    shell's "noetic" does not), else "jazzy"."""
    from ..transport.topics import DISTROS

    if args.ros_distro is not None:
        return str(args.ros_distro)
    env = os.environ.get("ROS_DISTRO", "").strip().lower()
    return env if env in DISTROS else "jazzy"


def add_distro_option(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """``--ros-distro`` (for the Zenoh transport)."""
    from ..transport.topics import DISTROS

    p.add_argument(
        "--ros-distro",
        choices=DISTROS,
        help=f"{prefix}the ROS 2 distribution of the peers (default: $ROS_DISTRO, else jazzy): "
        "humble writes no type hash and rmw_zenoh 0.1's attachment, as Humble's "
        "rmw_zenoh does; subscriptions take both either way",
    )


def warn_operator_kinds(prog: str, trials: list[tuple[Any, int, Any]]) -> None:
    """Try each operator kind of these ``(TrialSpec, cups, InferenceConfig)`` before they
    run (:func:`~adaptive_autonomy.study.runner.operator_hints`: its first trial of each
    kind, with the inference that will take it) and print its warnings; a model that
    raises or returns no Sample raises its TrialError here. Without MuJoCo, nothing: the
    run itself says what is missing."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return
    from ..study.runner import first_of_each_kind, operator_hints

    for spec, cups, inference in first_of_each_kind(trials, lambda item: item[0]).values():
        for hint in operator_hints([spec], cups, inference=inference):
            print(f"{prog}: warning: {hint}", file=sys.stderr, flush=True)
