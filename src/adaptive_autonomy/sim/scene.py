"""The work cell as MJCF, generated in code: the UR10 on a table, a two-finger gripper,
a cup, visual-only markers and cameras. Nothing is downloaded.

What collides: the cups, the finger pads and the table (``SceneConfig.table``)."""

from __future__ import annotations

from dataclasses import dataclass

from .ur10 import HOME, JOINTS, arm_mjcf

#: Finger travel [m]: 0 is closed, this is fully open (each finger).
FINGER_OPEN = 0.05
#: The markers the scene shows (mocap bodies, no collisions), and their colours.
MARKERS = {
    "head": "0.2 0.6 1 0.9",
    "proxy": "1 0.55 0.1 0.6",
    "inferred_target": "0.6 0.2 0.9 0.9",
    "rubber_target": "1 0.9 0.1 0.9",
    "distractor": "1 0 0 0",
}
#: Body (and free joint, geom; site "<name>_grasp") names of the cups, in order, and their
#: colours: the first is the operator's goal.
CUP_NAMES = ("cup", "cup2", "cup3")
CUP_RGBA = ("0.85 0.85 0.9 1", "0.55 0.75 0.95 1", "0.95 0.75 0.55 1")
#: Where the extra cups stand in the home keyframe (reset moves them), [m].
_CUP_HOME = ((0.7, 0.0), (0.7, 0.35), (0.7, -0.35))
#: Joint torque limits of the UR10 [N m] (size 4, 4, 3, 2, 2, 2 joints).
TORQUE_LIMITS = (330, 330, 150, 56, 56, 56)
#: Named cameras for rendering.
CAMERAS = ("front", "side", "top")

#: What of the table can collide (``SceneConfig.table``).
TABLES = ("plane", "box")
#: The physics period the cell is built with [s] (500 Hz); read it back from the model
#: (``Cell.physics_dt``; the control period is ``Cell.dt``).
DT = 0.002


@dataclass(frozen=True)
class SceneConfig:
    """Dimensions of the cell.

    Attributes:
        cup_radius: [m].
        cup_half_height: [m].
        cup_mass: [kg].
        table_top: Height of the table top; the robot base stands on it, [m].
        cups: How many cups stand on the table (1-3). The first is the one the operator
            reaches for; the others make the goal ambiguous for the autonomy side.
        table: What of the table collides. "plane" (the default): a plane at its top
            (the box is only drawn) and no floor. A cylinder on a plane is one of
            MuJoCo's analytic pairs, where on a box it takes the general convex test, so
            a physics step costs about four fifths as much (docs/sim.md, "The faster
            simulator"); the plane is unbounded, so a cup pushed past the table's edge
            stays at its height instead of falling. "box": the box and the floor, as
            drawn.
    """

    cup_radius: float = 0.04
    cup_half_height: float = 0.06
    cup_mass: float = 0.2
    table_top: float = 0.0
    cups: int = 1
    table: str = "plane"

    def __post_init__(self) -> None:
        from ..errors import ConfigError

        if not (isinstance(self.cups, int) and 1 <= self.cups <= len(CUP_NAMES)):
            raise ConfigError(f"cups must be 1 to {len(CUP_NAMES)}, got {self.cups!r}")
        if self.table not in TABLES:
            raise ConfigError(f"table must be one of {list(TABLES)}, got {self.table!r}")


def _gripper() -> str:
    """A parallel two-finger gripper in the flange frame (z out of the flange).

    The fingers slide along the flange's y axis. The TCP site sits between the finger
    pads; its +x is the flange's z (the approach direction), its y the flange's y.
    """
    pad = 'class="pad" type="box" size="0.02 0.01 0.03"'
    return (
        '<body name="gripper" pos="0 0 0" gravcomp="1">'
        '<inertial pos="0 0 0.03" mass="0.9" diaginertia="0.002 0.002 0.001"/>'
        '<geom class="gripper_visual" type="box" size="0.04 0.075 0.02" pos="0 0 0.02"/>'
        '<body name="finger_left" pos="0 0.005 0.04" gravcomp="1">'
        '<joint name="finger_left" class="finger" axis="0 1 0"/>'
        '<inertial pos="0 0.01 0.05" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>'
        '<geom class="gripper_visual" type="box" size="0.008 0.006 0.04" pos="0 0.016 0.04"/>'
        f'<geom name="pad_left" {pad} pos="0 0.01 0.07"/>'
        "</body>"
        '<body name="finger_right" pos="0 -0.005 0.04" gravcomp="1">'
        '<joint name="finger_right" class="finger" axis="0 -1 0"/>'
        '<inertial pos="0 -0.01 0.05" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>'
        '<geom class="gripper_visual" type="box" size="0.008 0.006 0.04" pos="0 -0.016 0.04"/>'
        f'<geom name="pad_right" {pad} pos="0 -0.01 0.07"/>'
        "</body>"
        '<site name="tcp" pos="0 0 0.11" quat="0.7071067811865476 0 -0.7071067811865476 0" '
        'size="0.005" rgba="0 1 0 1"/>'
        "</body>"
    )


def _markers() -> str:
    out = []
    for name, rgba in MARKERS.items():
        size = 0.05 if name == "distractor" else 0.025
        out.append(
            f'<body name="{name}" mocap="true" pos="0 0 -1">'
            f'<geom class="marker" type="sphere" size="{size}" rgba="{rgba}"/>'
            + (
                f'<geom class="marker" type="capsule" size="0.006" fromto="0 0 0 0.15 0 0" '
                f'rgba="{rgba}"/>'
                if name in ("head", "proxy")
                else ""
            )
            + "</body>"
        )
    return "".join(out)


def _cups(c: SceneConfig) -> str:
    out = []
    for name, rgba, (x, y) in zip(CUP_NAMES[: c.cups], CUP_RGBA, _CUP_HOME, strict=False):
        out.append(
            f'<body name="{name}" pos="{x} {y} {c.table_top + c.cup_half_height}">'
            f'<freejoint name="{name}"/>'
            f'<geom name="{name}" type="cylinder" size="{c.cup_radius} {c.cup_half_height}" '
            f'mass="{c.cup_mass}" friction="1.5 0.02 0.002" condim="4" rgba="{rgba}"/>'
            f'<site name="{name}_grasp" pos="0 0 0" size="0.005" rgba="1 0 0 1"/>'
            "</body>"
        )
    return "".join(out)


def cell_mjcf(config: SceneConfig | None = None) -> str:
    """The MJCF of the whole cell."""
    c = config if config is not None else SceneConfig()
    arm_ctrl = "".join(
        f'<position name="{j}" joint="{j}" class="arm" forcerange="-{f} {f}"/>'
        for j, f in zip(JOINTS, TORQUE_LIMITS, strict=True)
    )
    home = " ".join(repr(q) for q in HOME)
    top = c.table_top
    plane = c.table == "plane"
    drawn = ' contype="0" conaffinity="0"' if plane else ""
    table_top = (
        f'<geom name="table_top" type="plane" size="0.8 0.8 0.1" pos="0.5 0 {top}" '
        'rgba="0 0 0 0" group="3" friction="0.8 0.02 0.002"/>'
        if plane
        else ""
    )
    cups_home = " ".join(
        f"{x} {y} {top + c.cup_half_height} 1 0 0 0" for x, y in _CUP_HOME[: c.cups]
    )
    return f"""
<mujoco model="adaptive_autonomy_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{DT!r}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <default>
    <default class="arm">
      <joint axis="0 0 1" damping="2" armature="0.1"/>
      <position kp="20000" dampratio="1"/>
    </default>
    <default class="finger">
      <joint type="slide" range="0 {FINGER_OPEN}" damping="5" armature="0.01"/>
      <position kp="400" dampratio="1" ctrlrange="0 {FINGER_OPEN}" forcerange="-40 40"/>
    </default>
    <default class="link"><geom contype="0" conaffinity="0" rgba="0.7 0.72 0.75 1"/></default>
    <default class="gripper_visual"><geom contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/></default>
    <default class="pad"><geom friction="1.5 0.02 0.002" condim="4" solref="0.004 1" rgba="0.1 0.1 0.1 1"/></default>
    <default class="marker"><geom contype="0" conaffinity="0" group="2"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.27 0.3" rgb2="0.3 0.32 0.35" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.5 -1.5 2.5" dir="-0.2 0.6 -1" diffuse="0.8 0.8 0.8"/>
    <light name="fill" pos="-1 1 2" dir="0.5 -0.3 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 {top - 0.75}" material="floor"{drawn}/>
    <geom name="table" type="box" size="0.8 0.8 0.025" pos="0.5 0 {top - 0.025}" rgba="0.55 0.42 0.3 1" friction="0.8 0.02 0.002"{drawn}/>
    {table_top}
    <geom name="base" type="cylinder" size="0.08 0.04" pos="0 0 {top + 0.04}" contype="0" conaffinity="0" rgba="0.3 0.3 0.32 1"/>
    <camera name="front" pos="1.9 -1.3 1.2" xyaxes="0.56 0.83 0 -0.35 0.24 0.9"/>
    <camera name="side" pos="0.5 -2.2 0.7" xyaxes="1 0 0 0 0.25 1"/>
    <camera name="top" pos="0.5 0 2.6" xyaxes="1 0 0 0 1 0"/>
    <body name="robot" pos="0 0 {top}">
      {arm_mjcf(_gripper())}
    </body>
    {_cups(c)}
    {_markers()}
  </worldbody>
  <actuator>
    {arm_ctrl}
    <position name="finger_left" joint="finger_left" class="finger"/>
    <position name="finger_right" joint="finger_right" class="finger"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="{home} {FINGER_OPEN} {FINGER_OPEN} {cups_home}"
         ctrl="{home} {FINGER_OPEN} {FINGER_OPEN}"/>
  </keyframe>
</mujoco>
"""
