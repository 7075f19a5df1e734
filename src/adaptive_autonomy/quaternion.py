"""Quaternion maths on arrays. Quaternions are (w, x, y, z) everywhere in this package.

Every function takes shape ``(4,)`` or ``(N, 4)`` (vectors ``(3,)`` or ``(N, 3)``) and
returns the matching shape. ROS and three.js order (x, y, z, w) is converted only by
:func:`xyzw_to_wxyz` and :func:`wxyz_to_xyzw`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .errors import InputShapeError

FloatArray = npt.NDArray[np.float64]

#: Named forward axes. The thesis (and ROS) use +x; see docs/conventions.md for others.
AXES: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}


def _as_quat(q: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape[-1:] != (4,) or arr.ndim > 2:
        raise InputShapeError(f"quaternion must have shape (4,) or (N, 4), got {arr.shape}")
    return arr


def parse_axis(axis: str | npt.ArrayLike) -> tuple[float, float, float]:
    """Turn an axis name ("+x", "-z", ...) or a 3-vector into a unit 3-tuple.

    Raises:
        ConfigError: for an unknown name or a zero or non-finite vector.
    """
    from .errors import ConfigError

    if isinstance(axis, str):
        try:
            return AXES[axis.strip().lower()]
        except KeyError:
            raise ConfigError(
                f"unknown axis {axis!r}; available axis names: {sorted(AXES)}"
            ) from None
    vec = np.asarray(axis, dtype=np.float64)
    if vec.shape != (3,):
        raise ConfigError(f"an axis vector must have shape (3,), got {vec.shape}")
    norm = float(np.linalg.norm(vec))
    if not np.isfinite(norm) or norm == 0.0:
        raise ConfigError(f"an axis vector must be finite and non-zero, got {vec.tolist()}")
    return (float(vec[0] / norm), float(vec[1] / norm), float(vec[2] / norm))


def xyzw_to_wxyz(q: npt.ArrayLike) -> FloatArray:
    """Reorder (x, y, z, w) to (w, x, y, z). Shape (4,) or (N, 4)."""
    arr = _as_quat(q)
    return np.concatenate([arr[..., 3:], arr[..., :3]], axis=-1)


def wxyz_to_xyzw(q: npt.ArrayLike) -> FloatArray:
    """Reorder (w, x, y, z) to (x, y, z, w). Shape (4,) or (N, 4)."""
    arr = _as_quat(q)
    return np.concatenate([arr[..., 1:], arr[..., :1]], axis=-1)


def quat_norm(q: npt.ArrayLike) -> FloatArray:
    """Euclidean norm, shape () or (N,). Summed in a fixed order (w, x, y, z)."""
    arr = _as_quat(q)
    w, x, y, z = arr[..., 0], arr[..., 1], arr[..., 2], arr[..., 3]
    return np.asarray(np.sqrt(w * w + x * x + y * y + z * z))


def quat_normalize(q: npt.ArrayLike) -> FloatArray:
    """Unit quaternion(s). A zero or non-finite quaternion gives NaN: check first."""
    arr = _as_quat(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        return arr / quat_norm(arr)[..., None]


Quat = tuple[float, float, float, float]
"""One quaternion ``(w, x, y, z)`` in plain floats."""


def quat_multiply_floats(q1: Sequence[float], q2: Sequence[float]) -> Quat:
    """:func:`quat_multiply` of one pair in plain floats (the same arithmetic)."""
    w1, x1, y1, z1 = q1
    w2, x2, y2, z2 = q2
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def quat_from_axis_angle_floats(x: float, y: float, z: float, angle: float) -> Quat:
    """:func:`quat_from_axis_angle` of one rotation in plain floats (the same
    arithmetic)."""
    n = math.sqrt(x * x + y * y + z * z)
    half = 0.5 * angle
    s = math.sin(half)
    return (math.cos(half), s * (x / n), s * (y / n), s * (z / n))


def quat_multiply(q1: npt.ArrayLike, q2: npt.ArrayLike) -> FloatArray:
    """Hamilton product q1 * q2 (apply q2, then q1)."""
    if _single(q1, 4) and _single(q2, 4):  # one pair: plain floats (the same arithmetic)
        a = np.asarray(q1, dtype=np.float64).tolist()
        b = np.asarray(q2, dtype=np.float64).tolist()
        return np.array(quat_multiply_floats(a, b))
    a, b = np.broadcast_arrays(_as_quat(q1), _as_quat(q2))
    w1, x1, y1, z1 = (a[..., i] for i in range(4))
    w2, x2, y2, z2 = (b[..., i] for i in range(4))
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_from_axis_angle(axis: npt.ArrayLike, angle: npt.ArrayLike) -> FloatArray:
    """Rotation by ``angle`` [rad] about ``axis`` (shape (3,) or (N, 3), need not be unit)."""
    if _single(axis, 3) and isinstance(angle, (float, int)):  # one rotation, in floats
        x, y, z = np.asarray(axis, dtype=np.float64).tolist()
        return np.array(quat_from_axis_angle_floats(x, y, z, float(angle)))
    ax = np.asarray(axis, dtype=np.float64)
    ang = np.asarray(angle, dtype=np.float64)
    ax = ax / np.linalg.norm(ax, axis=-1, keepdims=True)
    half = 0.5 * ang[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * ax], axis=-1)


def quat_to_matrix(q: npt.ArrayLike) -> FloatArray:
    """Rotation matrix of unit quaternion(s). Shape (3, 3) or (N, 3, 3)."""
    arr = _as_quat(q)
    w, x, y, z = (arr[..., i] for i in range(4))
    m = np.empty((*arr.shape[:-1], 3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """Rotate vector(s) ``v`` by unit quaternion(s) ``q``."""
    return np.einsum("...ij,...j->...i", quat_to_matrix(q), np.asarray(v, dtype=np.float64))


def matrix_to_quat(m: npt.ArrayLike) -> FloatArray:
    """Unit quaternion(s) (w, x, y, z) with w >= 0 of rotation matrices, (3, 3) or
    (N, 3, 3). Shepperd's method: the largest of the four candidates is divided by, so
    every case is well conditioned."""
    mat = np.asarray(m, dtype=np.float64)
    single = mat.ndim == 2
    if single and mat.shape == (3, 3):
        return _matrix_to_quat_one(*mat.ravel().tolist())
    mat = mat.reshape(-1, 3, 3)
    m00, m11, m22 = mat[:, 0, 0], mat[:, 1, 1], mat[:, 2, 2]
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], 1
    )
    k = np.argmax(cand, axis=1)
    r = 0.5 * np.sqrt(np.maximum(cand[np.arange(len(k)), k], 0.0))
    s = 0.25 / r
    q = np.empty((mat.shape[0], 4))
    d21, d02, d10 = (
        mat[:, 2, 1] - mat[:, 1, 2],
        mat[:, 0, 2] - mat[:, 2, 0],
        mat[:, 1, 0] - mat[:, 0, 1],
    )
    s21, s02, s10 = (
        mat[:, 2, 1] + mat[:, 1, 2],
        mat[:, 0, 2] + mat[:, 2, 0],
        mat[:, 1, 0] + mat[:, 0, 1],
    )
    rows = [
        np.stack([r, d21 * s, d02 * s, d10 * s], 1),
        np.stack([d21 * s, r, s10 * s, s02 * s], 1),
        np.stack([d02 * s, s10 * s, r, s21 * s], 1),
        np.stack([d10 * s, s02 * s, s21 * s, r], 1),
    ]
    for i in range(4):
        q[k == i] = rows[i][k == i]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q[0] if single else q


def _single(v: npt.ArrayLike, n: int) -> bool:
    """True for one vector of ``n`` numbers (a tuple, a list or a 1-d array)."""
    if isinstance(v, np.ndarray):
        return v.shape == (n,)
    return isinstance(v, (tuple, list)) and len(v) == n and not isinstance(v[0], (list, tuple))


def _matrix_to_quat_one(
    m00: float, m01: float, m02: float, m10: float, m11: float, m12: float,
    m20: float, m21: float, m22: float,
) -> FloatArray:  # fmt: skip
    """:func:`matrix_to_quat` of one matrix in plain floats (the same arithmetic)."""
    return np.array(_matrix_to_quat_floats(m00, m01, m02, m10, m11, m12, m20, m21, m22))


def _matrix_to_quat_floats(
    m00: float, m01: float, m02: float, m10: float, m11: float, m12: float,
    m20: float, m21: float, m22: float,
) -> Quat:  # fmt: skip
    cand = (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22)
    k = max(range(4), key=cand.__getitem__)  # the first largest, as argmax
    r = 0.5 * math.sqrt(max(cand[k], 0.0))
    s = 0.25 / r
    d21, d02, d10 = m21 - m12, m02 - m20, m10 - m01
    if k == 0:
        q = (r, d21 * s, d02 * s, d10 * s)
    elif k == 1:
        q = (d21 * s, r, (m10 + m01) * s, (m02 + m20) * s)
    elif k == 2:
        q = (d02 * s, (m10 + m01) * s, r, (m21 + m12) * s)
    else:
        q = (d10 * s, (m02 + m20) * s, (m21 + m12) * s, r)
    sign = -1.0 if q[0] < 0 else 1.0
    return (q[0] * sign, q[1] * sign, q[2] * sign, q[3] * sign)


def _look_rotation_one(direction: npt.ArrayLike, up: npt.ArrayLike) -> FloatArray:
    """:func:`look_rotation` of one direction in plain floats (the same arithmetic)."""
    dx, dy, dz = np.asarray(direction, dtype=np.float64).tolist()
    return np.array(look_rotation_floats(dx, dy, dz, *np.asarray(up, dtype=np.float64).tolist()))


def look_rotation_floats(
    dx: float, dy: float, dz: float, ux: float = 0.0, uy: float = 0.0, uz: float = 1.0
) -> Quat:
    """:func:`look_rotation` of one direction in plain floats.

    Raises:
        InputShapeError: if the direction is zero or not finite.
    """
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n == 0 or not math.isfinite(n):
        raise InputShapeError("look_rotation needs a finite, non-zero direction")
    x0, x1, x2 = dx / n, dy / n, dz / n
    y0, y1, y2 = uy * x2 - uz * x1, uz * x0 - ux * x2, ux * x1 - uy * x0
    if math.sqrt(y0 * y0 + y1 * y1 + y2 * y2) < 1e-9:  # along `up`: any perpendicular
        y0, y1, y2 = 1.0 * x2 - 0.0 * x1, 0.0 * x0 - 0.0 * x2, 0.0 * x1 - 1.0 * x0
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    return _matrix_to_quat_floats(x0, y0, z0, x1, y1, z1, x2, y2, z2)


def look_rotation(direction: npt.ArrayLike, up: npt.ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """The unit quaternion whose +x axis points along ``direction`` and whose z axis is
    as close to ``up`` as possible. Shape (3,) -> (4,), or (N, 3) -> (N, 4).

    Raises:
        InputShapeError: if ``direction`` is zero or not finite.
    """
    if _single(direction, 3) and _single(up, 3):
        return _look_rotation_one(direction, up)
    d = np.asarray(direction, dtype=np.float64)
    single = d.ndim == 1
    d = np.atleast_2d(d)
    n = np.sqrt(np.sum(d * d, axis=1, keepdims=True))
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise InputShapeError("look_rotation needs a finite, non-zero direction")
    x = d / n
    upv = np.broadcast_to(np.asarray(up, dtype=np.float64), x.shape)
    y = np.cross(upv, x)
    ny = np.sqrt(np.sum(y * y, axis=1, keepdims=True))
    # Looking straight along `up`: any perpendicular will do.
    alt = np.cross(np.array([0.0, 1.0, 0.0]), x)
    y = np.where(ny < 1e-9, alt, y)
    y = y / np.sqrt(np.sum(y * y, axis=1, keepdims=True))
    z = np.cross(x, y)
    out = matrix_to_quat(np.stack([x, y, z], axis=2))
    return out[0] if single else out


def same_rotation(q1: npt.ArrayLike, q2: npt.ArrayLike, atol: float = 1e-9) -> bool:
    """True when two unit quaternions give the same rotation (q and -q are the same)."""
    a = quat_normalize(q1)
    b = quat_normalize(q2)
    dot = np.abs(np.sum(a * b, axis=-1))
    return bool(np.all(np.abs(1.0 - dot) <= atol))


def unit_quaternion(
    w: float, x: float, y: float, z: float
) -> tuple[float, float, float, float] | None:
    """Normalise (w, x, y, z); None if it is zero or not finite.

    Very large or very small quaternions are rescaled first so that the squares neither
    overflow nor underflow.
    """
    n2 = w * w + x * x + y * y + z * z
    if not (1e-100 < n2 < 1e100):
        if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return None
        m = max(abs(w), abs(x), abs(y), abs(z))
        if m == 0.0:
            return None
        w, x, y, z = w / m, x / m, y / m, z / m
        n2 = w * w + x * x + y * y + z * z
    n = math.sqrt(n2)
    return (w / n, x / n, y / n, z / n)


def unit_quaternions(q: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Array form of :func:`unit_quaternion`.

    Args:
        q: Quaternions, shape (N, 4).

    Returns:
        The unit quaternions component-major, shape (4, N), and which rows were valid,
        shape (N,). Invalid rows hold (1, 0, 0, 0).
    """
    qt = np.array(q.T, order="C")  # a copy: rows are normalised in place below
    w, x, y, z = qt
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        n2 = w * w + x * x + y * y + z * z
        fast = (n2 > 1e-100) & (n2 < 1e100)
    valid = fast
    if not fast.all():
        # Rescale the rare huge or tiny ones by their largest component, as the scalar form.
        slow = np.flatnonzero(~fast)
        rows = qt[:, slow]
        with np.errstate(invalid="ignore"):
            m = np.max(np.abs(rows), axis=0)
            ok = np.all(np.isfinite(rows), axis=0) & (m > 0.0)
            rows = rows / np.where(ok, m, 1.0)
        rows[:, ~ok] = np.array([[1.0], [0.0], [0.0], [0.0]])
        qt[:, slow] = rows
        w, x, y, z = qt
        n2[slow] = (w * w + x * x + y * y + z * z)[slow]
        valid = fast.copy()
        valid[slow] = ok
    norm = np.sqrt(n2)
    for row in qt:
        row /= norm
    return qt, valid


def near_unit(wxyz: npt.ArrayLike, tolerance: float = 0.5) -> bool:
    """True if ``wxyz`` is four finite numbers whose norm is within ``tolerance`` of 1:
    what an input that claims to be a rotation must be before it is normalised."""
    q = np.asarray(wxyz, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        return False
    return abs(float(np.linalg.norm(q)) - 1.0) < tolerance
