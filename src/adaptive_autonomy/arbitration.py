"""The arbitration's parts (the thesis's /aa_shared): blending the user's target with
the autonomy's, the speed policy, and the metrics of the blend. The stage that applies
them is :class:`~adaptive_autonomy.stages.ArbitrationStage`.

The speed policy keeps the thesis's safety property: the robot's speed is bounded by a
gate on the *user's* confidence alone, so when the operator looks away the robot slows
whatever the autonomy thinks (docs/method.md, "Arbitration").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .autonomy import AutonomyEstimate
from .errors import ConfigError
from .geometry import Pose, dot3, dot4, norm3

FloatArray = npt.NDArray[np.float64]


def slerp(q0: npt.ArrayLike, q1: npt.ArrayLike, s: float) -> FloatArray:
    """Spherical interpolation of unit quaternions (w, x, y, z), the short way round."""
    # Dot products in plain floats, left to right: numpy's a @ b of small vectors is BLAS's,
    # whose kernel (and its rounding) depends on the CPU, and a trial must not.
    a = np.asarray(q0, dtype=np.float64)
    a = a / math.sqrt(dot4(a, a))
    b = np.asarray(q1, dtype=np.float64)
    b = b / math.sqrt(dot4(b, b))
    dot = dot4(a, b)
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:  # nearly equal: lerp, normalised
        out = a + s * (b - a)
        return out / math.sqrt(dot4(out, out))
    theta = math.acos(min(dot, 1.0))
    return (math.sin((1 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)


def blend(x: Pose, y: Pose, alpha: float) -> Pose:
    """The shared target ``m = (1 - alpha) x + alpha y`` (orientation by slerp).

    alpha = 0 gives the user's target x, alpha = 1 the autonomy's y; alpha is clipped to
    [0, 1] and a non-finite alpha counts as 0 (the user decides).
    """
    a = float(alpha) if math.isfinite(alpha) else 0.0
    a = min(max(a, 0.0), 1.0)
    if a == 0.0:
        return x
    if a == 1.0:
        return y
    return Pose._own((1 - a) * x.position + a * y.position, slerp(x.wxyz, y.wxyz, a))


@dataclass(frozen=True)
class SpeedPolicy:
    """The robot's speed scale from the user's confidence alone.

    ``speed = clip((user_alpha - low) / (high - low), 0, 1)``: full speed at or above
    ``high``, stopped at or below ``low``, linear between. The autonomy changes where the
    robot goes, never how fast: so S is as fast as teleoperation while the operator is
    confident, and slows as inference does when they look away.

    Attributes:
        low: User alpha at or below which the robot stops.
        high: User alpha at or above which it moves at full speed.
    """

    low: float = 0.3
    high: float = 0.8

    def __post_init__(self) -> None:
        if not (0.0 <= self.low < self.high <= 1.0):
            raise ConfigError(f"need 0 <= low < high <= 1, got low={self.low}, high={self.high}")

    def speed(self, user_alpha: float) -> float:
        """The speed scale in [0, 1]; a non-finite alpha stops the robot."""
        if not math.isfinite(user_alpha):
            return 0.0
        return min(max((user_alpha - self.low) / (self.high - self.low), 0.0), 1.0)


def helpfulness(
    alpha: float, autonomy_target: FloatArray, gripper: FloatArray, true_goal: FloatArray
) -> float:
    """The alpha-weighted projection of the autonomy's command (from the gripper toward
    its target) onto the unit vector from the gripper to the true goal; in [-alpha, alpha].
    0 when either vector is zero."""
    y = np.asarray(autonomy_target, dtype=np.float64) - gripper
    e = np.asarray(true_goal, dtype=np.float64) - gripper
    ny, ne = norm3(y), norm3(e)
    if ny < 1e-12 or ne < 1e-12:
        return 0.0
    return float(alpha) * dot3(y, e) / (ny * ne)


def friendliness(user_target: FloatArray, final_target: FloatArray, gripper: FloatArray) -> float:
    """The cosine of the angle between the human's command (gripper -> user target) and
    the final command (gripper -> shared target); 1 when either is zero (no
    disagreement)."""
    x = np.asarray(user_target, dtype=np.float64) - gripper
    m = np.asarray(final_target, dtype=np.float64) - gripper
    nx, nm = norm3(x), norm3(m)
    if nx < 1e-12 or nm < 1e-12:
        return 1.0
    return dot3(x, m) / (nx * nm)


@dataclass(frozen=True)
class SharedStep:
    """One arbitration step, for logging and metrics.

    Attributes:
        auto: The autonomy's estimate (None without goals: the user's target alone).
        target: The shared target.
        speed: The speed scale.
        alpha: The autonomy's share used in the blend.
        compared: With ``AutonomyStage(compare=True)``: the most probable goal by each
            predictor ("memory", "amnesic") on the same inputs, for comparing them.
    """

    auto: AutonomyEstimate | None
    target: Pose
    speed: float
    alpha: float
    compared: dict[str, int] = field(default_factory=dict)
