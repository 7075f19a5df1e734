"""The simulated work cell: the MuJoCo model, the controller, the cup, the checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..geometry import Pose
from ..pipeline import Command, RobotState
from ..quaternion import quat_normalize
from .controller import ControllerConfig, ControlStatus, IKController
from .scene import CUP_NAMES, FINGER_OPEN, MARKERS, SceneConfig, cell_mjcf
from .ur10 import JOINTS

FloatArray = npt.NDArray[np.float64]


#: The largest image :meth:`Cell.render` makes, (width, height): the scene's offscreen
#: buffer.
MAX_RENDER = (1280, 960)


def render_size_error(width: int, height: int) -> str:
    """What is wrong with an image size beyond :data:`MAX_RENDER`."""
    return f"image size must be within {MAX_RENDER[0]}x{MAX_RENDER[1]}, got {width}x{height}"


@dataclass(frozen=True)
class CellConfig:
    """Options of the cell.

    Attributes:
        scene: Dimensions of the cell.
        controller: Gains and limits of the arm's controller.
        success_radius: The task succeeds when the TCP is this close to the cup's grasp
            point, [m].
        cup_radius_range: The cup's distance from the base is drawn from this range, [m].
        cup_angle_range: Its bearing from the base's +x axis, [rad].
        cup_separation: With several cups (``scene.cups``), the least distance between
            their centres, [m].
        substeps: Physics steps per control tick. The physics runs at the model's 2 ms;
            the controller (the IK and the servo references) every ``substeps`` of them:
            4 is 125 Hz, the servo rate of UR's CB-series controllers (the e-Series runs
            500 Hz: 1). docs/sim.md shows the study's figures with 1 and 4.
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    success_radius: float = 0.03
    cup_radius_range: tuple[float, float] = (0.55, 0.9)
    cup_angle_range: tuple[float, float] = (-0.7, 0.7)
    cup_separation: float = 0.2
    substeps: int = 4

    def __post_init__(self) -> None:
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 50):
            raise ConfigError(f"substeps must be an integer in 1..50, got {self.substeps!r}")
        if not (math.isfinite(self.success_radius) and self.success_radius > 0):
            raise ConfigError(f"success_radius must be > 0, got {self.success_radius!r}")


@dataclass(frozen=True)
class CellState:
    """What the cell reports after a step (the thesis's /sim_ros_interface, and more).

    Attributes:
        t: Simulated time, [s].
        gripper: TCP pose (the thesis's GripperPose).
        cup: Cup pose (Cup1Pose); its position is the grasp point.
        q: Arm joint positions, shape (6,), [rad].
        qd: Arm joint velocities, shape (6,), [rad/s].
        opening: Finger opening (each finger's travel), [m].
        grasped: Both finger pads touch the cup.
        success: The TCP is within ``success_radius`` of the cup's grasp point.
        status: The controller's flags on this tick.
        cups: Every cup's pose (Cup1Pose, Cup2Pose, ...); the first is ``cup``.
    """

    t: float
    gripper: Pose
    cup: Pose
    q: FloatArray
    qd: FloatArray
    opening: float
    grasped: bool
    success: bool
    status: ControlStatus
    cups: tuple[Pose, ...] = ()

    def robot_state(self) -> RobotState:
        """The part the pipeline takes."""
        return RobotState(self.t, self.gripper, self.cups if self.cups else (self.cup,))


class Cell:
    """A UR10 with a gripper, a table and a cup: physics at 2 ms, control ticks of
    ``CellConfig.substeps`` physics steps (8 ms by default).

    Example:
        >>> cell = Cell()
        >>> state = cell.reset(seed=0)   # home pose, a random cup
        >>> for _ in range(125):         # 1 s toward a pose above the cup, full speed
        ...     _ = cell.step_toward(state.cup.position + (0, 0, 0.2), (1, 0, 0, 0), 1.0, False)
        >>> cell.state().t
        1.0
    """

    def __init__(self, config: CellConfig | None = None):
        self.config = config if config is not None else CellConfig()
        self.model = mujoco.MjModel.from_xml_string(cell_mjcf(self.config.scene))
        self.data = mujoco.MjData(self.model)
        m = self.model
        #: The physics period, from the model, [s].
        self.physics_dt = float(m.opt.timestep)
        self._substeps = self.config.substeps
        #: The control period: ``substeps`` physics steps, [s].
        self.dt = self.physics_dt * self._substeps
        self._tcp = m.site("tcp").id
        self._views: tuple[Any, Any, list[tuple[Any, Any]]] | None = None
        self._cup_site = m.site("cup_grasp").id
        self._cup_body = m.body("cup").id
        self._cup_qadr = m.joint("cup").qposadr[0]
        self._pads = {m.geom("pad_left").id, m.geom("pad_right").id}
        self._cup_geom = m.geom("cup").id
        names = CUP_NAMES[: self.config.scene.cups]
        self._cups = [(m.site(f"{n}_grasp").id, m.body(n).id, m.joint(n).qposadr[0]) for n in names]
        self._fingers = np.array([m.actuator("finger_left").id, m.actuator("finger_right").id])
        self._finger_q = np.array(
            [m.joint("finger_left").qposadr[0], m.joint("finger_right").qposadr[0]]
        )
        self._mocap = {name: m.body_mocapid[m.body(name).id] for name in MARKERS}
        self._tune_servos()
        self.controller = IKController(m, self.data, "tcp", JOINTS, self.config.controller)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.reset(seed=0)

    def _tune_servos(self, damping_ratio: float = 1.5) -> None:
        """Set the arm servos' damping for ``damping_ratio`` at the home configuration.

        (MJCF's ``dampratio`` uses the inertia of the all-zeros configuration, where the
        UR10 lies stretched out; at home the elbow and the wrists would be underdamped and
        overshoot the commanded joint speeds.)
        """
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        for name in JOINTS:
            act = m.actuator(name).id
            dof = m.joint(name).dofadr[0]
            kp = m.actuator_gainprm[act, 0]
            m.actuator_biasprm[act, 2] = -2.0 * damping_ratio * math.sqrt(kp * full[dof, dof])

    # -- episode ------------------------------------------------------------------------

    def reset(self, seed: int | np.random.Generator | None = 0) -> CellState:
        """Put the arm at home, the gripper open, and a cup at a random reachable pose.

        Args:
            seed: Seed or generator for the cup's pose; the same seed, the same cup.
        """
        rng = np.random.default_rng(seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        r = rng.uniform(*self.config.cup_radius_range)
        a = rng.uniform(*self.config.cup_angle_range)
        yaw = rng.uniform(-math.pi, math.pi)
        adr = self._cup_qadr
        d.qpos[adr : adr + 3] = (r * math.cos(a), r * math.sin(a), d.qpos[adr + 2])
        d.qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        placed = [(float(d.qpos[adr]), float(d.qpos[adr + 1]))]
        for _, _, qadr in self._cups[1:]:  # the others: drawn after the first, apart
            for _ in range(1000):
                r = rng.uniform(*self.config.cup_radius_range)
                a = rng.uniform(*self.config.cup_angle_range)
                yaw = rng.uniform(-math.pi, math.pi)
                x, y = r * math.cos(a), r * math.sin(a)
                apart = self.config.cup_separation
                if all(math.hypot(x - px, y - py) >= apart for px, py in placed):
                    break
            else:
                raise ConfigError("cannot place the cups apart: lower cup_separation")
            placed.append((x, y))
            d.qpos[qadr : qadr + 2] = (x, y)
            d.qpos[qadr + 3 : qadr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        for name in MARKERS:
            d.mocap_pos[self._mocap[name]] = (0.0, 0.0, -1.0)
        mujoco.mj_forward(m, d)
        self.controller.reset()
        self._gripper_closed = False
        return self.state()

    def place_cup(self, position: FloatArray) -> CellState:
        """Put the cup (at rest, upright) with its grasp point at ``position`` [m]."""
        d = self.data
        adr = self._cup_qadr
        d.qpos[adr : adr + 3] = position
        d.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
        d.qvel[self.model.joint("cup").dofadr[0] :][:6] = 0.0
        mujoco.mj_forward(self.model, d)
        return self.state()

    # -- stepping -----------------------------------------------------------------------

    def step(self, command: Command) -> ControlStatus:
        """Apply a pipeline command for one control tick (controller, then physics).

        Returns the controller's status; :meth:`state` gives the full state (it costs
        more than a tick, so call it when needed).
        """
        return self.step_toward(
            command.target.position, command.target.wxyz, command.speed, command.gripper_closed
        )

    def step_toward(
        self, position: FloatArray, wxyz: FloatArray, speed: float, gripper_closed: bool
    ) -> ControlStatus:
        """One control tick (:attr:`dt`) toward a target pose at a speed scale in
        [0, 1]: the controller once, then ``substeps`` physics steps."""
        status = self.controller.step(position, wxyz, speed, self.dt)
        self._gripper_closed = bool(gripper_closed)
        self.data.ctrl[self._fingers] = 0.0 if gripper_closed else FINGER_OPEN
        mujoco.mj_step(self.model, self.data, self._substeps)
        return status

    def follow(
        self, target: Pose | None, speed: float, gripper_closed: bool = False
    ) -> ControlStatus:
        """One tick toward ``target`` at ``speed``; with no target yet, hold where the
        gripper is (what a node does before its first command arrives)."""
        if target is None:
            return self.step_toward(
                self.tcp_position().copy(), self.tcp_pose().wxyz, 0.0, gripper_closed
            )
        return self.step_toward(target.position, target.wxyz, speed, gripper_closed)

    def tcp_position(self) -> FloatArray:
        """The TCP position (a view: copy it to keep it), shape (3,), [m]."""
        return self.data.site_xpos[self._tcp]

    def success(self) -> bool:
        """True while the TCP is within ``success_radius`` of the cup's grasp point."""
        xpos = self.data.site_xpos
        ax, ay, az = xpos[self._tcp].tolist()
        bx, by, bz = xpos[self._cup_site].tolist()
        rx, ry, rz = ax - bx, ay - by, az - bz
        return math.sqrt(rx * rx + ry * ry + rz * rz) <= self.config.success_radius

    def set_marker(self, name: str, pose: Pose | FloatArray | None) -> None:
        """Show a marker ("head", "proxy", "inferred_target", "rubber_target",
        "distractor") at a pose or position; None hides it.

        Raises:
            ConfigError: for an unknown marker name.
        """
        if name not in self._mocap:
            raise ConfigError(f"unknown marker {name!r}; available markers: {list(MARKERS)}")
        i = self._mocap[name]
        if pose is None:
            self.data.mocap_pos[i] = (0.0, 0.0, -1.0)
            return
        if isinstance(pose, Pose):
            if not pose.is_valid():
                return
            self.data.mocap_pos[i] = pose.position
            self.data.mocap_quat[i] = quat_normalize(pose.wxyz)
        else:
            p = np.asarray(pose, dtype=np.float64)
            if np.all(np.isfinite(p)):
                self.data.mocap_pos[i] = p

    # -- state --------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Simulated time, [s]."""
        return float(self.data.time)

    def tcp_pose(self) -> Pose:
        """The TCP pose."""
        views = self._views
        if views is None:
            views = self._views = self._make_views()
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, views[1])
        return Pose._copied(views[0], q)

    def _make_views(self) -> tuple[Any, Any, list[tuple[Any, Any]]]:
        """Views into the data of the TCP's position and frame and each cup's grasp
        point and orientation: made once (each ``data.site_xpos`` makes a new array
        object), read per sample. The data's buffers live as long as the cell."""
        d = self.data
        cups = [(d.site_xpos[site], d.xquat[body]) for site, body, _ in self._cups]
        return d.site_xpos[self._tcp], d.site_xmat[self._tcp], cups

    def cup_pose(self) -> Pose:
        """The cup's grasp point and orientation."""
        return Pose(
            self.data.site_xpos[self._cup_site].copy(),
            self.data.xquat[self._cup_body].copy(),
        )

    def cup_poses(self) -> tuple[Pose, ...]:
        """Every cup's grasp point and orientation; the first is the operator's goal."""
        views = self._views
        if views is None:
            views = self._views = self._make_views()
        return tuple(Pose._copied(pos, quat) for pos, quat in views[2])

    def robot_state(self) -> RobotState:
        """What the pipeline and the operator see: the gripper and the cups (cheaper than
        :meth:`state`)."""
        return RobotState(float(self.data.time), self.tcp_pose(), self.cup_poses())

    def grasped(self) -> bool:
        """True while both finger pads touch the cup."""
        touching = set()
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self._cup_geom in pair:
                touching |= pair & self._pads
        return touching == self._pads

    def state(self) -> CellState:
        """The current state."""
        d = self.data
        tcp = self.tcp_pose()
        cup = self.cup_pose()
        return CellState(
            t=float(d.time),
            gripper=tcp,
            cup=cup,
            q=d.qpos[self.controller.qadr].copy(),
            qd=d.qvel[self.controller.dofs].copy(),
            opening=float(np.mean(d.qpos[self._finger_q])),
            grasped=self.grasped(),
            success=self.success(),
            status=self.controller.status,
            cups=(cup, *self.cup_poses()[1:]),
        )

    # -- rendering ----------------------------------------------------------------------

    def render(
        self, camera: str = "front", width: int = 640, height: int = 480
    ) -> npt.NDArray[np.uint8]:
        """An RGB image, shape (height, width, 3), from a named camera.

        Raises:
            ConfigError: for an unknown camera or a size beyond 1280x960.
        """
        from .scene import CAMERAS

        if camera not in CAMERAS:
            raise ConfigError(f"unknown camera {camera!r}; available cameras: {list(CAMERAS)}")
        if not (0 < width <= MAX_RENDER[0] and 0 < height <= MAX_RENDER[1]):
            raise ConfigError(render_size_error(width, height))
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.model, height, width)
        r = self._renderers[key]
        r.update_scene(self.data, camera)
        return r.render().copy()

    def close(self) -> None:
        """Free the renderers."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
