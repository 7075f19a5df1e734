"""The UR10: its published Denavit-Hartenberg parameters, forward kinematics, limits,
and the MJCF of the arm generated from them (so the model's kinematics are exact).

DH convention (standard): ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; frame {6}
is the tool flange, its z axis the flange normal.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Published UR10 DH parameters [m], [rad].
D = (0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922)
A = (0.0, -0.612, -0.5723, 0.0, 0.0, 0.0)
ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
#: Published link masses [kg] (base to wrist 3).
MASSES = (7.1, 12.7, 4.27, 2.0, 2.0, 0.365)
#: Joint names, base to wrist.
JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
#: Maximum joint speeds [rad/s]: 120 deg/s for base, shoulder and elbow, 180 deg/s wrists.
VMAX = tuple(math.radians(v) for v in (120, 120, 120, 180, 180, 180))
#: Joint ranges [rad]. The UR10 allows +-360 deg on every joint; the elbow is limited to
#: +-180 deg here, as in the common URDF, so that the arm cannot fold through itself.
RANGES = (
    ((-2 * math.pi, 2 * math.pi),) * 2 + ((-math.pi, math.pi),) + ((-2 * math.pi, 2 * math.pi),) * 3
)
#: Home configuration, elbow up: the TCP at (0.5, 0, 0.35) m pointing along +x [rad].
HOME = (2.5586, -2.0584, 2.4197, -0.3612, 0.9878, -1.5708)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> FloatArray:
    """``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 matrix."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def forward_kinematics(q: npt.ArrayLike) -> FloatArray:
    """The flange pose in the base frame for joint angles ``q`` (6,) [rad], as 4x4."""
    qs = np.asarray(q, dtype=np.float64)
    t = np.eye(4)
    for i in range(6):
        t = t @ dh_transform(float(qs[i]), D[i], A[i], ALPHA[i])
    return t


def _f(x: float) -> str:
    return repr(float(x))


def _quat_rx(angle: float) -> str:
    return f"{_f(math.cos(angle / 2))} {_f(math.sin(angle / 2))} 0 0"


def _link_visual(i: int) -> str:
    """A capsule along the link: from the joint to the next frame's origin."""
    a, d = A[i], D[i]
    if abs(a) > 1e-9:
        return f'<geom class="link" type="capsule" size="0.05" fromto="0 0 0 {_f(a)} 0 {_f(d)}"/>'
    half = _f(max(d, 0.04) / 2)
    return f'<geom class="link" type="cylinder" size="0.06 {half}" pos="0 0 {_f(d / 2)}"/>'


def _inertial(i: int) -> str:
    """The published mass at the middle of the link, inertia of a uniform cylinder of
    radius 6 cm over the link's length (the published UR10 has no public inertias)."""
    a, d = A[i], D[i]
    length = max(math.hypot(a, d), 0.08)
    m = MASSES[i]
    r = 0.06
    axial = 0.5 * m * r * r
    transverse = m * (3 * r * r + length * length) / 12.0
    if abs(a) > 1e-9:  # link along x
        diag = (axial, transverse, transverse)
    else:  # link along z
        diag = (transverse, transverse, axial)
    pos = f"{_f(a / 2)} 0 {_f(d / 2)}"
    return f'<inertial pos="{pos}" mass="{_f(m)}" diaginertia="{" ".join(_f(v) for v in diag)}"/>'


def arm_mjcf(tool: str) -> str:
    """The arm's body chain as MJCF, with ``tool`` (MJCF) mounted in the flange frame."""
    # Body i sits at frame {i-1} and turns about its z axis; the fixed part of the DH
    # transform, translation (a, 0, d) then Rx(alpha), places the next body.
    xml = tool
    for i in reversed(range(6)):
        lo, hi = RANGES[i]
        inner = (
            f'<body name="flange" pos="{_f(A[i])} 0 {_f(D[i])}" quat="{_quat_rx(ALPHA[i])}" '
            'gravcomp="1">'
            f"{xml}</body>"
            if i == 5
            else (
                f'<body name="link{i + 2}" pos="{_f(A[i])} 0 {_f(D[i])}" '
                f'quat="{_quat_rx(ALPHA[i])}" gravcomp="1">{xml}</body>'
            )
        )
        xml = (
            f'<joint name="{JOINTS[i]}" class="arm" range="{_f(lo)} {_f(hi)}"/>'
            f"{_inertial(i)}{_link_visual(i)}{inner}"
        )
    return f'<body name="link1" pos="0 0 0" gravcomp="1">{xml}</body>'
