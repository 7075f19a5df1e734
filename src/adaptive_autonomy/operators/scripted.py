"""A scripted, focused operator: one straight reach to the cup."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..geometry import Pose, norm3
from ..native import mypyc_attr
from ..pipeline import RobotState, Sample
from ..quaternion import look_rotation, quat_from_axis_angle_floats, quat_multiply_floats

FloatArray = npt.NDArray[np.float64]


def min_jerk(s: float) -> float:
    """The minimum-jerk profile on [0, 1]: 10 s^3 - 15 s^4 + 6 s^5."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class _State:
    start: FloatArray
    goal: FloatArray
    rng: np.random.Generator
    aim: FloatArray | None = None
    gaze: FloatArray | None = None


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class ScriptedReach:
    """Grabs the proxy at the gripper, moves it along a straight line to the cup's grasp
    point with a minimum-jerk profile, pointing along the line, while looking at the cup;
    closes the gripper once there.

    Attributes:
        reach_s: Duration of the reach, [s].
        head: Where the operator's head is, [m] (standing by the table).
        head_noise_rad: Standard deviation of the head's small orientation noise, [rad].
        close_after_s: Close the gripper this long after the reach ends, [s].
    """

    reach_s: float = 3.0
    head: tuple[float, float, float] = (-0.3, -0.7, 0.85)
    head_noise_rad: float = math.radians(0.5)
    close_after_s: float = 0.3
    _state: _State | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.reach_s) and self.reach_s > 0):
            raise ConfigError(f"reach_s must be > 0, got {self.reach_s!r}")

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        """Plan the reach from the gripper's pose to the first cup."""
        if not robot.cups:
            raise ConfigError("ScriptedReach needs a cup in the robot state")
        state = _State(
            start=robot.gripper.position.copy(),
            goal=robot.cups[0].position.copy(),
            rng=rng,
        )
        direction = state.goal - state.start
        far = norm3(direction) > 1e-6
        state.aim = look_rotation(direction) if far else robot.gripper.wxyz.copy()
        head = np.asarray(self.head, dtype=np.float64)
        state.gaze = look_rotation(state.goal - head)
        self._state = state

    def distraction_interval(self) -> tuple[float, float] | None:
        """Never distracted."""
        return None

    def sample(self, t: float, robot: RobotState) -> Sample:
        """The head looks at the cup; the proxy is on its way to it."""
        st = self._state
        if st is None or st.aim is None or st.gaze is None:
            raise ConfigError("call reset() before sample()")
        s = min_jerk(t / self.reach_s)
        proxy = Pose._own(st.start + s * (st.goal - st.start), st.aim.copy())
        ax, ay, az = st.rng.normal(size=3).tolist()
        angle = float(st.rng.normal(scale=self.head_noise_rad))
        noise = quat_from_axis_angle_floats(ax, ay, az, angle)
        q = quat_multiply_floats(noise, st.gaze.tolist())
        head = Pose(self.head, q)
        closed = t >= self.reach_s + self.close_after_s
        return Sample(t, head, proxy, tracking=True, gripper_closed=closed)
