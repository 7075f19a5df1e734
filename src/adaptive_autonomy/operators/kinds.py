"""More kinds of simulated operator, to test the method honestly: each is a registered
model (``operators.OPERATORS``) whose trial may or may not have a distractor, with its own
parameters drawn per subject (:func:`draw_kind_params`). The study draws subjects' kinds
from a mix (``StudyConfig.operators``) and reports its figures per kind.

- ``closed_loop``: watches the gripper (through the link's latency): closes the gripper
  only once the gripper it sees is at the cup, and leads a lagging arm with the hand.
- ``glance``: the distraction is a short glance (0.2-0.5 s) and the hand keeps reaching.
- ``moving_away``: looks away while the hand keeps moving, fast (the dangerous case).
- ``work_gaze``: while working looks at the robot's gripper as much as at the cup (an
  alarm would be false: the operator is on the work).
- ``goal_first``: looks at the cup from early in the reach on, in one gaze shift (an
  alarm would be false); not in the study's default mix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..geometry import Pose, norm3
from ..native import mypyc_attr
from ..pipeline import RobotState, Sample
from .models import DistractedOperator, Distraction, Vec3, _lerp3

FloatArray = npt.NDArray[np.float64]


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class _Kind(DistractedOperator):
    """A distracted operator whose trial may have no distractor (``distraction`` None:
    it then works as a focused one)."""

    distraction: Distraction | None = None

    def _extra_reset(self, rng: np.random.Generator) -> None:
        if self.distraction is not None:
            super()._extra_reset(rng)
            return
        assert self._plan is not None
        self._plan["away"] = self._plan["back"] = math.inf
        self._plan["wander"] = np.zeros_like(self._plan["hand_noise"])

    def _looking_at(self, s: Sample, point: FloatArray | None) -> Sample:
        """``s`` with the head on ``point`` (None: as it is), but while the operator
        looks away (and turns back): then the distraction as the distracted operator
        has it."""
        interval = self.distraction_interval()
        if point is None or (
            interval is not None and interval[0] <= s.t < interval[1] + self.subject.turn_s
        ):
            return s
        return Sample(s.t, self._head(s.t, point), s.proxy, s.tracking, s.gripper_closed)

    def sample(self, t: float, robot: RobotState) -> Sample:
        if self.distraction is None:
            self.distraction = Distraction(math.inf, (0.0, 0.0, 0.0))
            try:
                return super().sample(t, robot)
            finally:
                self.distraction = None
        return super().sample(t, robot)


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class ClosedLoopOperator(_Kind):
    """Watches the gripper: leads it with the hand when it lags at the end of the reach
    and closes the gripper only once the gripper it sees is within ``close_radius_m`` of
    the cup (then keeps it closed).

    Attributes:
        close_radius_m: How near the seen gripper must be to the cup to close, [m].
        lead_gain: How far past the cup the hand leads a lagging gripper, per metre of
            lag (at most ``lead_max_m``).
        lead_max_m: The most the hand leads, [m].
    """

    close_radius_m: float = 0.025
    lead_gain: float = 0.5
    lead_max_m: float = 0.03
    _closed: bool = field(default=False, init=False, repr=False)

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        super().reset(robot, rng)
        self._closed = False

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        if not robot.cups:
            return s
        cup = robot.cups[0].position
        lag = cup - robot.gripper.position
        gap = norm3(lag)
        self._closed = self._closed or gap < self.close_radius_m
        proxy = s.proxy
        if t >= self.reach_done_s() and not self._closed and gap > 1e-9:
            lead = lag * min(self.lead_gain, self.lead_max_m / gap)
            proxy = Pose(cup + lead, proxy.wxyz)
        return Sample(s.t, s.head, proxy, s.tracking, self._closed)


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class GlanceOperator(_Kind):
    """The distraction is a glance: the head turns to the distractor for ``glance_s``
    and back, and the hand keeps reaching all the while.

    Attributes:
        glance_s: How long the head stays on the distractor, [s].
    """

    glance_s: float = 0.3

    def _extra_reset(self, rng: np.random.Generator) -> None:
        super()._extra_reset(rng)
        p = self._plan
        assert p is not None
        if math.isfinite(p["away"]):
            p["back"] = p["away"] + 2 * self.subject.turn_s + self.glance_s

    def _hand(self, t: float) -> Vec3:
        p = self._plan
        assert p is not None
        return _lerp3(p["start_f"], p["goal_f"], self.progress(t))

    def reach_done_s(self) -> float:
        assert self._plan is not None
        return float(self._plan["reach_s"])


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class MovingAwayOperator(_Kind):
    """Looks away while the hand keeps moving: it drifts toward where the head looks at
    ``moving_mps`` (the dangerous case: what the arm follows is not where the work is).

    Attributes:
        moving_mps: The hand's speed while the head is away, [m/s].
    """

    moving_mps: float = 0.15

    def drift_speed(self) -> float:
        return self.moving_mps


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class WorkGazeOperator(_Kind):
    """Looks at the robot's gripper (where it sees it) as much as at the cup while it
    works, switching every ``switch_s``: an operator on the work, for whom an alarm
    would be false.

    Attributes:
        switch_s: How long each look lasts, [s].
    """

    switch_s: float = 0.7

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        on_gripper = int(t / self.switch_s) % 2 == 1
        return self._looking_at(s, robot.gripper.position if on_gripper else None)


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class GoalFirstOperator(_Kind):
    """Looks at the hand as the reach starts, then, ``look_s`` into it, at the cup, the
    reach's goal, in one gaze shift, and keeps looking there (Land and Hayhoe, 2001: the
    eyes go to the target and stay on it until the hand arrives), where the standard
    operator's eyes lead the hand a third of the route at a time. Seen from the head the
    shift is the angle between the hand's start and the cup (4-30 deg in this cell). An
    operator on the work, for whom an alarm would be false.

    Not in the study's default mix (``trials.config.DEFAULT_OPERATORS``: the population
    there is fitted to the thesis's subjects); name it in ``operators = [...]``
    (examples/goal-first.toml).

    Attributes:
        look_s: When the eyes go to the cup, from the start of the reach, [s].
    """

    look_s: float = 0.2

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        p = self._plan
        assert p is not None
        return self._looking_at(s, p["start"] if t < self.look_s else p["goal"])


#: The kinds by name (the registry's entries beyond "focused" and "distracted").
KINDS: dict[str, type] = {
    "closed_loop": ClosedLoopOperator,
    "glance": GlanceOperator,
    "moving_away": MovingAwayOperator,
    "work_gaze": WorkGazeOperator,
    "goal_first": GoalFirstOperator,
}


#: The kinds that come with the package (``operators.register_kind`` adds others).
BUILTIN_KINDS = tuple(KINDS)

#: Each kind's own parameters and the uniform ranges a subject's are drawn from (the
#: study's ``[population]`` table may set others: :mod:`.population`).
KIND_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "glance": {"glance_s": (0.2, 0.5)},
    "moving_away": {"moving_mps": (0.1, 0.25)},
    "work_gaze": {"switch_s": (0.4, 1.0)},
    "closed_loop": {"close_radius_m": (0.02, 0.03)},
    "goal_first": {"look_s": (0.1, 0.4)},
}


def draw_kind_params(
    kind: str,
    rng: np.random.Generator,
    ranges: dict[str, tuple[float, float]] | None = None,
) -> dict[str, float]:
    """A subject's parameters of its kind, each uniform in its range: ``ranges`` (by
    parameter name) over :data:`KIND_RANGES`. One draw per parameter whatever the
    ranges, so other ranges leave the rest of the plan's draws as they are."""
    own = KIND_RANGES.get(kind, {})
    ranges = ranges or {}
    return {k: float(rng.uniform(*ranges.get(k, lo_hi))) for k, lo_hi in own.items()}
