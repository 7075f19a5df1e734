"""The simulated population's ranges, and what a study may set of them: each subject
parameter (:data:`.subject.POPULATION`) and each kind's own (:data:`.kinds.KIND_RANGES`)
is drawn uniformly from a range, which the study's ``[population]`` table can replace:
``name = [low, high]``, or one number for every subject alike."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..errors import ConfigError
from .kinds import KIND_RANGES
from .subject import POPULATION, SubjectParams

Ranges = dict[str, tuple[float, float]]

#: Every range by name, subject parameters first (POPULATION's order), then the kinds'.
DEFAULT_RANGES: Ranges = {
    **POPULATION,
    **{k: v for own in KIND_RANGES.values() for k, v in own.items()},
}
#: Kind parameters that must be above 0 (a look of 0 s would switch every instant).
_POSITIVE = ("switch_s",)


def range_bounds(name: str, value: Any) -> tuple[float, float]:
    """``value`` (a number, or [low, high]) as (low, high), or a ConfigError naming
    ``name``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        lo = hi = value
    elif (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        lo, hi = value
    else:
        raise ConfigError(f"[population] {name} must be a number or [low, high], got {value!r}")
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ConfigError(f"[population] {name} needs finite low <= high, got {value!r}")
    return lo, hi


def population(overrides: Mapping[str, Any] | None = None) -> Ranges:
    """Every range, with ``overrides`` (name -> [low, high] or a number) laid over the
    defaults.

    Raises:
        ConfigError: for an unknown name, a value that is not a number or a pair, or a
            range that would make an impossible subject (naming it).
    """
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(DEFAULT_RANGES))
    if unknown:
        raise ConfigError(
            f"unknown [population] parameters {unknown}; valid: {list(DEFAULT_RANGES)}"
        )
    out = dict(DEFAULT_RANGES)
    for name, value in overrides.items():
        lo, hi = range_bounds(name, value)
        if (lo, hi) == out[name]:
            continue  # the default itself (a config holds every range): valid already
        if name in POPULATION:
            for end in (lo, hi):  # the subject's own checks, at both ends of the range
                try:
                    replace(SubjectParams(), **{name: end})
                except ConfigError as exc:
                    raise ConfigError(f"[population] {name} = {value!r}: {exc}") from None
        elif lo < 0 or (name in _POSITIVE and lo <= 0):
            need = "> 0" if name in _POSITIVE else ">= 0"
            raise ConfigError(f"[population] {name} must be {need}, got {value!r}")
        out[name] = (lo, hi)
    return out
