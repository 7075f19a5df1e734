"""The arithmetic of one IK tick (:meth:`~.controller.IKController.step` after MuJoCo's
kinematics): damped least squares by a 6x6 Cholesky, the braking curve, the speed cap,
the acceleration limit and the joint ranges, in plain loops over six joints.

With numba (extra ``[fast]``) the function is compiled; without it the same statements
run in Python. Both give the same numbers (the same operations in the same order, no
fast-math), so a trial does not depend on whether numba is installed; compiled, a tick's
arithmetic takes a few microseconds instead of the ~60 it took as small numpy
operations.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

CLAMPED, SPEED_LIMITED, ACCEL_LIMITED, JOINT_LIMIT = 4, 8, 16, 32


def _task_error(
    target: FloatArray, limits: FloatArray, site_xpos: FloatArray, site_xmat: FloatArray,
    weight: float, err: FloatArray,
) -> int:  # fmt: skip
    """The weighted task error into ``err`` (6,): the target position, moved into the
    workspace box and within reach of the shoulder, less the site's; and the rotation
    vector (axis * angle, world frame, angle in [0, pi]) from the site's orientation to
    the target's, times ``weight``. ``target``: x, y, z, w, qx, qy, qz (unit);
    ``limits``: the box's lower and upper corners, the shoulder, the reach (10 values).
    Returns CLAMPED when the position was moved."""
    status = 0
    p = [0.0] * 3
    for i in range(3):
        v = min(max(target[i], limits[i]), limits[3 + i])
        p[i] = v
    rx, ry, rz = p[0] - limits[6], p[1] - limits[7], p[2] - limits[8]
    dist = math.sqrt(rx * rx + ry * ry + rz * rz)
    reach = limits[9]
    if dist > reach:
        k = reach / dist
        p[0], p[1], p[2] = limits[6] + rx * k, limits[7] + ry * k, limits[8] + rz * k
    for i in range(3):
        if p[i] != target[i]:
            status = CLAMPED
        err[i] = p[i] - site_xpos[i]
    m = site_xmat  # row-major 3x3, as MuJoCo's mju_mat2Quat reads it
    if m[0] + m[4] + m[8] > 0.0:
        c0 = 0.5 * math.sqrt(1.0 + m[0] + m[4] + m[8])
        c1 = 0.25 * (m[7] - m[5]) / c0
        c2 = 0.25 * (m[2] - m[6]) / c0
        c3 = 0.25 * (m[3] - m[1]) / c0
    elif m[0] > m[4] and m[0] > m[8]:
        c1 = 0.5 * math.sqrt(1.0 + m[0] - m[4] - m[8])
        c0 = 0.25 * (m[7] - m[5]) / c1
        c2 = 0.25 * (m[1] + m[3]) / c1
        c3 = 0.25 * (m[2] + m[6]) / c1
    elif m[4] > m[8]:
        c2 = 0.5 * math.sqrt(1.0 - m[0] + m[4] - m[8])
        c0 = 0.25 * (m[2] - m[6]) / c2
        c1 = 0.25 * (m[1] + m[3]) / c2
        c3 = 0.25 * (m[5] + m[7]) / c2
    else:
        c3 = 0.5 * math.sqrt(1.0 - m[0] - m[4] + m[8])
        c0 = 0.25 * (m[3] - m[1]) / c3
        c1 = 0.25 * (m[2] + m[6]) / c3
        c2 = 0.25 * (m[5] + m[7]) / c3
    cn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3)
    c0, c1, c2, c3 = c0 / cn, -c1 / cn, -c2 / cn, -c3 / cn  # the conjugate
    a0, a1, a2, a3 = target[3], target[4], target[5], target[6]
    e0 = a0 * c0 - a1 * c1 - a2 * c2 - a3 * c3
    e1 = a0 * c1 + a1 * c0 + a2 * c3 - a3 * c2
    e2 = a0 * c2 - a1 * c3 + a2 * c0 + a3 * c1
    e3 = a0 * c3 + a1 * c2 - a2 * c1 + a3 * c0
    if e0 < 0.0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    s = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
    if s > 0.0:
        angle = 2.0 * math.atan2(s, e0)
        if angle > math.pi:
            angle -= 2.0 * math.pi
        k = angle / s * weight
        err[3], err[4], err[5] = e1 * k, e2 * k, e3 * k
    else:
        err[3] = err[4] = err[5] = 0.0
    return status


def _solve(
    jac: FloatArray,
    err: FloatArray,
    q_ref: FloatArray,
    qd_cmd: FloatArray,
    vmax: FloatArray,
    accel: FloatArray,
    accel2: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    lam2: float,
    gain: float,
    speed: float,
    dt: float,
    work: FloatArray,
) -> int:
    """The joint step: writes the new joint references into ``q_ref`` and speeds into
    ``qd_cmd`` (both shape (6,)); returns the status flags it set. ``jac`` (6, 6) is the
    site Jacobian of the arm's joints, ``err`` (6,) the weighted task error; ``work`` is
    scratch of shape (6, 6) or more."""
    n = 6
    a = work
    # A = J J^T + lambda^2 I
    for i in range(n):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += jac[i, k] * jac[j, k]
            if i == j:
                s += lam2
            a[i, j] = s
    # Cholesky, lower triangle in place: A = L L^T.
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        d = math.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    # Solve L y = err, L^T x = y.
    y = [0.0] * 6
    for i in range(n):
        s = err[i]
        for k in range(i):
            s -= a[i, k] * y[k]
        y[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= a[k, i] * y[k]
        y[i] = s / a[i, i]
    status = 0
    # The joint step toward the target (to_go = J^T x), its speed, the braking curve.
    to_go = [0.0] * 6
    qd = [0.0] * 6
    brake = 0.0
    over_cap = 0.0
    for j in range(n):
        s = 0.0
        for k in range(n):
            s += jac[k, j] * y[k]
        to_go[j] = s
        v = gain * s
        qd[j] = v
        r = abs(v) / (math.sqrt(accel2[j] * abs(s)) + 1e-12)
        if r > brake:
            brake = r
        c = abs(v) / (vmax[j] * speed)
        if c > over_cap:
            over_cap = c
    if over_cap > 1.0 and over_cap >= brake:
        status |= SPEED_LIMITED
    over = brake if brake > over_cap else over_cap
    if over > 1.0:
        for j in range(n):
            qd[j] = qd[j] / over
    # The acceleration limit on the change; a lower cap applies at once.
    change = [0.0] * 6
    prev = [0.0] * 6
    over = 0.0
    for j in range(n):
        cap = vmax[j] * speed
        p = min(max(qd_cmd[j], -cap), cap)
        prev[j] = p
        c = qd[j] - p
        change[j] = c
        r = abs(c) / (accel[j] * dt)
        if r > over:
            over = r
    if over > 1.0:
        status |= ACCEL_LIMITED
        for j in range(n):
            change[j] = change[j] / over
    limited = False
    for j in range(n):
        cap = vmax[j] * speed
        v = min(max(prev[j] + change[j], -cap), cap)
        q_new = q_ref[j] + v * dt
        q_lim = min(max(q_new, lo[j]), hi[j])
        if q_lim != q_new:
            limited = True
            v = (q_lim - q_ref[j]) / dt
        q_ref[j] = q_lim
        qd_cmd[j] = v
    if limited:
        status |= JOINT_LIMIT
    return status


#: The layout of :func:`tick`'s ``params`` (:func:`pack_params`).
_VMAX, _ACCEL, _ACCEL2, _LO, _HI, _LIMITS, _DOFS = 0, 6, 12, 18, 24, 30, 40
_LAM2, _GAIN, _WEIGHT, N_PARAMS = 46, 47, 48, 49
#: The rows of :func:`tick`'s ``work``: A (0-5), the error (6), the Jacobian (7-12), the
#: speed fraction (13, column 0).
WORK_ROWS = 14


def pack_params(
    vmax: FloatArray, accel: FloatArray, lo: FloatArray, hi: FloatArray, limits: FloatArray,
    dofs: npt.NDArray[np.int64], lam2: float, gain: float, weight: float,
) -> FloatArray:  # fmt: skip
    """The controller's constants as :func:`tick` reads them."""
    out = np.zeros(N_PARAMS)
    out[_VMAX : _VMAX + 6] = vmax
    out[_ACCEL : _ACCEL + 6] = accel
    out[_ACCEL2 : _ACCEL2 + 6] = 2.0 * np.asarray(accel) * 0.81  # a 10 % braking margin
    out[_LO : _LO + 6] = lo
    out[_HI : _HI + 6] = hi
    out[_LIMITS : _LIMITS + 10] = limits
    out[_DOFS : _DOFS + 6] = dofs
    out[_LAM2], out[_GAIN], out[_WEIGHT] = lam2, gain, weight
    return out


def _tick(
    target: FloatArray, params: FloatArray, site_xpos: FloatArray, site_xmat: FloatArray,
    jacp: FloatArray, jacr: FloatArray, q_ref: FloatArray, qd_cmd: FloatArray,
    work: FloatArray, speed: float, dt: float,
) -> int:  # fmt: skip
    """A whole tick after MuJoCo's kinematics: the task error, the arm's columns of the
    site Jacobian (``jacp``, ``jacr``: (3, nv)), the joint step; the largest joint speed
    over its cap at full speed into ``work[13, 0]``. Returns the status flags."""
    err = work[6]
    status = _task_error(
        target, params[_LIMITS : _LIMITS + 10], site_xpos, site_xmat, params[_WEIGHT], err
    )
    jac = work[7:13]
    for j in range(6):
        d = int(params[_DOFS + j])
        for i in range(3):
            jac[i, j] = jacp[i, d]
            jac[3 + i, j] = jacr[i, d]
    vmax = params[_VMAX : _VMAX + 6]
    status |= solve(
        jac, err, q_ref, qd_cmd, vmax, params[_ACCEL : _ACCEL + 6],
        params[_ACCEL2 : _ACCEL2 + 6], params[_LO : _LO + 6], params[_HI : _HI + 6],
        params[_LAM2], params[_GAIN], speed, dt, work,
    )  # fmt: skip
    top = 0.0
    for j in range(6):
        r = abs(qd_cmd[j]) / vmax[j]
        if r > top:
            top = r
    work[13, 0] = top
    return status


solve: Callable[..., int]
tick: Callable[..., int]
try:
    import numba

    _jit = numba.njit(cache=True, error_model="numpy", nogil=True)
    solve = _jit(_solve)
    _task_error = _jit(_task_error)
    tick = _jit(_tick)
    COMPILED = True
except ModuleNotFoundError:  # pragma: no cover - without the [fast] extra
    solve = _solve
    tick = _tick
    COMPILED = False
