"""The pipeline: one pure object that turns operator samples into robot commands.

Every driver (simulator, console, ROS nodes, replay, study) calls
:meth:`Pipeline.step` the same way. No I/O and no wall clock in here: timestamps come
from the samples, so a replay gives the same numbers.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any, Protocol

from .config import InferenceConfig
from .errors import ConfigError
from .geometry import Pose
from .inference import HeadHandInference, UserEstimate, unit_quaternion


class Mode(str, enum.Enum):
    """How the robot's target and speed are chosen (the thesis's conditions D and I)."""

    TELEOPERATION = "D"
    """The robot follows the interaction proxy at full speed."""
    INFERENCE = "I"
    """The robot follows the rubber target at speed alpha."""
    SHARED = "S"
    """User and autonomy blended by the arbitration (needs an autonomy source)."""

    @classmethod
    def parse(cls, value: str | Mode) -> Mode:
        """Accept "D", "I", "S" or the names, any case.

        Raises:
            ConfigError: for anything else, listing the valid modes.
        """
        if isinstance(value, Mode):
            return value
        text = str(value).strip().upper()
        for mode in cls:
            if text in (mode.value, mode.name):
                return mode
        valid = ", ".join(f"{m.value} ({m.name.lower()})" for m in cls)
        raise ConfigError(f"unknown mode {value!r}; valid modes: {valid}")


@dataclass(frozen=True)
class Sample:
    """One reading of the operator.

    Attributes:
        t: Timestamp from the source (message stamp or simulated clock), [s].
        head: Head pose; its forward axis is where the operator looks.
        proxy: Interaction proxy pose; its forward axis is where the hand points.
        tracking: The proxy's tracking button: the arm follows only while it is on.
        gripper_closed: The proxy's gripper button.
    """

    t: float
    head: Pose
    proxy: Pose
    tracking: bool = True
    gripper_closed: bool = False


@dataclass(frozen=True)
class RobotState:
    """What the robot side reports back (the thesis's /sim_ros_interface topics).

    Attributes:
        t: Timestamp, [s].
        gripper: Gripper (tool centre point) pose.
        cups: Poses of the known objects, in order (Cup1Pose, Cup2Pose, ...).
    """

    t: float
    gripper: Pose
    cups: tuple[Pose, ...] = ()


class Autonomy(Protocol):
    """The seam for the autonomy side and the arbitration (mode S). The built-in one is
    :class:`~adaptive_autonomy.arbitration.SharedAutonomy`.

    An implementation gets the sample, the user's estimate and the robot state and
    returns the blended target and the speed scale in [0, 1]. It may have ``reset()``
    (called by :meth:`Pipeline.reset`) and ``last`` (put into the command as
    ``Command.shared``).
    """

    def blend(
        self, sample: Sample, user: UserEstimate, robot: RobotState | None
    ) -> tuple[Pose, float]:
        """The shared target and speed scale."""
        ...


@dataclass(frozen=True)
class Command:
    """What the robot should do after one sample.

    Attributes:
        t: Timestamp of the sample this answers, [s].
        mode: The mode that made it.
        target: Target pose for the gripper.
        speed: Speed scale in [0, 1]: the arm's velocity limit is ``speed * vmax``; 0 holds.
        gripper_closed: Close (True) or open (False) the gripper.
        user: The user-side estimate for this sample (logged and published as
            /aa_user_inference).
        hold_reason: Why the arm holds ("tracking off", "invalid proxy", ...), or None.
        shared: In mode S, the autonomy's step (its estimate, the blend; an
            :class:`~adaptive_autonomy.arbitration.SharedStep` for the built-in one), or None.
    """

    t: float
    mode: Mode
    target: Pose
    speed: float
    gripper_closed: bool
    user: UserEstimate
    hold_reason: str | None = None
    shared: Any = None

    @property
    def holds(self) -> bool:
        """True when the arm must stay still (speed 0)."""
        return self.speed == 0.0


class Pipeline:
    """Operator samples in, robot commands out.

    Args:
        mode: "D" (teleoperation), "I" (inference) or "S" (shared).
        config: Options of the head-hand inference.
        autonomy: The autonomy side and arbitration for mode S; None: the built-in
            :class:`~adaptive_autonomy.arbitration.SharedAutonomy` with its defaults,
            made when mode S is first selected.

    Raises:
        ConfigError: for an unknown mode.
    """

    def __init__(
        self,
        mode: str | Mode = Mode.INFERENCE,
        config: InferenceConfig | None = None,
        autonomy: Autonomy | None = None,
    ):
        self.inference = HeadHandInference(config)
        self.autonomy = autonomy
        self.mode = Mode.parse(mode)
        self._last_target: Pose | None = None

    @property
    def mode(self) -> Mode:
        """The current mode; may be changed between steps."""
        return self._mode

    @mode.setter
    def mode(self, value: str | Mode) -> None:
        mode = Mode.parse(value)
        if mode is Mode.SHARED and self.autonomy is None:
            from .arbitration import SharedAutonomy

            self.autonomy = SharedAutonomy()
        self._mode = mode

    def reset(self) -> None:
        """Forget all samples and the last target (and the autonomy's episode)."""
        self.inference.reset()
        self._last_target = None
        reset = getattr(self.autonomy, "reset", None)
        if callable(reset):
            reset()

    def step(self, sample: Sample, robot: RobotState | None = None) -> Command:
        """Take one operator sample and return the command for the robot.

        Bad input never raises: the inference rejects it with a status and the arm holds.
        """
        user = self.inference.update(sample.t, sample.head, sample.proxy)
        t = sample.t if math.isfinite(sample.t) else user.t
        target: Pose | None
        speed = 0.0
        reason: str | None = None
        shared = None
        if self._mode is Mode.TELEOPERATION:
            target = _clean(sample.proxy)
            if target is None:
                reason = "invalid proxy pose"
            else:
                speed = 1.0
        elif self._mode is Mode.INFERENCE:
            target, speed = user.rubber, user.alpha
            if user.status.rejected:
                target, reason = None, f"sample rejected ({user.status!r})"
        else:
            assert self.autonomy is not None  # guaranteed by the mode setter
            target, speed = self.autonomy.blend(sample, user, robot)
            speed = min(max(float(speed), 0.0), 1.0) if math.isfinite(speed) else 0.0
            shared = getattr(self.autonomy, "last", None)
            if target is not None:
                target = _clean(target)
                if target is None:
                    reason = "invalid shared target"
        if not sample.tracking:
            reason, speed = "tracking off", 0.0
            target = None
        if target is None:
            speed = 0.0
            target = self._hold_target(robot)
        else:
            self._last_target = target
        return Command(
            t, self._mode, target, speed, bool(sample.gripper_closed), user, reason, shared
        )

    def _hold_target(self, robot: RobotState | None) -> Pose:
        if self._last_target is not None:
            return self._last_target
        if robot is not None:
            return robot.gripper
        return Pose.identity()


def _clean(pose: Pose) -> Pose | None:
    """The pose with a unit quaternion, or None if it is not valid."""
    if not all(math.isfinite(v) for v in pose.position.tolist()):
        return None
    q = unit_quaternion(*pose.wxyz.tolist())
    return None if q is None else Pose(pose.position, q)
