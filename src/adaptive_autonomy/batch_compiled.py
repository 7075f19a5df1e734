"""The optional compiled engine of :func:`~adaptive_autonomy.batch.infer_batch`
(extra ``[fast]``: numba): its per-sample kernels.

The streaming update of :class:`~adaptive_autonomy.inference.HeadHandInference`,
statement for statement and in the same order, compiled by numba: the per-sample
geometry (in parallel, here), the window (a loop over the samples: it carries state;
:mod:`~.batch_chunks`), then alpha and the rubber target (in parallel, here), and the
attention pass (:mod:`~.batch_chunks`). Each sample gets exactly the streaming form's
operations, so the numbers are the same bit for bit (``math.erf`` and ``math.atan`` are
the same libm functions in both). Only imported when numba is installed and the engine
is asked for.

The kernels repeat the scalar helpers (unit quaternion, forward axis, closest points)
rather than call ``quaternion.py`` and ``geometry.py``: numba compiles only its own
jitted functions in nopython mode, and a call out to Python would cost more than the
arithmetic of a sample.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
_BAD_TIME, _BAD_HEAD, _BAD_PROXY = 32, 8, 16
_PAR, _BH, _BP = 1, 2, 4
_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@numba.njit(inline="always", **_JIT)
def _unit(w, x, y, z):
    n2 = w * w + x * x + y * y + z * z
    if not (1e-100 < n2 < 1e100):
        if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return False, 1.0, 0.0, 0.0, 0.0
        m = max(abs(w), abs(x), abs(y), abs(z))
        if m == 0.0:
            return False, 1.0, 0.0, 0.0, 0.0
        w, x, y, z = w / m, x / m, y / m, z / m
        n2 = w * w + x * x + y * y + z * z
    n = math.sqrt(n2)
    return True, w / n, x / n, y / n, z / n


@numba.njit(inline="always", **_JIT)
def _forward(w, x, y, z, ax, ay, az):
    if ax == 1.0 and ay == 0.0 and az == 0.0:
        return 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)
    c00, c01, c02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)
    c10, c11, c12 = 2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w)
    c20, c21, c22 = 2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)
    return (
        ax * c00 + ay * c10 + az * c20,
        ax * c01 + ay * c11 + az * c21,
        ax * c02 + ay * c12 + az * c22,
    )


@numba.njit(parallel=True, **_JIT)
def lines_kernel(hp, hq, pp, pq, rays, axis, tol, lim, flags, point, quat, dist, geo, along):
    """Per sample: validity (flags), inferred point, unit proxy quaternion, line distance
    and geometry flags, as ``closest_scalar``; ``along``: how far along the proxy's
    forward the closest point lies (its u)."""
    ax, ay, az = axis[0], axis[1], axis[2]
    for i in numba.prange(hp.shape[0]):
        hx, hy, hz = hp[i, 0], hp[i, 1], hp[i, 2]
        px, py, pz = pp[i, 0], pp[i, 1], pp[i, 2]
        bad = 0
        okh = False
        hw_ = hx_ = hy_ = hz_ = 0.0
        if abs(hx) <= lim and abs(hy) <= lim and abs(hz) <= lim:
            okh, hw_, hx_, hy_, hz_ = _unit(hq[i, 0], hq[i, 1], hq[i, 2], hq[i, 3])
        if not okh:
            bad |= _BAD_HEAD
        okp = False
        pw_ = px_ = py_ = pz_ = 0.0
        if abs(px) <= lim and abs(py) <= lim and abs(pz) <= lim:
            okp, pw_, px_, py_, pz_ = _unit(pq[i, 0], pq[i, 1], pq[i, 2], pq[i, 3])
        if not okp:
            bad |= _BAD_PROXY
        flags[i] = bad
        if bad:
            continue
        vax, vay, vaz = _forward(hw_, hx_, hy_, hz_, ax, ay, az)
        vbx, vby, vbz = _forward(pw_, px_, py_, pz_, ax, ay, az)
        wx = hx - px
        wy = hy - py
        wz = hz - pz
        a = vax * vax + vay * vay + vaz * vaz
        b = vax * vbx + vay * vby + vaz * vbz
        c = vbx * vbx + vby * vby + vbz * vbz
        d = vax * wx + vay * wy + vaz * wz
        e = vbx * wx + vby * wy + vbz * wz
        det = a * c - b * b
        g = 0
        if det <= tol * (a * c):
            g = _PAR
            tt = -d / a
            uu = 0.0
            edge = rays
        else:
            tt = (b * e - c * d) / det
            uu = (a * e - b * d) / det
            if tt < 0.0:
                g |= _BH
            if uu < 0.0:
                g |= _BP
            edge = rays and (tt < 0.0 or uu < 0.0)
        if edge:
            t1 = max(0.0, -d / a)
            ex_ = wx + t1 * vax
            ey_ = wy + t1 * vay
            ez_ = wz + t1 * vaz
            u2 = max(0.0, e / c)
            fx = wx - u2 * vbx
            fy = wy - u2 * vby
            fz = wz - u2 * vbz
            if fx * fx + fy * fy + fz * fz < ex_ * ex_ + ey_ * ey_ + ez_ * ez_:
                tt, uu = 0.0, u2
            else:
                tt, uu = t1, 0.0
        pax, pay, paz = hx + tt * vax, hy + tt * vay, hz + tt * vaz
        pbx, pby, pbz = px + uu * vbx, py + uu * vby, pz + uu * vbz
        dx = pbx - pax
        dy = pby - pay
        dz = pbz - paz
        dist[i] = math.sqrt(dx * dx + dy * dy + dz * dz)
        geo[i] = g
        along[i] = uu
        point[i, 0] = 0.5 * (pax + pbx)
        point[i, 1] = 0.5 * (pay + pby)
        point[i, 2] = 0.5 * (paz + pbz)
        quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = pw_, px_, py_, pz_


@numba.njit(**_JIT)
def _largest_window(ts, good, window_s):
    """An upper bound on any window's count: the most samples with good timestamps in
    one window (the accepted ones are a subset of them; the good ones increase)."""
    n = ts.shape[0]
    most = 0
    inside = 0  # good samples in (t - window_s, t]
    trail = 0
    for i in range(n):
        if not good[i]:
            continue
        t = ts[i]
        inside += 1
        edge = t - window_s
        while inside > 1:  # drop the oldest good samples at or before the edge
            if good[trail]:
                if ts[trail] > edge:
                    break
                inside -= 1
            trail += 1
        most = max(most, inside)
    return most


@numba.njit(parallel=True, **_JIT)
def finish_kernel(pp, d0, s0, flags, target, dist, sigma, alpha, rubber):
    """Per accepted sample: alpha and the rubber target."""
    for i in numba.prange(pp.shape[0]):
        if flags[i]:
            continue
        di, si = dist[i], sigma[i]
        a_d = math.erf(d0 / di) if di > 0.0 else 1.0
        a_s = math.erf(s0 / si) if si > 0.0 else 1.0
        alpha[i] = a_d * a_s
        px, py, pz = pp[i, 0], pp[i, 1], pp[i, 2]
        rx = target[i, 0] - px
        ry = target[i, 1] - py
        rz = target[i, 2] - pz
        d_i = math.sqrt(rx * rx + ry * ry + rz * rz)
        gain = math.atan(d_i) / math.pi / d_i if d_i > 0.0 else 0.0
        rubber[i, 0] = px + gain * rx
        rubber[i, 1] = py + gain * ry
        rubber[i, 2] = pz + gain * rz
