"""What a simulated operator is: something that makes samples from what it sees."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..geometry import Pose
from ..pipeline import RobotState, Sample


class Operator(Protocol):
    """A simulated operator. The session calls :meth:`reset` once per episode, then
    :meth:`sample` at the operator's rate with the robot state it can see."""

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        """Start an episode; ``robot`` has the gripper's start pose and the cups."""
        ...

    def sample(self, t: float, robot: RobotState) -> Sample:
        """The operator's head and proxy at time t [s]."""
        ...

    def distraction_interval(self) -> tuple[float, float] | None:
        """When the operator looks away in this episode, ``[start, end)`` [s], or None
        (never, or not known). Known after :meth:`reset`."""
        ...


def not_a_sample(operator: object, sample: object) -> str | None:
    """What is wrong with what ``operator.sample()`` returned, or None when it is a
    :class:`~adaptive_autonomy.pipeline.Sample` whose head and proxy are
    :class:`~adaptive_autonomy.geometry.Pose`s (an operator of one's own may return
    something else, and the error would otherwise come from deep in the pipeline)."""
    if isinstance(sample, Sample):
        if isinstance(sample.head, Pose) and isinstance(sample.proxy, Pose):
            return None
        got = f"a Sample whose head and proxy are {type(sample.head).__name__} and "
        got += f"{type(sample.proxy).__name__}"
    else:
        got = f"a {type(sample).__name__}"
    return (
        f"{type(operator).__name__}.sample() returned {got}, not an "
        "adaptive_autonomy.pipeline.Sample(t, head, proxy) of adaptive_autonomy.geometry."
        "Poses (docs/study.md, 'An operator of your own')"
    )


def not_an_interval(operator: object, interval: object) -> str | None:
    """What is wrong with what ``operator.distraction_interval()`` returned, or None when
    it is None or ``(start, end)``: two numbers, ``start`` finite and ``end`` not before
    it (``end`` may be inf: a look away that does not end)."""
    if interval is None:
        return None
    try:
        start, end = (float(x) for x in interval)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        got = f"{interval!r}"[:80]
    else:
        if math.isfinite(start) and end >= start:
            return None
        got = f"({start!r}, {end!r})"
    return (
        f"{type(operator).__name__}.distraction_interval() returned {got}: it must be None "
        "(no look away) or (start, end) in seconds, start finite and end not before it "
        "(docs/study.md, 'An operator of your own')"
    )
