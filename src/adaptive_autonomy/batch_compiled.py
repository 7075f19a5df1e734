"""The optional compiled engine of :func:`~adaptive_autonomy.batch.infer_batch`
(extra ``[fast]``: numba).

The streaming update of :class:`~adaptive_autonomy.inference.HeadHandInference`,
statement for statement and in the same order, compiled by numba and split in three:
the per-sample geometry (in parallel), the window (a loop over the samples: it carries
state), then alpha and the rubber target (in parallel). Each sample gets exactly the
streaming form's operations, so the numbers are the same bit for bit (``math.erf`` and
``math.atan`` are the same libm functions in both). Only imported when numba is installed
and the engine is asked for.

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

from .batch import BatchEstimate
from .config import WINDOW_BLOCK, InferenceConfig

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
def lines_kernel(hp, hq, pp, pq, rays, axis, tol, lim, flags, point, quat, dist, geo):
    """Per sample: validity (flags), inferred point, unit proxy quaternion, line distance
    and geometry flags, as ``closest_scalar``."""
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


@numba.njit(**_JIT)
def window_kernel(ts, good, window_s, max_samples, flags, point, target, sigma, count, last):
    """The window, in sample order: time flags (``good``: the accepted stamps),
    block-local prefix sums, inferred target and sigma_n; for a rejected sample i,
    ``last[i]`` is the last accepted sample before it (-1 before the first). Returns
    whether any was rejected."""
    n = ts.shape[0]
    block = WINDOW_BLOCK
    # The window's entries in a ring buffer big enough for the largest window, a power
    # of two so that indices wrap by a mask, not a division.
    most = _largest_window(ts, good, window_s)
    if max_samples > 0:
        most = min(most, max_samples)
    cap = 1
    while cap <= most:
        cap *= 2
    mask = cap - 1
    acc_t = np.empty(cap)
    acc_block = np.empty(cap, dtype=np.int64)
    acc_ex = np.empty((cap, 6))
    nblocks = n // block + 2
    totals = np.zeros((nblocks, 6))
    gs = np.zeros((nblocks, 6))
    g_cur = np.zeros(6)
    inc = np.zeros(6)
    cur_block = 0
    block_count = 0
    first = 0
    k = 0
    prev = -1
    rejected = False
    for i in range(n):
        t = ts[i]
        if not good[i]:
            flags[i] |= _BAD_TIME
        if flags[i]:
            last[i] = prev
            rejected = True
            continue
        mx, my, mz = point[i, 0], point[i, 1], point[i, 2]
        if block_count == block:
            for j in range(6):
                totals[cur_block, j] = inc[j]
                gs[cur_block, j] = g_cur[j]
            for j in range(6):
                g_cur[j] = g_cur[j] + inc[j]
            cur_block += 1
            block_count = 0
        slot = k & mask
        if block_count == 0:
            for j in range(6):
                acc_ex[slot, j] = 0.0
            inc[0], inc[1], inc[2] = mx, my, mz
            inc[3], inc[4], inc[5] = mx * mx, my * my, mz * mz
        else:
            for j in range(6):
                acc_ex[slot, j] = inc[j]
            inc[0] = inc[0] + mx
            inc[1] = inc[1] + my
            inc[2] = inc[2] + mz
            inc[3] = inc[3] + mx * mx
            inc[4] = inc[4] + my * my
            inc[5] = inc[5] + mz * mz
        block_count += 1
        lo = t - window_s
        while first < k and acc_t[first & mask] <= lo:
            first += 1
        acc_t[slot] = t
        acc_block[slot] = cur_block
        k += 1
        if max_samples > 0:
            while k - first > max_samples:
                first += 1
        cnt = k - first
        fs = first & mask
        b_s = acc_block[fs]
        if b_s == cur_block:
            s0_ = inc[0] - acc_ex[fs, 0]
            s1_ = inc[1] - acc_ex[fs, 1]
            s2_ = inc[2] - acc_ex[fs, 2]
            s3_ = inc[3] - acc_ex[fs, 3]
            s4_ = inc[4] - acc_ex[fs, 4]
            s5_ = inc[5] - acc_ex[fs, 5]
        else:
            # g1: the totals before block b_s + 1 (the current block's when that is it).
            g1 = gs[b_s + 1] if b_s + 1 < cur_block else g_cur
            tot, ex = totals[b_s], acc_ex[fs]
            s0_ = ((tot[0] - ex[0]) + (g_cur[0] - g1[0])) + inc[0]
            s1_ = ((tot[1] - ex[1]) + (g_cur[1] - g1[1])) + inc[1]
            s2_ = ((tot[2] - ex[2]) + (g_cur[2] - g1[2])) + inc[2]
            s3_ = ((tot[3] - ex[3]) + (g_cur[3] - g1[3])) + inc[3]
            s4_ = ((tot[4] - ex[4]) + (g_cur[4] - g1[4])) + inc[4]
            s5_ = ((tot[5] - ex[5]) + (g_cur[5] - g1[5])) + inc[5]
        cx = s0_ / cnt
        cy = s1_ / cnt
        cz = s2_ / cnt
        vx = s3_ / cnt - cx * cx
        vy = s4_ / cnt - cy * cy
        vz = s5_ / cnt - cz * cz
        sigma[i] = (
            (math.sqrt(vx) if vx > 0.0 else 0.0)
            + (math.sqrt(vy) if vy > 0.0 else 0.0)
            + (math.sqrt(vz) if vz > 0.0 else 0.0)
        ) / 3.0
        target[i, 0], target[i, 1], target[i, 2] = cx, cy, cz
        count[i] = cnt
        prev = i
    return rejected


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


@numba.njit(**_JIT)
def carry_kernel(
    ts, flags, last, point, target, rubber, quat, dist, sigma, alpha, geo, count, out_t
):
    """Rejected samples: the last accepted sample's values (zeros and the identity
    orientation before the first), alpha 0, the rejection flags as status."""
    for i in range(ts.shape[0]):
        if not flags[i]:
            continue
        j = last[i]
        t = ts[i]
        alpha[i] = 0.0
        geo[i] = flags[i]
        if j < 0:
            out_t[i] = t if math.isfinite(t) else 0.0
            for q in range(3):
                point[i, q] = 0.0
                target[i, q] = 0.0
                rubber[i, q] = 0.0
            quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = 1.0, 0.0, 0.0, 0.0
            dist[i] = 0.0
            sigma[i] = 0.0
            count[i] = 0
        else:
            out_t[i] = t if math.isfinite(t) else ts[j]
            for q in range(3):
                point[i, q] = point[j, q]
                target[i, q] = target[j, q]
                rubber[i, q] = rubber[j, q]
            for q in range(4):
                quat[i, q] = quat[j, q]
            dist[i] = dist[j]
            sigma[i] = sigma[j]
            count[i] = count[j]


def infer_compiled(
    cfg: InferenceConfig,
    ts: FloatArray,
    hp: FloatArray,
    hq: FloatArray,
    pp: FloatArray,
    pq: FloatArray,
    good: npt.NDArray[np.bool_],
) -> BatchEstimate:
    n = ts.shape[0]
    hp, hq = np.ascontiguousarray(hp), np.ascontiguousarray(hq)
    pp, pq = np.ascontiguousarray(pp), np.ascontiguousarray(pq)
    point, target, rubber = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    quat = np.empty((n, 4))
    dist, sigma, alpha = np.empty(n), np.empty(n), np.empty(n)
    flags = np.empty(n, dtype=np.uint8)
    geo = np.empty(n, dtype=np.uint8)
    count = np.empty(n, dtype=np.int64)
    last = np.empty(n, dtype=np.int64)  # written for rejected samples only
    axis = np.asarray(cfg.axis, dtype=np.float64)
    lines_kernel(
        hp,
        hq,
        pp,
        pq,
        cfg.rays,
        axis,
        cfg.parallel_tol,
        cfg.max_abs_position,
        flags,
        point,
        quat,
        dist,
        geo,
    )
    max_samples = cfg.max_samples if cfg.max_samples is not None else -1
    rejected = window_kernel(
        ts, np.ascontiguousarray(good), cfg.window_s, max_samples, flags, point, target, sigma,
        count, last,
    )  # fmt: skip
    finish_kernel(
        pp, cfg.distance_scale, cfg.sigma_scale, flags, target, dist, sigma, alpha, rubber
    )
    out_t = ts.copy()
    if rejected:
        carry_kernel(
            ts, flags, last, point, target, rubber, quat, dist, sigma, alpha, geo, count, out_t
        )
    return BatchEstimate(out_t, point, dist, target, sigma, alpha, rubber, quat, geo, count)


@numba.njit(**_JIT)
def attention_kernel(
    thesis, gaze, cone, softness, lead_s, release_s, hold_s, trust_alpha, still_mps, low,
    ax, ay, az, ts, hp, hq, pp, tg, al, accepted, out_alpha, out_rubber,
):  # fmt: skip
    """The attention pass (``attention.filter_batch``) compiled: the same scalar steps in
    the same order, its deques as sliding windows over arrays."""
    n = ts.shape[0]
    rec_t, rec_th = np.empty(n), np.empty(n)
    kept_t, kept_g = np.empty(n), np.empty((n, 3))
    pr_t, pr_p = np.empty(n), np.empty((n, 3))
    rh = rt = kh = kt = ph = pt = 0
    prev_t = -np.inf
    state = np.nan
    high_since = -np.inf
    has_trusted = False
    trx = try_ = trz = 0.0
    has_last = False
    lx = ly = lz = 0.0
    for i in range(n):
        if not accepted[i]:
            if has_last:
                out_rubber[i, 0], out_rubber[i, 1], out_rubber[i, 2] = lx, ly, lz
            continue
        _, w, x, y, z = _unit(hq[i, 0], hq[i, 1], hq[i, 2], hq[i, 3])
        vx, vy, vz = _forward(w, x, y, z, ax, ay, az)
        hx, hy, hz = hp[i, 0], hp[i, 1], hp[i, 2]
        px, py, pz = pp[i, 0], pp[i, 1], pp[i, 2]
        ux, uy, uz = px - hx, py - hy, pz - hz
        cx = vy * uz - vz * uy
        cy = vz * ux - vx * uz
        cz = vx * uy - vy * ux
        theta = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), vx * ux + vy * uy + vz * uz)
        t = ts[i]
        dt = t - prev_t
        raw = al[i] if thesis else 1.0
        if gaze:
            while rh < rt and rec_t[rh] < t - lead_s:
                rh += 1
            grown = theta - rec_th[rh] if rh < rt else 0.0
            rec_t[rt], rec_th[rt] = t, theta
            rt += 1
            xx = ((theta + grown if grown > 0.0 else theta) - cone) / softness
            raw *= 0.0 if xx > 700.0 else 1.0 / (1.0 + math.exp(xx))
        prev_t = t
        alpha = raw
        if release_s > 0.0:
            prev = state
            if raw < low:
                high_since = np.inf
            elif high_since == np.inf or high_since == -np.inf:
                high_since = t
            if prev == prev and raw > prev:
                if t - high_since < hold_s:
                    alpha = prev
                else:
                    alpha = prev + (raw - prev) * (1.0 - math.exp(-dt / release_s))
        state = alpha
        gx, gy, gz = tg[i, 0], tg[i, 1], tg[i, 2]
        if still_mps > 0.0:
            pr_t[pt], pr_p[pt, 0], pr_p[pt, 1], pr_p[pt, 2] = t, px, py, pz
            pt += 1
            while pr_t[ph] < t - lead_s:
                ph += 1
            t0 = pr_t[ph]
            if t <= t0:
                wgt = 1.0
            else:
                dx, dy, dz = px - pr_p[ph, 0], py - pr_p[ph, 1], pz - pr_p[ph, 2]
                speed = math.sqrt(dx * dx + dy * dy + dz * dz) / (t - t0)
                wgt = min(1.0, speed / still_mps)
            if alpha >= trust_alpha:
                gx, gy, gz = px + wgt * (gx - px), py + wgt * (gy - py), pz + wgt * (gz - pz)
        if trust_alpha > 0.0:
            if alpha >= trust_alpha or not has_trusted:
                kept_t[kt], kept_g[kt, 0], kept_g[kt, 1], kept_g[kt, 2] = t, gx, gy, gz
                kt += 1
                while kept_t[kh] < t - lead_s:
                    kh += 1
                trx, try_, trz = kept_g[kh, 0], kept_g[kh, 1], kept_g[kh, 2]
                has_trusted = True
            gx, gy, gz = trx, try_, trz
        rx, ry, rz = gx - px, gy - py, gz - pz
        d_i = math.sqrt(rx * rx + ry * ry + rz * rz)
        k = math.atan(d_i) / math.pi / d_i if d_i > 0.0 else 0.0
        lx, ly, lz = px + k * rx, py + k * ry, pz + k * rz
        out_alpha[i] = alpha
        out_rubber[i, 0], out_rubber[i, 1], out_rubber[i, 2] = lx, ly, lz
        has_last = True


def filter_compiled(params, axis, t, head_pos, head_wxyz, proxy_pos, target, alpha, rubber,
                    accepted):  # fmt: skip
    """:func:`~adaptive_autonomy.attention.filter_batch`, compiled: (alpha, rubber)."""
    from .attention import LOW

    out_alpha = np.array(alpha, dtype=np.float64, copy=True)
    out_rubber = np.array(rubber, dtype=np.float64, copy=True)
    c = np.ascontiguousarray
    attention_kernel(
        params.thesis, params.gaze, params.cone, params.softness, params.lead_s,
        params.release_s, params.hold_s, params.trust_alpha, params.still_mps, LOW,
        float(axis[0]), float(axis[1]), float(axis[2]),
        c(t, dtype=np.float64), c(head_pos, dtype=np.float64), c(head_wxyz, dtype=np.float64),
        c(proxy_pos, dtype=np.float64), c(target, dtype=np.float64), c(alpha, dtype=np.float64),
        c(accepted, dtype=np.bool_), out_alpha, out_rubber,
    )  # fmt: skip
    return out_alpha, out_rubber
