"""What a simulated operator is: something that makes samples from what it sees."""

from __future__ import annotations

from typing import Protocol

import numpy as np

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
