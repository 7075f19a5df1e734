"""The pipeline: one pure object that turns operator samples into robot commands.

Every driver (simulator, console, ROS nodes, replay, study) calls
:meth:`Pipeline.step` the same way. No I/O and no wall clock in here: timestamps come
from the samples, so a replay gives the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from .arbitration import SharedStep
from .config import InferenceConfig
from .geometry import Pose
from .inference import HeadHandInference, UserEstimate
from .modes import Mode
from .native import mypyc_attr
from .stages import ArbitrationStage, AutonomyStage, UserStage, clean_pose
from .status import REJECTED, Status

__all__ = ["Command", "Mode", "Pipeline", "RobotState", "Sample"]


@mypyc_attr(native_class=False)  # (a compiled build keeps it a Python class)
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


@mypyc_attr(native_class=False)  # (a compiled build keeps it a Python class)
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


@mypyc_attr(native_class=False)  # (a compiled build keeps it a Python class)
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
        shared: In mode S, the autonomy's step (its estimate, the blend), or None.
        dropped: The sample's stamp was dropped by the timestamp rules (a duplicate, a
            late or a far-future stamp: :mod:`~adaptive_autonomy.stamps`): this is the
            last good command, standing (``user`` says why it was dropped). A driver's
            input watchdog does not count a dropped sample as fresh input.
    """

    t: float
    mode: Mode
    target: Pose
    speed: float
    gripper_closed: bool
    user: UserEstimate
    hold_reason: str | None = None
    shared: SharedStep | None = None
    dropped: bool = False

    @property
    def holds(self) -> bool:
        """True when the arm must stay still (speed 0)."""
        return self.speed == 0.0


@mypyc_attr(allow_interpreted_subclasses=True)
class Pipeline:
    """Operator samples in, robot commands out: the three stages
    (:mod:`~adaptive_autonomy.stages`) composed in-process, as the node graph composes
    them over a bus.

    Args:
        mode: "D" (teleoperation), "I" (inference) or "S" (shared).
        config: Options of the head-hand inference.
        autonomy: The autonomy stage for mode S; None: one with the default options.
        arbitration: The arbitration stage; None: one with the default speed policy.

    Raises:
        ConfigError: for an unknown mode.
    """

    def __init__(
        self,
        mode: str | Mode = Mode.INFERENCE,
        config: InferenceConfig | None = None,
        autonomy: AutonomyStage | None = None,
        arbitration: ArbitrationStage | None = None,
    ):
        self.user = UserStage(config)
        self._gaze_gripper = self.user.config.gaze_gripper  # (the gripper read only for it)
        self.autonomy = autonomy if autonomy is not None else AutonomyStage()
        self.arbitration = arbitration if arbitration is not None else ArbitrationStage()
        self.mode = Mode.parse(mode)
        self._last: Command | None = None

    @classmethod
    def from_preset(
        cls, name: str, mode: str | Mode = Mode.INFERENCE, compare: bool = False
    ) -> Pipeline:
        """A pipeline with a preset's inference and speed rules (:mod:`~.presets`)."""
        from .presets import preset

        p = preset(name)
        return cls(
            mode,
            p.inference,
            AutonomyStage(compare=compare),
            ArbitrationStage(p.shared_speed, p.inference_speed),
        )

    @property
    def inference(self) -> HeadHandInference:
        """The user stage's head-hand inference."""
        return self.user.inference

    @property
    def mode(self) -> Mode:
        """The current mode; may be changed between steps."""
        return self._mode

    @mode.setter
    def mode(self, value: str | Mode) -> None:
        self._mode = Mode.parse(value)

    def reset(self) -> None:
        """Start a new episode: every stage forgets its samples, goals and last target."""
        self.user.reset()
        self.autonomy.reset()
        self.arbitration.reset()
        self._last = None

    def step(self, sample: Sample, robot: RobotState | None = None) -> Command:
        """Take one operator sample and return the command for the robot.

        Bad input never raises: the inference rejects it with a status and the arm holds.
        """
        # The sample and the robot state are the caller's: read through Any, so that a
        # compiled build checks none of their fields' types (the inference does).
        given: Any = sample
        checked: Any = _checked(robot)
        gripper = checked.gripper if checked is not None else None
        user = self.user.step_poses(
            given.t, given.head, given.proxy,
            gripper.position.tolist() if gripper is not None and self._gaze_gripper else None,
        )  # fmt: skip
        status = int(user.status)  # (int arithmetic: the enum's is slow per sample)
        if status & _BAD_TIME:  # dropped: the last good command stands
            last = self._last
            if last is None:
                state: Any = robot
                hold = clean_pose(state.gripper) if state is not None and _sane(state) else None
                last = Command(
                    user.t, self._mode, hold if hold is not None else Pose.identity(), 0.0,
                    False, user, "no command yet",
                )  # fmt: skip
            return replace(last, user=user, dropped=True)
        t = user.t
        mode = self._mode
        auto = None
        rejected = bool(status & REJECTED)
        if mode is Mode.SHARED and not rejected:
            p = given.proxy
            auto = self.autonomy.step(
                t,
                (*p.position.tolist(), *p.wxyz.tolist()),
                user.target,
                user.alpha,
                None if gripper is None else gripper.position,
                checked.cups if checked is not None else (),
            )
        decision = self.arbitration.step(
            mode,
            given.proxy,
            user.rubber,
            user.alpha,
            None if auto is None else auto.target,
            0.0 if auto is None else auto.alpha,
            gripper,
            bool(given.tracking),
        )
        reason = decision.hold_reason
        if rejected and mode is not Mode.TELEOPERATION and given.tracking:
            reason = f"sample rejected ({user.status!r})"
        shared = None
        if mode is Mode.SHARED:
            shared = SharedStep(
                auto, decision.target, decision.speed, decision.blend_alpha,
                dict(self.autonomy.compared),
            )  # fmt: skip
        command = Command(
            t, mode, decision.target, decision.speed, bool(given.gripper_closed), user,
            reason, shared,
        )  # fmt: skip
        self._last = command
        return command


_BAD_TIME = int(Status.BAD_TIME)

#: A position beyond this in magnitude is not a place in a work cell, [m]; a robot state
#: that reports one is not used (the inference's own bound, ``max_abs_position``).
MAX_ABS_POSITION = 1e6


def _sane(pose: object) -> bool:
    """True for a Pose (or a RobotState's gripper) that is valid and in the cell."""
    given: Any = pose  # (the caller's: read through Any, as in Pipeline.step)
    if isinstance(given, RobotState):
        state: Any = given  # (not the narrowed type: its field's would be checked)
        given = state.gripper
    if not isinstance(given, Pose) or not given.is_valid():
        return False
    x, y, z = given.position.tolist()
    return abs(x) <= MAX_ABS_POSITION and abs(y) <= MAX_ABS_POSITION and abs(z) <= MAX_ABS_POSITION


def _checked(robot: RobotState | None) -> RobotState | None:
    """The robot state with what cannot be used left out: no state for a gripper pose
    that is not finite or not in the cell, and no cup that is not (the autonomy's
    arithmetic would overflow). ``None`` stays ``None``."""
    given: Any = robot
    if given is None:
        return None
    cups = given.cups
    if not _sane(given.gripper):
        return None
    for c in cups:
        if not _sane(c):
            return RobotState(given.t, given.gripper, tuple(c for c in cups if _sane(c)))
    return robot
