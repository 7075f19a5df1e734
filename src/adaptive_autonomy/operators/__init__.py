"""Simulated operators and the model of the operator link (latency).

:data:`OPERATORS` is the registry: every model takes a :class:`SubjectParams` and
follows the :class:`~adaptive_autonomy.operators.base.Operator` protocol.
"""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from .base import Operator
from .kinds import KINDS, draw_kind_params
from .latency import LatencyModel
from .models import DistractedOperator, Distraction, FocusedOperator
from .scripted import ScriptedReach
from .subject import SubjectParams, draw_subject

#: The operator models by name.
OPERATORS: dict[str, type] = {
    "focused": FocusedOperator,
    "distracted": DistractedOperator,
    **KINDS,
}
#: The built-in kinds a study's subjects may be: "standard" (focused without a
#: distractor, distracted with one) and the kinds of ``operators.kinds``
#: (:func:`operator_kinds` adds those made with :func:`register_kind`).
OPERATOR_KINDS = ("standard", *KINDS)


def operator_kinds() -> tuple[str, ...]:
    """Every kind a study's subjects may be now: the built-in ones and the registered."""
    return ("standard", *KINDS)


def register_kind(
    name: str,
    cls: type,
    ranges: dict[str, tuple[float, float]] | None = None,
    *,
    replace: bool = False,
) -> None:
    """Add an operator kind of your own, for the study and the sweep to draw subjects of
    (``operators = ["name"]`` in the study's TOML; docs/study.md, "An operator of your
    own").

    Args:
        name: The kind's name (letters, digits and "_").
        cls: Built as ``cls(subject=SubjectParams, distraction=Distraction | None,
            **kind_params)`` per trial, and following the
            :class:`~adaptive_autonomy.operators.base.Operator` protocol. ``distraction``
            None is a trial without the bell.
        ranges: The kind's own parameters and the uniform ranges each subject's are
            drawn from, by name (a ``[population]`` table can set them like any other).
        replace: Allow replacing a kind registered before (never a built-in one).

    Raises:
        ConfigError: for a bad name, a name taken, a class that lacks the protocol's
            methods, or a parameter name that another range has.
    """
    from .kinds import BUILTIN_KINDS, KIND_RANGES
    from .population import DEFAULT_RANGES, range_bounds

    if not (isinstance(name, str) and name.isidentifier()) or name == "standard":
        raise ConfigError(f"an operator kind needs a name of letters, digits and _, got {name!r}")
    if name in BUILTIN_KINDS or (name in KINDS and not replace):
        raise ConfigError(f"operator kind {name!r} exists already")
    missing = [m for m in ("reset", "sample", "distraction_interval") if not hasattr(cls, m)]
    if not isinstance(cls, type) or missing:
        raise ConfigError(f"operator kind {name!r}: {cls!r} lacks the Operator methods {missing}")
    own = {k: range_bounds(k, v) for k, v in (ranges or {}).items()}
    previous = set(KIND_RANGES.get(name, {}))
    taken = sorted(k for k in own if k in DEFAULT_RANGES and k not in previous)
    if taken:
        raise ConfigError(f"operator kind {name!r}: parameter names taken already: {taken}")
    for k in previous:
        DEFAULT_RANGES.pop(k, None)
    KINDS[name] = cls
    OPERATORS[name] = cls
    KIND_RANGES[name] = own
    DEFAULT_RANGES.update(own)


def make_operator(name: str, **kwargs: Any) -> Operator:
    """Build a registered operator model.

    Raises:
        ConfigError: for an unknown name, listing the registered ones.
    """
    try:
        cls = OPERATORS[name]
    except KeyError:
        raise ConfigError(f"unknown operator {name!r}; registered: {sorted(OPERATORS)}") from None
    op: Operator = cls(**kwargs)
    return op


__all__ = [
    "KINDS",
    "OPERATORS",
    "OPERATOR_KINDS",
    "DistractedOperator",
    "Distraction",
    "FocusedOperator",
    "LatencyModel",
    "Operator",
    "ScriptedReach",
    "SubjectParams",
    "draw_kind_params",
    "draw_subject",
    "make_operator",
    "operator_kinds",
    "register_kind",
]
