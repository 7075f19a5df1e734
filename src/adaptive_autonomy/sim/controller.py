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
from ..native import mypyc_attr
from .ik_kernel import WORK_ROWS, pack_params, tick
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


HOLDING, INVALID_TARGET = int(ControlStatus.HOLDING), int(ControlStatus.INVALID_TARGET)
#: Every combination of the flags, made once (IntFlag's ``|`` is slow in the tick loop).
_STATUS = [ControlStatus(v) for v in range(64)]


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


def _as_slice(index: npt.NDArray[np.int64]) -> slice | npt.NDArray[np.int64]:
    """A slice for consecutive indices (cheaper to index with), else the indices."""
    a = int(index[0])
    if index.tolist() == list(range(a, a + len(index))):
        return slice(a, a + len(index))
    return index


@mypyc_attr(serializable=True)  # (a compiled build pickles and copies it too)
class IKController:
    """Drives the arm's position actuators toward a target pose of a site.

    Each :meth:`step` computes joint speeds by damped least squares, caps them at
    ``speed * vmax`` (immediately: a drop in confidence slows the arm at once), limits
    their change by ``accel`` (so a rise in confidence or a jump of the target does not
    jerk the arm), integrates them into the joint references and writes those to the
    position actuators. ``speed = 0`` leaves the references exactly where they are. The
    arithmetic after MuJoCo's kinematics is :func:`.ik_kernel.tick` (compiled with numba).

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
        self._shoulder = (0.0, 0.0, 0.1273)
        self._ref = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._work = np.zeros((WORK_ROWS, 6))
        self._target = np.zeros(7)
        limits = np.array([*cfg.workspace_lo, *cfg.workspace_hi, *self._shoulder, cfg.reach])
        self._params = pack_params(
            self._vmax, self._accel, self._lo, self._hi, limits, self.dofs,
            float(cfg.damping**2), cfg.position_gain, cfg.orientation_gain / cfg.position_gain,
        )  # fmt: skip
        self._qsel = _as_slice(self.qadr)
        self._asel = _as_slice(self.actuators)
        self.reset()
        self._warm()

    def _warm(self) -> None:
        """Run the compiled kernel once on copies (no state changes): its first call
        compiles it, or loads it from numba's cache, which took 0.6 s here. That belongs
        to building the cell, not to the first moving tick of a real-time loop (a node
        that holds its lock meanwhile starves its inputs, and its watchdog stops the
        arm)."""
        ref, site = self._ref, self.site_id
        mujoco.mj_kinematics(self.model, ref)
        target = np.array([*ref.site_xpos[site].tolist(), 1.0, 0.0, 0.0, 0.0])
        tick(
            target, self._params, ref.site_xpos[site], ref.site_xmat[site], self._jacp.copy(),
            self._jacr.copy(), self.q_ref.copy(), self.qd_cmd.copy(), self._work.copy(), 0.5,
            0.008,
        )  # fmt: skip

    def reset(self) -> None:
        """Take the current joint positions as the references, at rest."""
        self.q_ref = self.data.qpos[self.qadr].copy()
        self.qd_cmd = np.zeros(6)
        self._fraction = 0.0
        self.status = ControlStatus.HOLDING
        self.data.ctrl[self.actuators] = self.q_ref

    @property
    def speed_fraction(self) -> float:
        """How fast the joints are commanded to move now, as the speed scale that would
        cap them there: the largest ``|qd| / (velocity_margin * vmax)``, in [0, 1]."""
        return min(self._fraction, 1.0)

    def clamp(self, position: FloatArray) -> tuple[FloatArray, bool]:
        """The position moved into the workspace box and within reach of the shoulder
        (what :meth:`step` does to its target)."""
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
        status = 0  # the flags as an int until the end
        speed = float(speed)
        speed = min(max(speed, 0.0), 1.0) if math.isfinite(speed) else 0.0
        px, py, pz = position.tolist() if isinstance(position, np.ndarray) else map(float, position)
        w, x, y, z = wxyz.tolist() if isinstance(wxyz, np.ndarray) else map(float, wxyz)
        qn = math.sqrt(w * w + x * x + y * y + z * z)
        if not (math.isfinite(px + py + pz) and math.isfinite(qn) and qn > 0.0):
            status |= INVALID_TARGET
            speed = 0.0
        if speed == 0.0:
            self.qd_cmd[:] = 0.0
            self._fraction = 0.0
            self.status = _STATUS[status | HOLDING]
            return self.status  # references untouched: the arm holds exactly
        # Kinematics of the reference configuration, not of the measured one: the IK then
        # converges on its own, and the servos follow without a loop through the IK.
        m, ref, site = self.model, self._ref, self.site_id
        ref.qpos[self._qsel] = self.q_ref
        mujoco.mj_kinematics(m, ref)
        mujoco.mj_comPos(m, ref)
        mujoco.mj_jacSite(m, ref, self._jacp, self._jacr, site)
        self._target[:] = (px, py, pz, w / qn, x / qn, y / qn, z / qn)
        # The rest (the workspace clamp, the task error, damped least squares, the
        # braking curve, the speed cap, the acceleration limit, the joint ranges) is
        # plain arithmetic over six joints: it updates q_ref and qd_cmd in place.
        work = self._work
        status |= tick(
            self._target, self._params, ref.site_xpos[site], ref.site_xmat[site], self._jacp,
            self._jacr, self.q_ref, self.qd_cmd, work, speed, dt,
        )  # fmt: skip
        self._fraction = float(work[13, 0])
        self.data.ctrl[self._asel] = self.q_ref
        self.status = _STATUS[status]
        return self.status
