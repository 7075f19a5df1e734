"""Differential inverse kinematics for the arm: damped least squares on MuJoCo's site
Jacobian, with the joint velocity limit scaled by the confidence, an acceleration
limit, joint limits and a workspace clamp."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from .ur10 import RANGES, VMAX

FloatArray = npt.NDArray[np.float64]


class ControlStatus(enum.IntFlag):
    """What the controller did on a tick. Flags combine; ``OK`` (0) is plain tracking.

    HOLDING: speed 0 (alpha = 0 or a hold): the joint references did not move.
    INVALID_TARGET: the target was NaN, infinite or had a zero quaternion; the arm holds.
    CLAMPED: the target was outside the workspace and was moved onto its boundary.
    SPEED_LIMITED: the joint speeds were scaled down to ``speed * vmax``.
    ACCEL_LIMITED: the change of joint speeds was scaled down to the acceleration limit.
    JOINT_LIMIT: a joint reference was stopped at its range.
    """

    OK = 0
    HOLDING = 1
    INVALID_TARGET = 2
    CLAMPED = 4
    SPEED_LIMITED = 8
    ACCEL_LIMITED = 16
    JOINT_LIMIT = 32


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and limits of :class:`IKController`.

    Attributes:
        position_gain: Task-space gain on the position error, [1/s].
        orientation_gain: Task-space gain on the orientation error, [1/s].
        damping: Damping of the least squares (lambda), [m] ~ [rad].
        vmax: Joint speed limits at full confidence, [rad/s]. UR10: 120 deg/s for base,
            shoulder and elbow, 180 deg/s for the wrists.
        accel: Joint acceleration limits, [rad/s^2].
        velocity_margin: The controller plans at this fraction of ``speed * vmax`` so the
            position servos' tracking stays under the limit.
        workspace_lo: Lower corner of the box targets are clamped to, [m].
        workspace_hi: Upper corner, [m].
        reach: Targets farther than this from the shoulder are pulled in, [m].
    """

    position_gain: float = 6.0
    orientation_gain: float = 4.0
    damping: float = 0.05
    vmax: tuple[float, ...] = VMAX
    accel: tuple[float, ...] = (4.0, 4.0, 4.0, 8.0, 8.0, 8.0)
    velocity_margin: float = 0.98
    workspace_lo: tuple[float, float, float] = (-1.2, -1.2, 0.02)
    workspace_hi: tuple[float, float, float] = (1.2, 1.2, 1.3)
    reach: float = 1.25
    ranges: tuple[tuple[float, float], ...] = field(default=RANGES)

    def __post_init__(self) -> None:
        for name in ("position_gain", "orientation_gain", "reach"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v!r}")
        if not (0 <= self.damping < 10):
            raise ConfigError(f"damping must be in [0, 10), got {self.damping!r}")
        if not (0 < self.velocity_margin <= 1):
            raise ConfigError(f"velocity_margin must be in (0, 1], got {self.velocity_margin!r}")
        for name in ("vmax", "accel"):
            v = getattr(self, name)
            if len(v) != 6 or not all(math.isfinite(x) and x > 0 for x in v):
                raise ConfigError(f"{name} needs 6 finite values > 0, got {v!r}")
        if not all(lo < hi for lo, hi in zip(self.workspace_lo, self.workspace_hi, strict=True)):
            raise ConfigError("workspace_lo must be below workspace_hi on every axis")


def _rotation_error(target_wxyz: FloatArray, current_xmat: FloatArray, out: FloatArray) -> None:
    """Write into ``out`` the rotation vector (axis * angle, world frame, angle in
    [0, pi]) that takes the current orientation to the target one."""
    cur = np.empty(4)
    mujoco.mju_mat2Quat(cur, current_xmat)
    mujoco.mju_negQuat(cur, cur)
    err = np.empty(4)
    mujoco.mju_mulQuat(err, target_wxyz, cur)
    if err[0] < 0:
        err *= -1.0
    mujoco.mju_quat2Vel(out, err, 1.0)


class IKController:
    """Drives the arm's position actuators toward a target pose of a site.

    Each :meth:`step` computes joint speeds by damped least squares, caps them at
    ``speed * vmax`` (immediately: a drop in confidence slows the arm at once), limits
    their change by ``accel`` (so a rise in confidence or a jump of the target does not
    jerk the arm), integrates them into the joint references and writes those to the
    position actuators. ``speed = 0`` leaves the references exactly where they are.

    Args:
        model: The MuJoCo model.
        data: Its data (read for the state, written for ``ctrl``).
        site: The controlled site (the TCP).
        joints: The arm's joint names, base to wrist.
        config: Gains and limits.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        site: str,
        joints: tuple[str, ...],
        config: ControllerConfig | None = None,
    ):
        self.model, self.data = model, data
        self.config = config if config is not None else ControllerConfig()
        self.site_id = model.site(site).id
        self.dofs = np.array([model.joint(j).dofadr[0] for j in joints])
        self.qadr = np.array([model.joint(j).qposadr[0] for j in joints])
        self.actuators = np.array([model.actuator(j).id for j in joints])
        cfg = self.config
        self._vmax = np.asarray(cfg.vmax, dtype=np.float64) * cfg.velocity_margin
        self._accel = np.asarray(cfg.accel, dtype=np.float64)
        self._lo = np.array([r[0] for r in cfg.ranges])
        self._hi = np.array([r[1] for r in cfg.ranges])
        self._ws_lo = np.asarray(cfg.workspace_lo)
        self._ws_hi = np.asarray(cfg.workspace_hi)
        self._shoulder = (0.0, 0.0, 0.1273)
        self._ref = mujoco.MjData(model)
        self._jac = np.zeros((6, 6))
        self._err = np.zeros(6)
        self._lam2 = np.eye(6) * (self.config.damping**2)
        # 2 a (0.9)^2: the braking curve keeps a 10 % margin on the acceleration limit.
        self._accel2 = 2.0 * self._accel * 0.81
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.reset()

    def reset(self) -> None:
        """Take the current joint positions as the references, at rest."""
        self.q_ref = self.data.qpos[self.qadr].copy()
        self.qd_cmd = np.zeros(6)
        self.status = ControlStatus.HOLDING
        self.data.ctrl[self.actuators] = self.q_ref

    @property
    def speed_fraction(self) -> float:
        """How fast the joints are commanded to move now, as the speed scale that would
        cap them there: the largest ``|qd| / (velocity_margin * vmax)``, in [0, 1]."""
        return min(float(np.max(np.abs(self.qd_cmd) / self._vmax)), 1.0)

    def clamp(self, position: FloatArray) -> tuple[FloatArray, bool]:
        """The position moved into the workspace box and within reach of the shoulder."""
        lo, hi = self.config.workspace_lo, self.config.workspace_hi
        p = [min(max(float(position[i]), lo[i]), hi[i]) for i in range(3)]
        sx, sy, sz = self._shoulder
        rx, ry, rz = p[0] - sx, p[1] - sy, p[2] - sz
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        reach = self.config.reach
        if dist > reach:
            k = reach / dist
            p = [sx + rx * k, sy + ry * k, sz + rz * k]
        clamped = any(p[i] != float(position[i]) for i in range(3))
        return np.array(p), clamped

    def step(
        self, position: FloatArray, wxyz: FloatArray, speed: float, dt: float
    ) -> ControlStatus:
        """One control tick toward the target pose.

        Args:
            position: Target position of the site, shape (3,), [m].
            wxyz: Target orientation (w, x, y, z); need not be unit.
            speed: Speed scale in [0, 1] (the confidence); clipped into it, NaN is 0.
            dt: Control period, [s].

        Returns:
            The status flags of this tick (also kept in :attr:`status`).
        """
        status = ControlStatus.OK
        speed = float(speed)
        speed = min(max(speed, 0.0), 1.0) if math.isfinite(speed) else 0.0
        px, py, pz = position.tolist() if isinstance(position, np.ndarray) else map(float, position)
        w, x, y, z = wxyz.tolist() if isinstance(wxyz, np.ndarray) else map(float, wxyz)
        qn = math.sqrt(w * w + x * x + y * y + z * z)
        if not (math.isfinite(px + py + pz) and math.isfinite(qn) and qn > 0.0):
            status |= ControlStatus.INVALID_TARGET
            speed = 0.0
        if speed == 0.0:
            self.qd_cmd = np.zeros(6)
            self.status = status | ControlStatus.HOLDING
            return self.status  # references untouched: the arm holds exactly
        pos, clamped = self.clamp((px, py, pz))  # type: ignore[arg-type]
        if clamped:
            status |= ControlStatus.CLAMPED
        # Kinematics of the reference configuration, not of the measured one: the IK then
        # converges on its own, and the servos follow without a loop through the IK.
        m, ref, site = self.model, self._ref, self.site_id
        ref.qpos[self.qadr] = self.q_ref
        mujoco.mj_kinematics(m, ref)
        mujoco.mj_comPos(m, ref)
        mujoco.mj_jacSite(m, ref, self._jacp, self._jacr, site)
        jac, err = self._jac, self._err
        jac[:3] = self._jacp[:, self.dofs]
        jac[3:] = self._jacr[:, self.dofs]
        cfg = self.config
        err[:3] = pos - ref.site_xpos[site]
        _rotation_error(np.array((w / qn, x / qn, y / qn, z / qn)), ref.site_xmat[site], err[3:])
        err[3:] *= cfg.orientation_gain / cfg.position_gain
        # The joint step toward the target, to first order (damped least squares).
        a = jac @ jac.T
        a += self._lam2
        mujoco.mju_cholFactor(a, 0.0)
        sol = np.empty(6)
        mujoco.mju_cholSolve(sol, a, err)
        to_go = jac.T @ sol
        qd = cfg.position_gain * to_go
        abs_qd = np.abs(qd)
        # Braking curve: no joint faster than it can stop in the distance left to it.
        over = (abs_qd / (np.sqrt(self._accel2 * np.abs(to_go)) + 1e-12)).max()
        # Speed cap, keeping the direction.
        cap = self._vmax * speed
        over_cap = (abs_qd / cap).max()
        if over_cap > 1.0 and over_cap >= over:
            status |= ControlStatus.SPEED_LIMITED
        over = max(over, over_cap)
        if over > 1.0:
            qd /= over
        # Acceleration limit on the change; a lower cap applies at once.
        prev = np.minimum(np.maximum(self.qd_cmd, -cap), cap)
        change = qd - prev
        over = (np.abs(change) / (self._accel * dt)).max()
        if over > 1.0:
            change /= over
            status |= ControlStatus.ACCEL_LIMITED
        qd = np.minimum(np.maximum(prev + change, -cap), cap)
        q_new = self.q_ref + qd * dt
        limited = np.minimum(np.maximum(q_new, self._lo), self._hi)
        if (limited != q_new).any():
            status |= ControlStatus.JOINT_LIMIT
            qd = (limited - self.q_ref) / dt
        self.q_ref = limited
        self.qd_cmd = qd
        self.data.ctrl[self.actuators] = limited
        self.status = status
        return status
