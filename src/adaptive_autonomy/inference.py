"""Head-hand coordination inference, streaming form (the thesis's /aa_user_inference).

Per sample: the head's and the proxy's forward lines, their shortest segment, its
midpoint (the inferred point) and length d; a window of inferred points whose mean is
the inferred target and whose mean per-axis standard deviation is the nominal variance
sigma_n; the confidence ``alpha = erf(d0/d) * erf(s0/sigma_n)``; and the rubber target at
``atan(d_i)/pi`` from the proxy toward the inferred target. docs/method.md has the whole
method; :func:`~adaptive_autonomy.batch.infer_batch` is the same on arrays.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

import numpy as np
import numpy.typing as npt

from .attention import AttentionFilter, gripper_angle, work_angle
from .config import WINDOW_BLOCK, InferenceConfig
from .geometry import Pose, closest_scalar, forward_scalar
from .quaternion import unit_quaternion
from .stamps import DROP, RESYNC, StampGate
from .status import Status

FloatArray = npt.NDArray[np.float64]

_STATUS = {i: Status(i) for i in range(64)}
_BAD_TIME = int(Status.BAD_TIME)
_BAD_HEAD = int(Status.INVALID_HEAD)
_BAD_PROXY = int(Status.INVALID_PROXY)
_ZERO6: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_erf = math.erf
_sqrt = math.sqrt
_isfinite = math.isfinite


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class UserEstimate:
    """What the inference says about one sample.

    Attributes:
        t: The sample's timestamp, [s].
        distance: The line distance d, [m].
        sigma_n: The nominal variance (mean per-axis standard deviation of the
            window), [m].
        alpha: The confidence, in [0, 1]. 0 for a rejected sample.
        status: :class:`Status` flags. For a rejected sample (``status.rejected``) all
            other fields keep their last valid values (zeros before the first one) and
            alpha is 0.
        window_count: Samples in the window.
        floats: The vectors packed in one tuple of 13 floats: the inferred point (3)
            [m], the inferred target (3) [m], the rubber target's position (3) [m] and
            orientation (4, wxyz). :attr:`values` is the same as a read-only array, built
            on first use: a node that only forwards the floats builds no array (an array
            made by a process just woken by the network costs ~20 µs).
    """

    t: float
    distance: float
    sigma_n: float
    alpha: float
    status: Status
    window_count: int
    floats: tuple[float, ...]
    _array: FloatArray | None = field(default=None, init=False, compare=False)

    @property
    def values(self) -> FloatArray:
        """:attr:`floats` as a read-only array, shape (13,). :attr:`point`,
        :attr:`target` and :attr:`rubber` are views of it."""
        a = self._array
        if a is None:
            a = np.array(self.floats)
            a.setflags(write=False)  # (half the time of flags.writeable = False)
            object.__setattr__(self, "_array", a)
        return a

    @property
    def point(self) -> FloatArray:
        """The inferred point (midpoint of the shortest segment), shape (3,), [m]."""
        return self.values[0:3]

    @property
    def target(self) -> FloatArray:
        """The inferred target (mean of the window), shape (3,), [m]."""
        return self.values[3:6]

    @property
    def rubber(self) -> Pose:
        """The rubber target: on the way from the proxy to the inferred target, at
        ``atan(d_i) / pi`` from the proxy, with the proxy's orientation."""
        pose = object.__new__(Pose)
        object.__setattr__(pose, "position", self.values[6:9])
        object.__setattr__(pose, "wxyz", self.values[9:13])
        return pose

    def __repr__(self) -> str:
        def vec(v: FloatArray) -> str:
            return "(" + ", ".join(f"{x:.6g}" for x in v.tolist()) + ")"

        return (
            f"UserEstimate(t={self.t:.6g}, point={vec(self.point)}, distance={self.distance:.6g}, "
            f"target={vec(self.target)}, sigma_n={self.sigma_n:.6g}, alpha={self.alpha:.6g}, "
            f"rubber={self.rubber!r}, status={self.status!r}, window_count={self.window_count})"
        )


_INITIAL = (0.0,) * 9 + (1.0, 0.0, 0.0, 0.0)  # identity orientation


def _real(v: object) -> float:
    """A real number as a float; NaN for anything else (a string, bytes, a complex
    number, None), which the inference then rejects."""
    if isinstance(v, (bool, str, bytes, bytearray, complex)) or not isinstance(v, Real):
        return math.nan
    return float(v)


def _reals(
    t: object, head: Sequence[object], proxy: Sequence[object]
) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """The slow path of :meth:`HeadHandInference.update_values`: each value checked."""
    return _real(t), tuple(map(_real, head)), tuple(map(_real, proxy))


class HeadHandInference:
    """Streaming head-hand inference. One instance per operator stream.

    Example:
        >>> inf = HeadHandInference()
        >>> head = Pose((0, 0, 1.6), (1, 0, 0, 0))          # looking along +x
        >>> proxy = Pose((0.4, -0.5, 1.0), (0.92388, 0, 0, 0.38268))  # 45 deg to the left
        >>> est = inf.update(0.0, head, proxy)
        >>> round(est.distance, 3), round(est.alpha, 3)
        (0.6, 0.982)
    """

    def __init__(self, config: InferenceConfig | None = None):
        self.config = config if config is not None else InferenceConfig()
        self._axis = self.config.axis
        params = self.config.attention
        self._attention = None if params.plain else AttentionFilter(params)
        self._ray_m = params.ray_m
        self._gripper = params.gripper
        self.reset()

    def reset(self) -> None:
        """Forget every sample, as at construction."""
        self.stamps = StampGate(self.config.max_jump_s, self.config.resync_samples)
        self._restart()

    def _restart(self) -> None:
        """Forget the samples: the window, the attention filter and the last estimate (at
        a reset, and when the source's clock restarts, a resync of
        :mod:`~adaptive_autonomy.stamps`: the stream starts anew)."""
        self._last = UserEstimate(0.0, 0.0, 0.0, 0.0, Status.OK, 0, _INITIAL)
        self._entries: deque[tuple[float, int, tuple[float, ...]]] = deque()
        self._block = 0
        self._block_count = 0
        self._inc: tuple[float, ...] = _ZERO6
        self._g_cur: tuple[float, ...] = _ZERO6
        self._totals: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        if self._attention is not None:
            self._attention.reset()

    @property
    def last(self) -> UserEstimate:
        """The latest valid estimate (all zeros before the first valid sample)."""
        return self._last

    def _reject(self, t: float, flags: int) -> UserEstimate:
        last = self._last
        return UserEstimate(
            t if _isfinite(t) else last.t,
            last.distance,
            last.sigma_n,
            0.0,
            _STATUS[flags],
            last.window_count,
            last.floats,
        )

    def update(
        self, t: Any, head: Pose, proxy: Pose, gripper: Sequence[float] | None = None
    ) -> UserEstimate:
        """Take one sample and return the estimate for it.

        Args:
            t: Timestamp from the source, [s]. Must increase from sample to sample. A
                value that is not a real number is rejected (``Any``: the compiled
                modules of ``aa native`` would otherwise refuse it with a TypeError).
            head: Head pose (its forward axis is where the operator looks).
            proxy: Interaction proxy pose (its forward axis is where the hand points).
            gripper: Where the robot's gripper is now, (x, y, z) [m], or None (not
                known). Used with ``gaze_gripper``: a look at the gripper counts as on
                the work. A position that is not finite counts as not known.

        Returns:
            The estimate. Bad input never raises: it is rejected with a status.
        """
        return self.update_values(
            t, (*head.position.tolist(), *head.wxyz.tolist()),
            (*proxy.position.tolist(), *proxy.wxyz.tolist()), gripper,
        )  # fmt: skip

    def update_values(
        self,
        t: Any,
        head: Sequence[Any],
        proxy: Sequence[Any],
        gripper: Sequence[float] | None = None,
    ) -> UserEstimate:
        """:meth:`update` for poses given as seven floats ``(px, py, pz, w, x, y, z)``,
        as a node decodes them from a message: no arrays are built on the way in. A
        value that is not a real number is rejected (typed ``Any``, as ``t`` of
        :meth:`update`); a pose of another length than seven raises ValueError."""
        cfg = self.config
        inc: tuple[float, ...]
        a0, a1, a2, a3, a4, a5, a6 = head
        b0, b1, b2, b3, b4, b5, b6 = proxy
        f = float  # the fast path: plain floats, as nodes pass them; else each checked
        if not (
            type(t) is f and type(a0) is f and type(a1) is f and type(a2) is f
            and type(a3) is f and type(a4) is f and type(a5) is f and type(a6) is f
            and type(b0) is f and type(b1) is f and type(b2) is f and type(b3) is f
            and type(b4) is f and type(b5) is f and type(b6) is f
        ):  # fmt: skip
            t, head, proxy = _reals(t, head, proxy)
            a0, a1, a2, a3, a4, a5, a6 = head
            b0, b1, b2, b3, b4, b5, b6 = proxy
        # Floats from here on (the compiled form checks them once, here).
        hx: float = a0
        hy: float = a1
        hz: float = a2
        hw_: float = a3
        hx_: float = a4
        hy_: float = a5
        hz_: float = a6
        px: float = b0
        py: float = b1
        pz: float = b2
        pw_: float = b3
        px_: float = b4
        py_: float = b5
        pz_: float = b6
        verdict = self.stamps.accept(t)
        flags = _BAD_TIME if verdict == DROP else 0
        if verdict == RESYNC:
            self._restart()
        lim = cfg.max_abs_position
        hq = None
        if abs(hx) <= lim and abs(hy) <= lim and abs(hz) <= lim:
            hq = unit_quaternion(hw_, hx_, hy_, hz_)
        if hq is None:
            flags |= _BAD_HEAD
        pq = None
        if abs(px) <= lim and abs(py) <= lim and abs(pz) <= lim:
            pq = unit_quaternion(pw_, px_, py_, pz_)
        if pq is None:
            flags |= _BAD_PROXY
        if flags or hq is None or pq is None:
            return self._reject(t, flags)

        axis = self._axis
        vh = forward_scalar(hq[0], hq[1], hq[2], hq[3], axis)
        vp = forward_scalar(pq[0], pq[1], pq[2], pq[3], axis)
        _, u_p, pa, pb, dist, flags = closest_scalar(
            (hx, hy, hz), vh, (px, py, pz), vp, cfg.rays, cfg.parallel_tol
        )
        mx = 0.5 * (pa[0] + pb[0])
        my = 0.5 * (pa[1] + pb[1])
        mz = 0.5 * (pa[2] + pb[2])

        # Window sums from block-local prefix sums: the exact arithmetic of infer_batch.
        if self._block_count == WINDOW_BLOCK:
            tot, g = self._inc, self._g_cur
            self._totals[self._block] = (tot, g)
            self._g_cur = (
                g[0] + tot[0], g[1] + tot[1], g[2] + tot[2],
                g[3] + tot[3], g[4] + tot[4], g[5] + tot[5],
            )  # fmt: skip
            self._block += 1
            self._block_count = 0
        if self._block_count == 0:
            ex = _ZERO6
            inc = (mx, my, mz, mx * mx, my * my, mz * mz)
        else:
            ex = i = self._inc
            inc = (
                i[0] + mx, i[1] + my, i[2] + mz,
                i[3] + mx * mx, i[4] + my * my, i[5] + mz * mz,
            )  # fmt: skip
        self._inc = inc
        self._block_count += 1
        entries = self._entries
        lo = t - cfg.window_s
        while entries and entries[0][0] <= lo:
            entries.popleft()
        entries.append((t, self._block, ex))  # after the eviction: always in the window
        if cfg.max_samples is not None:
            while len(entries) > cfg.max_samples:
                entries.popleft()
        _, b_s, e = entries[0]
        n = len(entries)
        s: tuple[float, ...]
        if b_s == self._block:
            s = (
                inc[0] - e[0], inc[1] - e[1], inc[2] - e[2],
                inc[3] - e[3], inc[4] - e[4], inc[5] - e[5],
            )  # fmt: skip
        else:
            s = self._span_sums(b_s, e, inc)

        cx = s[0] / n
        cy = s[1] / n
        cz = s[2] / n
        vx = s[3] / n - cx * cx
        vy = s[4] / n - cy * cy
        vz = s[5] / n - cz * cz
        sigma = (
            (_sqrt(vx) if vx > 0.0 else 0.0)
            + (_sqrt(vy) if vy > 0.0 else 0.0)
            + (_sqrt(vz) if vz > 0.0 else 0.0)
        ) / 3.0
        a_d = _erf(cfg.distance_scale / dist) if dist > 0.0 else 1.0
        a_s = _erf(cfg.sigma_scale / sigma) if sigma > 0.0 else 1.0
        alpha = a_d * a_s
        gx, gy, gz = cx, cy, cz  # where the rubber target heads
        if self._attention is not None:
            theta = work_angle(hx, hy, hz, vh, px, py, pz, vp, u_p, self._ray_m)
            g_theta = math.nan
            if self._gripper and gripper is not None:
                g_theta = gripper_angle(hx, hy, hz, vh, gripper, lim)
            alpha, _, (gx, gy, gz) = self._attention.step(
                t, theta, alpha, (cx, cy, cz), (px, py, pz), dist, vh, g_theta
            )

        # Rubber target: atan(d_i)/pi from the proxy toward the inferred target.
        rx = gx - px
        ry = gy - py
        rz = gz - pz
        d_i = _sqrt(rx * rx + ry * ry + rz * rz)
        k = math.atan(d_i) / math.pi / d_i if d_i > 0.0 else 0.0
        values = (mx, my, mz, cx, cy, cz, px + k * rx, py + k * ry, pz + k * rz, *pq)
        est = UserEstimate(t, dist, sigma, alpha, _STATUS[flags], n, values)
        self._last = est
        return est

    def _span_sums(
        self, b_s: int, e: tuple[float, ...], inc: tuple[float, ...]
    ) -> tuple[float, ...]:
        """Window sums when the window starts in an earlier block than it ends."""
        totals = self._totals
        for old in [b for b in totals if b < b_s]:
            del totals[old]
        tot, _ = totals[b_s]
        nxt = totals.get(b_s + 1)
        g1 = nxt[1] if nxt is not None else self._g_cur
        g = self._g_cur
        return tuple(((tot[i] - e[i]) + (g[i] - g1[i])) + inc[i] for i in range(6))
