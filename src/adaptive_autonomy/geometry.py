"""Poses, forward directions and the closest points between two lines.

Line a is ``A(t) = a0 + t * va`` (the head's, in the inference) and line b is
``B(u) = b0 + u * vb`` (the proxy's). The scalar functions here work on Python floats
(the streaming hot path) and the batch functions on arrays of N; both evaluate the same
expressions in the same order, so they agree to the last bit.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import InputShapeError, InvalidPoseError
from .native import mypyc_attr
from .quaternion import parse_axis, unit_quaternion, wxyz_to_xyzw, xyzw_to_wxyz
from .status import Status

FloatArray = npt.NDArray[np.float64]

#: Lines whose sin^2(angle) is at or below this are treated as parallel.
PARALLEL_TOL = 1e-12


def floats3(v: Sequence[float] | FloatArray) -> tuple[float, float, float]:
    """A 3-vector (an array, a tuple, a list) as three plain floats: for one vector
    numpy's call overhead outweighs its arithmetic."""
    x, y, z = v.tolist() if isinstance(v, np.ndarray) else v
    return float(x), float(y), float(z)


def dot3(a: FloatArray, b: FloatArray) -> float:
    """The dot product of two 3-vectors in plain floats, left to right. The same bits on
    every CPU, where numpy's ``a @ b`` is BLAS's: its kernel, chosen for the CPU, rounds
    differently on one with AVX-512 than on one without (docs/sweep.md, "Reproducible on
    any machine")."""
    x0, y0, z0 = a.tolist()
    x1, y1, z1 = b.tolist()
    return x0 * x1 + y0 * y1 + z0 * z1


def dot4(a: FloatArray, b: FloatArray) -> float:
    """The dot product of two 4-vectors (quaternions) in plain floats, as :func:`dot3`."""
    w0, x0, y0, z0 = a.tolist()
    w1, x1, y1, z1 = b.tolist()
    return w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1


def norm3(v: FloatArray) -> float:
    """The length of one 3-vector, in plain floats: a sixth of ``np.linalg.norm``'s time
    for one vector, which per sample adds up."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


def moving_mean(raw: FloatArray, width: int, n: int) -> FloatArray:
    """The means of ``width`` rows of ``raw`` from each of its first ``n`` rows on, summed
    in order, element by element. (``np.convolve`` would sum them with BLAS's dot, whose
    kernel, and so its rounding, depends on the CPU: a trial's numbers, or a synthetic
    session's, must not.)"""
    w = 1.0 / width
    out = raw[:n] * w
    for j in range(1, width):
        out += raw[j : j + n] * w
    return out


_PACK3 = struct.Struct("3d").pack
_PACK4 = struct.Struct("4d").pack
_frombuffer = np.frombuffer


def _frozen_array(values: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    arr = np.array(values, dtype=np.float64)
    if arr.shape != shape:
        raise InputShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)  # read-only (half the time of flags.writeable = False)
    return arr


@mypyc_attr(native_class=False)  # (a compiled build keeps it a Python class)
@dataclass(frozen=True, eq=False)
class Pose:
    """A position and an orientation.

    Attributes:
        position: Shape (3,), [m].
        wxyz: ``(w, x, y, z)`` quaternion, shape (4,). Not required to be unit or finite:
            a tracker may send anything, and the inference rejects bad poses with a status.
            Use :meth:`normalized` or :meth:`validated` to get a clean one.
    """

    position: FloatArray
    wxyz: FloatArray

    def __init__(self, position: npt.ArrayLike, wxyz: npt.ArrayLike = (1.0, 0.0, 0.0, 0.0)):
        object.__setattr__(self, "position", _frozen_array(position, (3,), "position"))
        object.__setattr__(self, "wxyz", _frozen_array(wxyz, (4,), "wxyz"))

    @classmethod
    def _own(cls, position: FloatArray, wxyz: FloatArray) -> Pose:
        """A pose that takes over two new float64 arrays of shapes (3,) and (4,) that no
        one else holds (made by the caller for it): frozen, not copied."""
        pose = object.__new__(cls)
        position.setflags(write=False)
        wxyz.setflags(write=False)
        object.__setattr__(pose, "position", position)
        object.__setattr__(pose, "wxyz", wxyz)
        return pose

    @classmethod
    def _of(cls, position: Sequence[float], wxyz: Sequence[float]) -> Pose:
        """A pose of three and four plain floats, its arrays read-only from the start:
        made on the bytes the floats pack to, which nothing can write (a third of the
        time of ``np.array`` and ``setflags``; the same float64 values)."""
        x, y, z = position
        w, qx, qy, qz = wxyz
        pose = object.__new__(cls)
        fields = pose.__dict__  # (past the frozen class's __setattr__, as _own is)
        fields["position"] = _frombuffer(_PACK3(x, y, z))
        fields["wxyz"] = _frombuffer(_PACK4(w, qx, qy, qz))
        return pose

    @classmethod
    def _copied(cls, position: FloatArray, wxyz: FloatArray) -> Pose:
        """A pose of read-only copies of two float64 arrays of shapes (3,) and (4,) (views
        into the simulator's state, say), as :meth:`_of` makes them."""
        pose = object.__new__(cls)
        fields = pose.__dict__
        fields["position"] = _frombuffer(position.tobytes())
        fields["wxyz"] = _frombuffer(wxyz.tobytes())
        return pose

    @classmethod
    def identity(cls) -> Pose:
        """The pose at the origin with no rotation."""
        return cls((0.0, 0.0, 0.0))

    @classmethod
    def from_xyzw(cls, position: npt.ArrayLike, xyzw: npt.ArrayLike) -> Pose:
        """Build from an (x, y, z, w) quaternion, as ROS and three.js store it."""
        return cls(position, xyzw_to_wxyz(xyzw))

    @property
    def xyzw(self) -> FloatArray:
        """The quaternion as (x, y, z, w)."""
        return wxyz_to_xyzw(self.wxyz)

    def is_valid(self) -> bool:
        """True if the position is finite and the quaternion finite and non-zero."""
        x, y, z = self.position.tolist()
        w, qx, qy, qz = self.wxyz.tolist()
        isf = math.isfinite
        return (
            isf(x) and isf(y) and isf(z) and isf(w) and isf(qx) and isf(qy) and isf(qz)
            and (w != 0.0 or qx != 0.0 or qy != 0.0 or qz != 0.0)
        )  # fmt: skip

    def normalized(self) -> Pose:
        """The same pose with a unit quaternion.

        Raises:
            InvalidPoseError: if the pose is not valid (see :meth:`is_valid`).
        """
        if not self.is_valid():
            raise InvalidPoseError(
                f"cannot normalise pose with position {self.position.tolist()} and "
                f"wxyz {self.wxyz.tolist()}: needs a finite position and a finite, "
                "non-zero quaternion"
            )
        q = unit_quaternion(*self.wxyz.tolist())
        assert q is not None  # a valid pose has a finite, non-zero quaternion
        return Pose(self.position, q)

    def forward(self, axis: str | npt.ArrayLike = "+x") -> FloatArray:
        """The unit direction the pose points along: its rotation applied to ``axis``.

        Raises:
            InvalidPoseError: if the pose is not valid.
        """
        w, x, y, z = self.normalized().wxyz.tolist()
        return np.array(forward_scalar(w, x, y, z, parse_axis(axis)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(
            np.array_equal(self.position, other.position) and np.array_equal(self.wxyz, other.wxyz)
        )

    def __hash__(self) -> int:
        return hash((tuple(self.position.tolist()), tuple(self.wxyz.tolist())))

    def __repr__(self) -> str:
        p = ", ".join(f"{v:.6g}" for v in self.position)
        q = ", ".join(f"{v:.6g}" for v in self.wxyz)
        return f"Pose(position=({p}), wxyz=({q}))"


def forward_scalar(
    w: float, x: float, y: float, z: float, axis: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Rotation of unit quaternion (w, x, y, z) applied to ``axis``; Python floats.

    For +x this is the thesis's ``(1 - 2(y^2 + z^2), 2(xy + zw), 2(xz - yw))``.
    """
    ax, ay, az = axis
    if ax == 1.0 and ay == 0.0 and az == 0.0:
        return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w))
    c0 = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w))
    c1 = (2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w))
    c2 = (2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y))
    return (
        ax * c0[0] + ay * c1[0] + az * c2[0],
        ax * c0[1] + ay * c1[1] + az * c2[1],
        ax * c0[2] + ay * c1[2] + az * c2[2],
    )


def forward_columns(
    w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray, axis: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Forward directions from quaternion components (each shape (N,)): the array form of
    :func:`forward_scalar`, same expressions, so the two agree bit for bit."""
    ax, ay, az = axis
    c0 = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w))
    if ax == 1.0 and ay == 0.0 and az == 0.0:
        return c0
    c1 = (2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w))
    c2 = (2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y))
    return (
        ax * c0[0] + ay * c1[0] + az * c2[0],
        ax * c0[1] + ay * c1[1] + az * c2[1],
        ax * c0[2] + ay * c1[2] + az * c2[2],
    )


def forward_batch(wxyz: npt.ArrayLike, axis: str | npt.ArrayLike = "+x") -> FloatArray:
    """Forward directions of N unit quaternions, shape (N, 4) -> (N, 3)."""
    q = np.asarray(wxyz, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise InputShapeError(f"wxyz must have shape (N, 4), got {q.shape}")
    return np.stack(forward_columns(q[:, 0], q[:, 1], q[:, 2], q[:, 3], parse_axis(axis)), 1)


@mypyc_attr(native_class=False)
@dataclass(frozen=True)
class ClosestPoints:
    """The shortest segment between line a and line b (one pair, or N pairs).

    Attributes:
        t: Parameter on line a, shape () or (N,).
        u: Parameter on line b, shape () or (N,).
        point_a: ``a0 + t * va``, shape (3,) or (N, 3), [m].
        point_b: ``b0 + u * vb``, shape (3,) or (N, 3), [m].
        midpoint: ``(point_a + point_b) / 2``: the inferred point, [m].
        distance: ``|point_b - point_a|``, [m]; 0 when the lines intersect.
        status: :class:`Status` flags (PARALLEL, BEHIND_HEAD for t < 0, BEHIND_PROXY
            for u < 0), an int or an int array of shape (N,).
    """

    t: FloatArray
    u: FloatArray
    point_a: FloatArray
    point_b: FloatArray
    midpoint: FloatArray
    distance: FloatArray
    status: npt.NDArray[np.uint8]


_PAR = int(Status.PARALLEL)
_BH = int(Status.BEHIND_HEAD)
_BP = int(Status.BEHIND_PROXY)


def closest_scalar(
    a0: tuple[float, float, float],
    va: tuple[float, float, float],
    b0: tuple[float, float, float],
    vb: tuple[float, float, float],
    rays: bool = False,
    parallel_tol: float = PARALLEL_TOL,
) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float], float, int]:
    """Closest points of two lines, on Python floats (the streaming hot path).

    Returns ``(t, u, point_a, point_b, distance, status)``. See :func:`closest_points`.
    """
    a0x, a0y, a0z = a0
    vax, vay, vaz = va
    b0x, b0y, b0z = b0
    vbx, vby, vbz = vb
    wx = a0x - b0x
    wy = a0y - b0y
    wz = a0z - b0z
    a = vax * vax + vay * vay + vaz * vaz
    b = vax * vbx + vay * vby + vaz * vbz
    c = vbx * vbx + vby * vby + vbz * vbz
    d = vax * wx + vay * wy + vaz * wz
    e = vbx * wx + vby * wy + vbz * wz
    det = a * c - b * b
    status = 0
    if det <= parallel_tol * (a * c):
        status = _PAR
        t = -d / a
        u = 0.0
        edge = rays
    else:
        t = (b * e - c * d) / det
        u = (a * e - b * d) / det
        if t < 0.0:
            status |= _BH
        if u < 0.0:
            status |= _BP
        edge = rays and (t < 0.0 or u < 0.0)
    if edge:
        # The minimum over t, u >= 0 lies on the edge u = 0 or on the edge t = 0.
        t1 = max(0.0, -d / a)
        ex = wx + t1 * vax
        ey = wy + t1 * vay
        ez = wz + t1 * vaz
        u2 = max(0.0, e / c)
        fx = wx - u2 * vbx
        fy = wy - u2 * vby
        fz = wz - u2 * vbz
        if fx * fx + fy * fy + fz * fz < ex * ex + ey * ey + ez * ez:
            t, u = 0.0, u2
        else:
            t, u = t1, 0.0
    pa = (a0x + t * vax, a0y + t * vay, a0z + t * vaz)
    pb = (b0x + u * vbx, b0y + u * vby, b0z + u * vbz)
    dx = pb[0] - pa[0]
    dy = pb[1] - pa[1]
    dz = pb[2] - pa[2]
    return t, u, pa, pb, math.sqrt(dx * dx + dy * dy + dz * dz), status


def _cols(arr: npt.ArrayLike, name: str) -> FloatArray:
    out = np.asarray(arr, dtype=np.float64)
    if out.ndim == 1:
        out = out[None, :]
    if out.ndim != 2 or out.shape[1] != 3:
        raise InputShapeError(f"{name} must have shape (3,) or (N, 3), got {np.shape(arr)}")
    return out


def closest_points(
    a0: npt.ArrayLike,
    va: npt.ArrayLike,
    b0: npt.ArrayLike,
    vb: npt.ArrayLike,
    *,
    rays: bool = False,
    parallel_tol: float = PARALLEL_TOL,
) -> ClosestPoints:
    """Closest points between line a and line b: one pair (shapes (3,)) or N pairs ((N, 3)).

    Solves the thesis's 2x2 system by Cramer's rule. Directions need not be unit but must
    be non-zero and finite.

    Args:
        a0: Point on line a, [m].
        va: Direction of line a.
        b0: Point on line b, [m].
        vb: Direction of line b.
        rays: Keep the closest points in front of both origins (t >= 0, u >= 0): the
            closest points of the two rays instead of the two lines.
        parallel_tol: Lines with sin^2(angle) <= this are parallel; their closest points
            are then taken at ``b0`` (u = 0) and its projection on line a.

    Raises:
        InputShapeError: if the shapes do not match.
    """
    single = np.ndim(a0) == 1
    A0, VA, B0, VB = (_cols(x, n) for x, n in ((a0, "a0"), (va, "va"), (b0, "b0"), (vb, "vb")))
    n = A0.shape[0]
    if not all(x.shape[0] == n for x in (VA, B0, VB)):
        raise InputShapeError(
            f"a0, va, b0, vb must all have the same length, got "
            f"{[x.shape[0] for x in (A0, VA, B0, VB)]}"
        )
    t, u, pa, pb, dist, status = closest_batch(A0, VA, B0, VB, rays, parallel_tol)
    mid = 0.5 * (pa + pb)
    if single:
        return ClosestPoints(t[0], u[0], pa[0], pb[0], mid[0], dist[0], status[0])
    return ClosestPoints(t, u, pa, pb, mid, dist, status)


def closest_batch(
    a0: FloatArray,
    va: FloatArray,
    b0: FloatArray,
    vb: FloatArray,
    rays: bool = False,
    parallel_tol: float = PARALLEL_TOL,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, npt.NDArray[np.uint8]]:
    """Array form of :func:`closest_scalar` on (N, 3) arrays, without input checks.

    Returns ``(t, u, point_a, point_b, distance, status)``, shapes (N,), (N,), (N, 3),
    (N, 3), (N,), (N,).
    """
    t, u, pa, pb, dist, status = closest_columns(
        (a0[:, 0], a0[:, 1], a0[:, 2]),
        (va[:, 0], va[:, 1], va[:, 2]),
        (b0[:, 0], b0[:, 1], b0[:, 2]),
        (vb[:, 0], vb[:, 1], vb[:, 2]),
        rays,
        parallel_tol,
    )
    return t, u, np.stack(pa, 1), np.stack(pb, 1), dist, status


Columns = tuple[FloatArray, FloatArray, FloatArray]


def closest_columns(
    a0: Columns, va: Columns, b0: Columns, vb: Columns, rays: bool, parallel_tol: float
) -> tuple[FloatArray, FloatArray, Columns, Columns, FloatArray, npt.NDArray[np.uint8]]:
    """:func:`closest_scalar` on component arrays (each shape (N,)): the same expressions
    in the same order, so the two agree bit for bit."""
    a0x, a0y, a0z = a0
    vax, vay, vaz = va
    b0x, b0y, b0z = b0
    vbx, vby, vbz = vb
    wx = a0x - b0x
    wy = a0y - b0y
    wz = a0z - b0z
    a = vax * vax + vay * vay + vaz * vaz
    b = vax * vbx + vay * vby + vaz * vbz
    c = vbx * vbx + vby * vby + vbz * vbz
    d = vax * wx + vay * wy + vaz * wz
    e = vbx * wx + vby * wy + vbz * wz
    det = a * c - b * b
    parallel = det <= parallel_tol * (a * c)
    any_parallel = bool(parallel.any())
    if any_parallel:
        det = np.where(parallel, 1.0, det)
    t = (b * e - c * d) / det
    u = (a * e - b * d) / det
    behind_a = t < 0.0
    behind_b = u < 0.0
    status = (behind_a * np.uint8(_BH)) | (behind_b * np.uint8(_BP))
    if any_parallel:
        t[parallel] = -d[parallel] / a[parallel]
        u[parallel] = 0.0
        status[parallel] = _PAR
    if rays:
        edge = np.flatnonzero(parallel | behind_a | behind_b)
        if edge.size:
            wxe, wye, wze = wx[edge], wy[edge], wz[edge]
            t1 = np.maximum(0.0, -d[edge] / a[edge])
            ex = wxe + t1 * vax[edge]
            ey = wye + t1 * vay[edge]
            ez = wze + t1 * vaz[edge]
            u2 = np.maximum(0.0, e[edge] / c[edge])
            fx = wxe - u2 * vbx[edge]
            fy = wye - u2 * vby[edge]
            fz = wze - u2 * vbz[edge]
            use_b = fx * fx + fy * fy + fz * fz < ex * ex + ey * ey + ez * ez
            t[edge] = np.where(use_b, 0.0, t1)
            u[edge] = np.where(use_b, u2, 0.0)
    pa = (a0x + t * vax, a0y + t * vay, a0z + t * vaz)
    pb = (b0x + u * vbx, b0y + u * vby, b0z + u * vbz)
    dx = pb[0] - pa[0]
    dy = pb[1] - pa[1]
    dz = pb[2] - pa[2]
    dist = np.sqrt(dx * dx + dy * dy + dz * dz)
    return t, u, pa, pb, dist, status
