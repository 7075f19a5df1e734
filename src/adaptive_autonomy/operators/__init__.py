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
#: The kinds a study's subjects may be: "standard" (focused without a distractor,
#: distracted with one) and the kinds of ``operators.kinds``.
OPERATOR_KINDS = ("standard", *KINDS)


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
]
