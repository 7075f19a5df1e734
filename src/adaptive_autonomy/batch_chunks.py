"""The compiled engine's stateful part (extra ``[fast]``: numba): the window, the carry
of rejected samples and the attention pass, with their state (the window's ring and
block sums, the last accepted sample, the attention filter's scalars and lead windows)
held in arrays that one call leaves for the next. :func:`infer_stream` runs them over a
whole stream (:func:`~adaptive_autonomy.batch.infer_batch`'s compiled engine);
:func:`infer_chunks` runs them chunk by chunk, so that a long recording is inferred in
bounded memory with the numbers of one call over the whole of it, bit for bit (tested in
tests/test_batch_chunks.py).

For chunks, the stamps are judged over the whole ``t`` column first
(:func:`~.stamps.stamp_mask`: cheap, one column): that gives the accepted stamps, the
resyncs (where a new stream starts, with fresh state, as infer_batch splits there) and
the largest window.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numba
import numpy as np
import numpy.typing as npt

from .attention import (
    ADAPT_CONSTANTS,
    LOW,
    NOISE_CAP,
    NOISE_FLOOR,
    NOISE_TAU_S,
    SURFACE_FADE_M,
)
from .batch import BatchEstimate
from .batch_compiled import _JIT, _forward, _largest_window, _unit, finish_kernel, lines_kernel
from .capped import capped_mean
from .config import WINDOW_BLOCK, InferenceConfig
from .stamps import stamp_mask
from .status import REJECTED

FloatArray = npt.NDArray[np.float64]
_BAD_TIME = 32
# The window's integer state: the current block, the samples in it, the ring's first and
# next entry (as counters), the last accepted sample (a global index, -1: none yet).
_CUR, _COUNT, _FIRST, _K, _PREV = 0, 1, 2, 3, 4
# The last accepted sample's values (the carry of rejected samples): t, point, target,
# rubber, quat, dist, sigma, count.
_LAST_N = 1 + 3 + 3 + 3 + 4 + 3
_ADAPT = np.array(ADAPT_CONSTANTS, dtype=np.float64)
#: ``attention_chunk``'s gripper positions when there are none (never read).
_NO_GRIPPER = np.empty((0, 3))


@numba.njit(**_JIT)
def window_chunk(ts, good, base, window_s, max_samples, flags, point, target, sigma, count,
                 last, ring_t, ring_block, ring_ex, totals, gs, g_cur, inc, ist):  # fmt: skip
    """The window over one chunk (rows ``base ..`` of its stream), in sample order: time
    flags (``good``: the accepted stamps), block-local prefix sums, inferred target and
    sigma_n; for a rejected sample i, ``last[i]`` is the stream index of the last
    accepted sample before it (-1 before the first). Its state is in the arrays after
    ``last``. Returns whether any was rejected."""
    n = ts.shape[0]
    block = WINDOW_BLOCK
    mask = ring_t.shape[0] - 1
    cur_block, block_count, first, k, prev = (
        ist[_CUR],
        ist[_COUNT],
        ist[_FIRST],
        ist[_K],
        ist[_PREV],
    )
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
                ring_ex[slot, j] = 0.0
            inc[0], inc[1], inc[2] = mx, my, mz
            inc[3], inc[4], inc[5] = mx * mx, my * my, mz * mz
        else:
            for j in range(6):
                ring_ex[slot, j] = inc[j]
            inc[0] = inc[0] + mx
            inc[1] = inc[1] + my
            inc[2] = inc[2] + mz
            inc[3] = inc[3] + mx * mx
            inc[4] = inc[4] + my * my
            inc[5] = inc[5] + mz * mz
        block_count += 1
        lo = t - window_s
        while first < k and ring_t[first & mask] <= lo:
            first += 1
        ring_t[slot] = t
        ring_block[slot] = cur_block
        k += 1
        if max_samples > 0:
            while k - first > max_samples:
                first += 1
        cnt = k - first
        fs = first & mask
        b_s = ring_block[fs]
        if b_s == cur_block:
            s0_ = inc[0] - ring_ex[fs, 0]
            s1_ = inc[1] - ring_ex[fs, 1]
            s2_ = inc[2] - ring_ex[fs, 2]
            s3_ = inc[3] - ring_ex[fs, 3]
            s4_ = inc[4] - ring_ex[fs, 4]
            s5_ = inc[5] - ring_ex[fs, 5]
        else:
            g1 = gs[b_s + 1] if b_s + 1 < cur_block else g_cur
            tot, ex = totals[b_s], ring_ex[fs]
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
        prev = base + i
    ist[_CUR], ist[_COUNT], ist[_FIRST], ist[_K], ist[_PREV] = (
        cur_block,
        block_count,
        first,
        k,
        prev,
    )
    return rejected


@numba.njit(**_JIT)
def carry_chunk(ts, flags, last, base, point, target, rubber, quat, dist, sigma, alpha, geo,
                count, out_t, lastv, has_last):  # fmt: skip
    """Rejected samples: the last accepted sample's values (zeros and the identity
    orientation before the first), alpha 0, the rejection flags as status. One whose last
    accepted sample is in an earlier chunk takes its values from ``lastv``
    (``has_last[0]``: there is one)."""
    for i in range(ts.shape[0]):
        if not flags[i]:
            continue
        j = last[i]
        t = ts[i]
        alpha[i] = 0.0
        geo[i] = flags[i]
        if j < 0 or (j < base and not has_last[0]):
            out_t[i] = t if math.isfinite(t) else 0.0
            for q in range(3):
                point[i, q] = 0.0
                target[i, q] = 0.0
                rubber[i, q] = 0.0
            quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = 1.0, 0.0, 0.0, 0.0
            dist[i] = 0.0
            sigma[i] = 0.0
            count[i] = 0
        elif j >= base:
            jl = j - base
            out_t[i] = t if math.isfinite(t) else ts[jl]
            for q in range(3):
                point[i, q] = point[jl, q]
                target[i, q] = target[jl, q]
                rubber[i, q] = rubber[jl, q]
            for q in range(4):
                quat[i, q] = quat[jl, q]
            dist[i] = dist[jl]
            sigma[i] = sigma[jl]
            count[i] = count[jl]
        else:
            out_t[i] = t if math.isfinite(t) else lastv[0]
            for q in range(3):
                point[i, q] = lastv[1 + q]
                target[i, q] = lastv[4 + q]
                rubber[i, q] = lastv[7 + q]
            for q in range(4):
                quat[i, q] = lastv[10 + q]
            dist[i] = lastv[14]
            sigma[i] = lastv[15]
            count[i] = np.int64(lastv[16])


#: ``capped.capped_mean`` itself, compiled (n a float here): one rule for both forms.
_capped_mean = numba.njit(inline="always", **_JIT)(capped_mean)


@numba.njit(**_JIT)
def attention_chunk(
    thesis, gaze, cone, softness, lead_s, lead_gain, release_s, hold_s, trust_alpha,
    still_mps, low, ax, ay, az, ts, hp, hq, pp, tg, al, accepted, out_alpha, out_rubber, sc,
    rec, kept, pr, heads, ray_m, quat, along, lead_noise, noise_tau, noise_cap, noise_floor,
    agree_m, dd, surface, fade, ret, adapt, ac, wander, hw, grip, gp, lim, pull_ahead,
):  # fmt: skip
    """The attention pass (``attention.filter_batch``) over one chunk: the same scalar
    steps in the same order, its deques as windows over arrays. ``sc``: its scalars (prev_t, state,
    high_since, has_trusted, trusted xyz, has_last, last rubber xyz, the lead growth's
    mean square for ``lead_noise``); ``rec`` (t, theta, the gripper's angle, the smaller
    of the two), ``kept`` (t, g xyz) and ``pr`` (t, p xyz): its lead windows, the
    entries carried in first, then room for this chunk's; ``heads``: (head, tail) of each.
    ``ray_m`` > 0: the gaze angle is also taken to the proxy ray's closest point within
    ``ray_m`` of the proxy, from the unit proxy quaternions ``quat`` and ``along``
    (``lines_kernel``'s). ``agree_m`` > 0: the pull is also scaled by erf(agree_m / d),
    ``dd`` the lines' distances. ``surface`` > -inf: the pull toward a target below it
    fades linearly to nothing ``fade`` down. ``ret`` > 0: once the score has fallen
    below ``low``, it is 0 while the angle is more than ``ret`` past the least angle of
    the lead window then (``sc[12]``, NaN while on the work), until it is back within
    it after having been past it (``sc[13]``), or, if it never was, once the score is
    back at ``low`` and the angle no longer grows. ``adapt``: the lead follows the head's
    jitter (``attention.AttentionFilter._read_jitter`` and ``adapted_lead``, the
    constants ``ac`` = ``attention.ADAPT_CONSTANTS``), its running mean, count and the
    last two head directions in ``sc[14:23]``. ``wander`` (with ``adapt``): it also
    follows the head's wander (``AttentionFilter._read_wander`` and ``lead_noise_read``),
    whose running mean and count are ``sc[23:25]`` and whose window of (t, head xyz) is
    ``hw``, with its (head, tail) in ``heads[6:8]``. ``grip``: the gaze angle is also
    the smaller of it and the angle to the gripper's position ``gp`` (a row with a
    coordinate not within ``lim``, NaN too: not known; ``attention.gripper_angle``)."""
    n = ts.shape[0]
    rh, rt, kh, kt, ph, pt = heads[0], heads[1], heads[2], heads[3], heads[4], heads[5]
    wh, wt = heads[6], heads[7]
    prev_t, state, high_since = sc[0], sc[1], sc[2]
    has_trusted = sc[3] != 0.0
    trx, try_, trz = sc[4], sc[5], sc[6]
    has_last = sc[7] != 0.0
    lx, ly, lz = sc[8], sc[9], sc[10]
    noise2 = sc[11]
    away_from = sc[12]
    out = sc[13] != 0.0
    jitter, jitter_n = sc[14], sc[15]
    v1x, v1y, v1z, v2x, v2y, v2z, nv = sc[16], sc[17], sc[18], sc[19], sc[20], sc[21], sc[22]
    wv, wn = sc[23], sc[24]
    j_mean, a_k = ac[0], ac[3]  # (ac[1:3], the running means' cap: in _capped_mean)
    k_lo, k_hi, off_lo, off_hi = ac[4], ac[5], ac[6], ac[7]
    rayleigh, w_gain2 = ac[8], ac[9]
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
        if ray_m > 0.0:
            bx, by, bz = _forward(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], ax, ay, az)
            u = min(max(along[i], -ray_m), ray_m)
            ux, uy, uz = (px + u * bx) - hx, (py + u * by) - hy, (pz + u * bz) - hz
            cx = vy * uz - vz * uy
            cy = vz * ux - vx * uz
            cz = vx * uy - vy * ux
            th = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), vx * ux + vy * uy + vz * uz)
            theta = min(theta, th)
        g_theta = np.nan
        if grip:
            qx, qy, qz = gp[i, 0], gp[i, 1], gp[i, 2]
            if abs(qx) <= lim and abs(qy) <= lim and abs(qz) <= lim:
                ux, uy, uz = qx - hx, qy - hy, qz - hz
                cx = vy * uz - vz * uy
                cy = vz * ux - vx * uz
                cz = vx * uy - vy * ux
                g_theta = math.atan2(
                    math.sqrt(cx * cx + cy * cy + cz * cz), vx * ux + vy * uy + vz * uz
                )
        seen = g_theta if g_theta < theta else theta
        t = ts[i]
        dt = t - prev_t
        raw = al[i] if thesis else 1.0
        if gaze:
            while rh < rt and rec[rh, 0] < t - lead_s:
                rh += 1
            if rh < rt:
                grown = theta - rec[rh, 1]
                g_grown = g_theta - rec[rh, 2]
                moving = seen - rec[rh, 3]
            else:
                grown = g_grown = moving = 0.0
            rec[rt, 0], rec[rt, 1], rec[rt, 2], rec[rt, 3] = t, theta, g_theta, seen
            rt += 1
            kk, gain = lead_noise, lead_gain
            if lead_noise > 0.0 or adapt:
                decay = 1.0 - math.exp(-dt / noise_tau)
                if adapt:
                    if nv >= 2.0:
                        dx = (vx - 2.0 * v1x) + v2x
                        dy = (vy - 2.0 * v1y) + v2y
                        dz = (vz - 2.0 * v1z) + v2z
                        s2 = math.sqrt(dx * dx + dy * dy + dz * dz) / j_mean
                        jitter, jitter_n = _capped_mean(jitter, jitter_n, s2, decay)
                    v2x, v2y, v2z, v1x, v1y, v1z = v1x, v1y, v1z, vx, vy, vz
                    nv = nv + 1.0 if nv < 2.0 else 2.0
                    noise = jitter
                    if wander:
                        hw[wt, 0], hw[wt, 1], hw[wt, 2], hw[wt, 3] = t, vx, vy, vz
                        wt += 1
                        back = t - lead_s
                        while wt - wh > 1 and hw[wh + 1, 0] <= back:
                            wh += 1
                        tb = hw[wh, 0]
                        if tb <= back:
                            half = t - 0.5 * lead_s
                            ia = wh
                            for jj in range(wh + 1, wt):
                                if hw[jj, 0] > half:
                                    break
                                ia = jj
                            ta = hw[ia, 0]
                            if ta > tb and ta < t:
                                rr = (t - ta) / (ta - tb)
                                ax_, ay_, az_ = hw[ia, 1], hw[ia, 2], hw[ia, 3]
                                dx = (vx - ax_) - (ax_ - hw[wh, 1]) * rr
                                dy = (vy - ay_) - (ay_ - hw[wh, 2]) * rr
                                dz = (vz - az_) - (az_ - hw[wh, 3]) * rr
                                norm = math.sqrt(1.0 + (1.0 + rr) * (1.0 + rr) + rr * rr) * rayleigh
                                s3 = math.sqrt(dx * dx + dy * dy + dz * dz) / norm
                                wv, wn = _capped_mean(wv, wn, s3, decay)
                        extra = wv * wv - jitter * jitter
                        if extra > 0.0:
                            noise = math.sqrt(jitter * jitter + w_gain2 * extra)
                    if noise > k_lo:  # (below, the lead as set)
                        r = 1.0 if noise >= k_hi else (noise - k_lo) / (k_hi - k_lo)
                        ka = a_k * r
                        if ka > kk:
                            kk = ka
                        if noise > off_lo:
                            off = 1.0 if noise >= off_hi else (noise - off_lo) / (off_hi - off_lo)
                            gain = lead_gain * (1.0 - off)
                nu2 = noise2
                if kk > 0.0 and g_theta == g_theta:
                    g_grown -= kk * math.sqrt(nu2)
                if dt < np.inf:
                    floor2 = noise_floor * noise_floor
                    cap = noise_cap * noise_cap * nu2
                    sq = min(grown * grown, cap if cap > floor2 else floor2)
                    noise2 = nu2 + (sq - nu2) * decay
                if kk > 0.0:
                    grown = grown - kk * math.sqrt(nu2)
            ahead = theta + gain * grown if grown > 0.0 else theta
            if g_theta == g_theta:
                g_ahead = g_theta + gain * g_grown if g_grown > 0.0 else g_theta
                if g_ahead < ahead:
                    ahead = g_ahead
            xx = (ahead - cone) / softness
            score = 0.0 if xx > 700.0 else 1.0 / (1.0 + math.exp(xx))
            if ret > 0.0:
                if away_from == away_from:
                    if seen > away_from + ret:
                        out = True
                        score = 0.0
                    elif out or (score >= low and moving <= 0.0):
                        away_from = np.nan
                        out = False
                elif score < low:
                    away_from = rec[rh, 3]
                    for j in range(rh + 1, rt):
                        away_from = min(away_from, rec[j, 3])
            raw *= score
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
        mx = my = mz = 0.0  # the proxy's displacement over lead_s, for ``pull_ahead``
        if still_mps > 0.0 or agree_m > 0.0 or surface > -np.inf or pull_ahead:
            wgt = 1.0
            if still_mps > 0.0 or pull_ahead:
                pr[pt, 0], pr[pt, 1], pr[pt, 2], pr[pt, 3] = t, px, py, pz
                pt += 1
                while pr[ph, 0] < t - lead_s:
                    ph += 1
                t0 = pr[ph, 0]
                if t > t0:
                    dx, dy, dz = px - pr[ph, 1], py - pr[ph, 2], pz - pr[ph, 3]
                    mx, my, mz = dx, dy, dz
                    if still_mps > 0.0:
                        speed = math.sqrt(dx * dx + dy * dy + dz * dz) / (t - t0)
                        wgt = min(1.0, speed / still_mps)
            if agree_m > 0.0 and dd[i] > 0.0:
                wgt *= math.erf(agree_m / dd[i])
            if gz < surface:
                wgt *= max(0.0, 1.0 - (surface - gz) / fade)
            if alpha >= trust_alpha:
                ex, ey, ez = gx - px, gy - py, gz - pz
                gx, gy, gz = px + wgt * ex, py + wgt * ey, pz + wgt * ez
        if trust_alpha > 0.0:
            if alpha >= trust_alpha or not has_trusted:
                kept[kt, 0], kept[kt, 1], kept[kt, 2], kept[kt, 3] = t, gx, gy, gz
                kt += 1
                while kept[kh, 0] < t - lead_s:
                    kh += 1
                trx, try_, trz = kept[kh, 1], kept[kh, 2], kept[kh, 3]
                has_trusted = True
            gx, gy, gz = trx, try_, trz
        if pull_ahead and alpha >= trust_alpha:  # no pull back against the hand's motion
            ex, ey, ez = gx - px, gy - py, gz - pz
            dot = ex * mx + ey * my + ez * mz
            if dot < 0.0:
                r = dot / (mx * mx + my * my + mz * mz)
                gx, gy, gz = px + (ex - r * mx), py + (ey - r * my), pz + (ez - r * mz)
        rx, ry, rz = gx - px, gy - py, gz - pz
        d_i = math.sqrt(rx * rx + ry * ry + rz * rz)
        k = math.atan(d_i) / math.pi / d_i if d_i > 0.0 else 0.0
        lx, ly, lz = px + k * rx, py + k * ry, pz + k * rz
        out_alpha[i] = alpha
        out_rubber[i, 0], out_rubber[i, 1], out_rubber[i, 2] = lx, ly, lz
        has_last = True
    sc[0], sc[1], sc[2] = prev_t, state, high_since
    sc[3] = 1.0 if has_trusted else 0.0
    sc[4], sc[5], sc[6] = trx, try_, trz
    sc[7] = 1.0 if has_last else 0.0
    sc[8], sc[9], sc[10] = lx, ly, lz
    sc[11] = noise2
    sc[12] = away_from
    sc[13] = 1.0 if out else 0.0
    sc[14], sc[15] = jitter, jitter_n
    sc[16], sc[17], sc[18], sc[19], sc[20], sc[21], sc[22] = v1x, v1y, v1z, v2x, v2y, v2z, nv
    sc[23], sc[24] = wv, wn
    heads[0], heads[1], heads[2], heads[3], heads[4], heads[5] = rh, rt, kh, kt, ph, pt
    heads[6], heads[7] = wh, wt


class _Stream:
    """The state of one time base (a stream between resyncs)."""

    def __init__(self, cfg: InferenceConfig, ts: FloatArray, good: npt.NDArray[np.bool_]):
        most = int(_largest_window(ts, good, cfg.window_s))
        if cfg.max_samples is not None:
            most = min(most, cfg.max_samples)
        cap = 1
        while cap <= most:
            cap *= 2
        self.ring_t = np.empty(cap)
        self.ring_block = np.empty(cap, dtype=np.int64)
        self.ring_ex = np.empty((cap, 6))
        nblocks = ts.shape[0] // WINDOW_BLOCK + 2
        self.totals, self.gs = np.zeros((nblocks, 6)), np.zeros((nblocks, 6))
        self.g_cur, self.inc = np.zeros(6), np.zeros(6)
        self.ist = np.array([0, 0, 0, 0, -1], dtype=np.int64)
        self.lastv = np.zeros(_LAST_N)
        self.has_last = np.zeros(1, dtype=np.bool_)
        self.sc = np.array(
            [-np.inf, np.nan, -np.inf, 0, 0, 0, 0, 0, 0, 0, 0, NOISE_FLOOR**2, np.nan, 0]
            + [0.0] * 11,
            dtype=np.float64,
        )
        self.rec, self.kept, self.pr = np.empty((0, 4)), np.empty((0, 4)), np.empty((0, 4))
        self.hw = np.empty((0, 4))
        self.lead = np.zeros(8, dtype=np.int64)


def infer_chunks(
    config: InferenceConfig,
    t: npt.ArrayLike,
    chunks: Iterator[tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
    gripper_pos: npt.ArrayLike | None = None,
) -> Iterator[BatchEstimate]:
    """:func:`~adaptive_autonomy.batch.infer_batch` (compiled) over a recording given
    as its whole ``t`` column and its other columns chunk by chunk, in order:
    ``(head_pos, head_wxyz, proxy_pos, proxy_wxyz)`` of consecutive rows, and the
    gripper's positions whole, shape (N, 3), as infer_batch's ``gripper_pos`` (None: not
    known). Yields each chunk's estimates; together they are infer_batch's, bit for
    bit."""
    cfg = config
    ts_all = np.ascontiguousarray(t, dtype=np.float64)
    n_all = ts_all.shape[0]
    gp_all = None
    if gripper_pos is not None and cfg.attention.gripper:
        gp_all = np.ascontiguousarray(gripper_pos, dtype=np.float64)
        if gp_all.shape != (n_all, 3):
            raise ValueError(f"gripper_pos has shape {gp_all.shape}, the t column {n_all} rows")
    good_all, resyncs = stamp_mask(ts_all, cfg.max_jump_s, cfg.resync_samples)
    cuts = [0, *resyncs.tolist(), n_all]
    params = cfg.attention
    axis = np.asarray(cfg.axis, dtype=np.float64)
    max_samples = cfg.max_samples if cfg.max_samples is not None else -1
    part = 0  # the stream [cuts[part], cuts[part + 1]) the next row belongs to
    stream = _Stream(cfg, ts_all[cuts[0] : cuts[1]], good_all[cuts[0] : cuts[1]])
    base = 0  # the next row's global index
    for hp, hq, pp, pq in chunks:
        m = hp.shape[0]
        pieces = []
        a = 0
        while a < m:
            while base + a >= cuts[part + 1] and part + 2 < len(cuts):
                part += 1
                lo, hi = cuts[part], cuts[part + 1]
                stream = _Stream(cfg, ts_all[lo:hi], good_all[lo:hi])
            b = min(m, cuts[part + 1] - base)
            if b <= a:  # past the end of the t column
                raise ValueError("the chunks hold more rows than the t column")
            g0 = base + a - cuts[part]  # the row's index within its stream
            gp = None if gp_all is None else gp_all[base + a : base + b]
            pieces.append(
                _piece(cfg, stream, params, axis, max_samples, ts_all[base + a : base + b],
                       good_all[base + a : base + b], g0, hp[a:b], hq[a:b], pp[a:b], pq[a:b],
                       gp)
            )  # fmt: skip
            a = b
        base += m
        if len(pieces) == 1:
            yield pieces[0]
        else:
            yield BatchEstimate(*(np.concatenate([getattr(e, f) for e in pieces]) for f in _FIELDS))
    if base != n_all:
        raise ValueError(f"the chunks hold {base} rows, the t column {n_all}")


_FIELDS = tuple(BatchEstimate.__dataclass_fields__)


def infer_stream(
    cfg: InferenceConfig,
    ts: FloatArray,
    hp: FloatArray,
    hq: FloatArray,
    pp: FloatArray,
    pq: FloatArray,
    good: npt.NDArray[np.bool_],
    gp: FloatArray | None = None,
) -> BatchEstimate:
    """One time base of :func:`~adaptive_autonomy.batch.infer_batch`, compiled, whole
    (``good``: the accepted stamps; ``gp``: the gripper's positions, or None)."""
    max_samples = cfg.max_samples if cfg.max_samples is not None else -1
    axis = np.asarray(cfg.axis, dtype=np.float64)
    return _piece(cfg, _Stream(cfg, ts, good), cfg.attention, axis, max_samples, ts, good, 0,
                  hp, hq, pp, pq, gp)  # fmt: skip


def _piece(cfg: InferenceConfig, s: _Stream, params, axis, max_samples, ts, good, base, hp, hq,
           pp, pq, gp=None) -> BatchEstimate:  # fmt: skip
    """One run of rows within one stream (``gp``: the gripper's positions, or None)."""
    n = ts.shape[0]
    c = np.ascontiguousarray
    hp, hq, pp, pq = (
        c(hp, dtype=np.float64),
        c(hq, dtype=np.float64),
        c(pp, dtype=np.float64),
        c(pq, dtype=np.float64),
    )
    ts = c(ts)
    point, target, rubber = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    quat = np.empty((n, 4))
    dist, sigma, alpha = np.empty(n), np.empty(n), np.empty(n)
    flags = np.empty(n, dtype=np.uint8)
    geo = np.empty(n, dtype=np.uint8)
    count = np.empty(n, dtype=np.int64)
    last = np.empty(n, dtype=np.int64)
    along = np.empty(n)
    lines_kernel(hp, hq, pp, pq, cfg.rays, axis, cfg.parallel_tol, cfg.max_abs_position, flags,
                 point, quat, dist, geo, along)  # fmt: skip
    rejected = window_chunk(
        ts, c(good), base, cfg.window_s, max_samples, flags, point, target, sigma, count, last,
        s.ring_t, s.ring_block, s.ring_ex, s.totals, s.gs, s.g_cur, s.inc, s.ist,
    )  # fmt: skip
    finish_kernel(pp, cfg.distance_scale, cfg.sigma_scale, flags, target, dist, sigma, alpha,
                  rubber)  # fmt: skip
    out_t = ts.copy()
    if rejected:
        carry_chunk(ts, flags, last, base, point, target, rubber, quat, dist, sigma, alpha, geo,
                    count, out_t, s.lastv, s.has_last)  # fmt: skip
    est = BatchEstimate(out_t, point, dist, target, sigma, alpha, rubber, quat, geo, count)
    # The last accepted row of this piece, for the next piece's rejected rows. (Before the
    # attention pass: the thesis's rubber target is what the carry copies; the attention
    # pass then gives rejected rows its own last rubber target.)
    ok = np.flatnonzero(flags == 0)
    if ok.size:
        j = int(ok[-1])
        s.lastv[:] = (out_t[j], *point[j], *target[j], *rubber[j], *quat[j], dist[j], sigma[j],
                      count[j])  # fmt: skip
        s.has_last[0] = True
    if params.plain:
        return est
    gp = c(gp, dtype=np.float64) if gp is not None and params.gripper else None
    accepted = (geo & REJECTED) == 0
    # The lead windows: the entries carried in, then room for this piece's.
    r0, r1, k0, k1, p0, p1, w0, w1 = s.lead.tolist()
    rec = np.empty((r1 - r0 + n + 1, 4))
    rec[: r1 - r0] = s.rec[r0:r1]
    kept = np.empty((k1 - k0 + n + 1, 4))
    kept[: k1 - k0] = s.kept[k0:k1]
    pr = np.empty((p1 - p0 + n + 1, 4))
    pr[: p1 - p0] = s.pr[p0:p1]
    hw = np.empty((w1 - w0 + n + 1, 4))
    hw[: w1 - w0] = s.hw[w0:w1]
    heads = np.array([0, r1 - r0, 0, k1 - k0, 0, p1 - p0, 0, w1 - w0], dtype=np.int64)

    # In place: the pass reads a row's thesis alpha before it writes that row, and never
    # reads the rubber targets it writes.
    attention_chunk(
        params.thesis, params.gaze, params.cone, params.softness, params.lead_s,
        params.lead_gain, params.release_s, params.hold_s, params.trust_alpha,
        params.still_mps, LOW,
        float(axis[0]), float(axis[1]), float(axis[2]), ts, hp, hq, pp, target, alpha,
        accepted, alpha, rubber, s.sc, rec, kept, pr, heads, params.ray_m, quat, along,
        params.lead_noise, NOISE_TAU_S, NOISE_CAP, NOISE_FLOOR, params.agree_m, dist,
        params.surface, SURFACE_FADE_M, params.ret, params.adapt, _ADAPT,
        params.adapt and params.wander, hw, gp is not None, _NO_GRIPPER if gp is None else gp,
        cfg.max_abs_position, params.ahead,
    )  # fmt: skip
    s.rec, s.kept, s.pr, s.hw, s.lead = rec, kept, pr, hw, heads
    return est
