"""What the commands share: the usage error, the one set of inference options, progress."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from ..errors import AdaptiveAutonomyError


class UsageError(AdaptiveAutonomyError):
    """A problem with the command line or the environment, reported without a traceback."""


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
    g.add_argument("--forward-axis", help="forward axis of the poses: +x (default), -z, +z, ...")


_FIELDS = {
    "window": "window_s",
    "max_samples": "max_samples",
    "distance_scale": "distance_scale",
    "sigma_scale": "sigma_scale",
    "rays": "rays",
    "forward_axis": "forward_axis",
}


def inference_values(args: argparse.Namespace) -> dict[str, Any]:
    """The inference options given on the command line, by InferenceConfig field."""
    return {f: getattr(args, a) for a, f in _FIELDS.items() if getattr(args, a, None) is not None}


def inference_config(args: argparse.Namespace) -> Any:
    """The InferenceConfig of the command line: the preset's, with the options given."""
    from ..config import InferenceConfig

    base = InferenceConfig.preset(args.preset).to_dict()
    return InferenceConfig.from_dict({**base, **inference_values(args)})


def parse_params(items: list[str] | None) -> dict[str, Any]:
    """``NAME=VALUE`` items as a dict; values read as JSON where they parse (numbers,
    true/false, lists), else as text.

    Raises:
        UsageError: for an item without ``=``.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--param takes NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(text)
        except ValueError:
            out[name] = text
    return out


def progress_bar(stage: str, done: int, total: int) -> None:
    """A progress bar on a terminal; one line per stage in a log."""
    if not sys.stderr.isatty():
        if done == total:
            print(f"{stage}: {total} trials done", file=sys.stderr, flush=True)
        return
    width = 30
    full = int(width * done / max(total, 1))
    end = "\n" if done == total else ""
    bar = "#" * full + "." * (width - full)
    print(f"\r{stage:<12} [{bar}] {done}/{total}", end=end, file=sys.stderr, flush=True)
