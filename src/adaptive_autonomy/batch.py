"""Head-hand inference over a whole recording at once, fully vectorised.

:func:`infer_batch` evaluates the same expressions in the same order as the streaming
:class:`~adaptive_autonomy.inference.HeadHandInference`, including the block-local prefix
sums of the window, so the two agree to rounding (only ``erf`` and ``atan`` come from
different libraries: scipy here, ``math`` there).
"""

from __future__ import annotations

import importlib.util
import itertools
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np
import numpy.typing as npt

from .config import WINDOW_BLOCK, InferenceConfig
from .errors import ConfigError, InputShapeError
from .geometry import closest_columns, forward_columns
from .quaternion import unit_quaternions
from .stamps import stamp_mask
from .status import REJECTED, Status

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
FlagArray = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class BatchEstimate:
    """Per-sample estimates for N samples; the fields of
    :class:`~adaptive_autonomy.inference.UserEstimate` as arrays.

    Attributes:
        t: Timestamps, shape (N,), [s].
        point: Inferred points, shape (N, 3), [m].
        distance: Line distances d, shape (N,), [m].
        target: Inferred targets (window means), shape (N, 3), [m].
        sigma_n: Nominal variances, shape (N,), [m].
        alpha: Confidences in [0, 1], shape (N,).
        rubber: Rubber target positions, shape (N, 3), [m].
        rubber_wxyz: Rubber target orientations (the proxy's), shape (N, 4).
        status: :class:`~adaptive_autonomy.status.Status` flags, shape (N,), uint8.
        window_count: Samples in each window, shape (N,).
    """

    t: FloatArray
    point: FloatArray
    distance: FloatArray
    target: FloatArray
    sigma_n: FloatArray
    alpha: FloatArray
    rubber: FloatArray
    rubber_wxyz: FloatArray
    status: FlagArray
    window_count: IntArray

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _check(name: str, arr: npt.ArrayLike, n: int | None, width: int | None) -> FloatArray:
    out = np.asarray(arr, dtype=np.float64)
    want = (n if n is not None else "N",) + ((width,) if width else ())
    ok = out.ndim == (2 if width else 1) and (width is None or out.shape[1] == width)
    if not ok or (n is not None and out.shape[0] != n):
        raise InputShapeError(f"{name} must have shape {want}, got {out.shape}")
    return out


def _within(p: FloatArray, lim: float) -> npt.NDArray[np.bool_] | bool:
    """Which columns of (3, N) positions have every |coordinate| <= lim (NaN fails).

    True when all do (the common case, checked with one reduction).
    """
    with np.errstate(invalid="ignore"):
        if np.abs(p).max(initial=0.0) <= lim:
            return True
        return (np.abs(p[0]) <= lim) & (np.abs(p[1]) <= lim) & (np.abs(p[2]) <= lim)


_CHUNK = 16384  # samples per chunk: a few hundred KB per temporary, so it stays in cache


def _fused(lines: _Lines, window: _Window, good_t: npt.NDArray[np.bool_] | None) -> bool:
    """Both passes chunk by chunk, so a chunk's intermediates are still in cache when the
    second pass reads them. With ``good_t`` given, stop at the first chunk that holds a
    rejected sample and return False."""
    m = lines.dist.shape[0]
    for lo in range(0, m, _CHUNK):
        hi = min(lo + _CHUNK, m)
        lines(lo, hi)
        if good_t is not None and not (
            good_t[lo:hi].all() and lines.head_ok[lo:hi].all() and lines.proxy_ok[lo:hi].all()
        ):
            return False
        window.extend_sums(lo, hi)
        window(lo, hi)
    return True


def _map_chunks(fn: Callable[[int, int], None], m: int) -> None:
    """Call ``fn(lo, hi)`` over [0, m) in chunks of _CHUNK samples.

    (Threads were tried: numpy's many short calls and first-touch page faults kept two
    cores from doing better than one; see docs/performance.md.)
    """
    for lo in range(0, m, _CHUNK):
        fn(lo, min(lo + _CHUNK, m))


class _Lines:
    """Pass 1: validity, unit quaternions, forward lines, closest points, inferred points,
    and the block-local prefix sums of the inferred points and their squares.

    Component-major outputs: ``point`` (3, M), ``dist`` (M,), ``geo`` (M,), ``qp`` (4, M)
    the unit proxy quaternions, ``head_ok`` and ``proxy_ok`` (M,), and ``inc`` (6, M' + 1):
    the prefix sums, M rounded up to whole blocks, then one 0 that stands for "nothing
    before the start of a block".
    """

    def __init__(
        self, cfg: InferenceConfig, hp: FloatArray, hq: FloatArray, pp: FloatArray, pq: FloatArray
    ):
        self.cfg, self.hp, self.hq, self.pp, self.pq = cfg, hp, hq, pp, pq
        m = hp.shape[0]
        padded = -(-m // WINDOW_BLOCK) * WINDOW_BLOCK
        self.point = np.empty((3, m))
        self.dist = np.empty(m)
        self.geo = np.empty(m, dtype=np.uint8)
        self.qp = np.empty((4, m))
        self.head_ok = np.empty(m, dtype=bool)
        self.proxy_ok = np.empty(m, dtype=bool)
        self.inc = np.empty((6, padded + 1))
        self.inc[:, m:] = 0.0

    def __call__(self, lo: int, hi: int) -> None:
        cfg = self.cfg
        lim = cfg.max_abs_position
        h = np.ascontiguousarray(self.hp[lo:hi].T)
        p = np.ascontiguousarray(self.pp[lo:hi].T)
        with np.errstate(all="ignore"):
            qh, okh = unit_quaternions(self.hq[lo:hi])
            qp, okp = unit_quaternions(self.pq[lo:hi])
            self.head_ok[lo:hi] = okh & _within(h, lim)
            self.proxy_ok[lo:hi] = okp & _within(p, lim)
            self.qp[:, lo:hi] = qp
            _, _, pa, pb, d, g = closest_columns(
                (h[0], h[1], h[2]),
                forward_columns(qh[0], qh[1], qh[2], qh[3], cfg.axis),
                (p[0], p[1], p[2]),
                forward_columns(qp[0], qp[1], qp[2], qp[3], cfg.axis),
                cfg.rays,
                cfg.parallel_tol,
            )
            # (The first, optimistic pass also meets rejected samples: hence the errstate.)
            inc = self.inc
            for i in range(3):
                mid = inc[i, lo:hi]
                np.add(pa[i], pb[i], out=mid)
                mid *= 0.5
                np.multiply(mid, mid, out=inc[3 + i, lo:hi])
            self.point[:, lo:hi] = inc[:3, lo:hi]
            self.dist[lo:hi] = d
            self.geo[lo:hi] = g
            # Chunks start on block boundaries, so each chunk holds whole blocks.
            end = -(-hi // WINDOW_BLOCK) * WINDOW_BLOCK
            view = inc[:, lo:end].reshape(6, -1, WINDOW_BLOCK)
            np.cumsum(view, axis=2, out=view)


class _Window:
    """Pass 2: window bounds, sums, sigma_n, alpha and the rubber target."""

    def __init__(self, cfg: InferenceConfig, t: FloatArray, lines: _Lines, p0: FloatArray):
        self.cfg, self.t, self.lines, self.p0 = cfg, t, lines, p0
        m = t.shape[0]
        inc = lines.inc
        self.zero = inc.shape[1] - 1
        nb = self.zero // WINDOW_BLOCK
        self.totals = inc[:, WINDOW_BLOCK - 1 : self.zero : WINDOW_BLOCK]
        # g[:, b]: the sum of the totals of the blocks before b, filled chunk by chunk.
        self.g = np.zeros((6, nb))
        self.count = np.empty(m, dtype=np.int64)
        self.target = np.empty((3, m))
        self.sigma = np.empty(m)
        self.alpha = np.empty(m)
        self.rubber = np.empty((3, m))

    def extend_sums(self, lo: int, hi: int) -> None:
        """Fill g for the blocks after those of samples [lo, hi), whose prefix sums are
        done. Sequential adds, as the streaming form does them."""
        b0 = lo // WINDOW_BLOCK
        b1 = min(-(-hi // WINDOW_BLOCK), self.g.shape[1] - 1)
        if b1 > b0:
            g = self.g
            run = np.concatenate([g[:, b0 : b0 + 1], self.totals[:, b0:b1]], axis=1)
            g[:, b0 + 1 : b1 + 1] = np.cumsum(run, axis=1)[:, 1:]

    def __call__(self, lo: int, hi: int) -> None:
        cfg, t = self.cfg, self.t
        keys = t[lo:hi] - cfg.window_s
        # Both sorted: search a short stretch that is likely to be in cache.
        first = min(int(np.searchsorted(t, keys[0], side="right")), lo)
        start = np.searchsorted(t[first:hi], keys, side="right")
        start += first
        k = np.arange(lo, hi)
        np.minimum(start, k, out=start)  # the current sample is always in its window
        if cfg.max_samples is not None:
            np.maximum(start, k - cfg.max_samples + 1, out=start)
        count = k - start
        count += 1
        self.count[lo:hi] = count
        sums = self._sums(start, k, lo, hi)
        sums /= count
        centre = sums[:3]
        var = sums[3:]
        var -= centre * centre
        np.maximum(var, 0.0, out=var)
        sd = np.sqrt(var, out=var)
        sigma = sd[0] + sd[1]
        sigma += sd[2]
        sigma /= 3.0
        self.sigma[lo:hi] = sigma
        self.target[:, lo:hi] = centre
        from scipy.special import erf  # here: importing scipy.special costs ~0.3 s

        with np.errstate(divide="ignore", invalid="ignore"):
            # erf(d0 / 0) = erf(inf) = 1: the thesis's convention needs no special case.
            alpha = erf(cfg.distance_scale / self.lines.dist[lo:hi])
            alpha *= erf(cfg.sigma_scale / sigma)
            self.alpha[lo:hi] = alpha
            p0 = self.p0[lo:hi].T
            r = centre - p0
            d_i = r[0] * r[0] + r[1] * r[1]
            d_i += r[2] * r[2]
            np.sqrt(d_i, out=d_i)
            gain = np.arctan(d_i) / np.pi
            gain /= d_i
        gain[d_i == 0.0] = 0.0
        r *= gain
        r += p0
        self.rubber[:, lo:hi] = r

    def _sums(self, start: IntArray, k: IntArray, lo: int, hi: int) -> FloatArray:
        """Window sums (6, n) with the streaming form's arithmetic: within a block
        ``inc[k] - inc[s - 1]``; across blocks the tail of the first block, the totals of
        the blocks between, and the head of the last."""
        inc = self.lines.inc
        before = np.where(start % WINDOW_BLOCK == 0, self.zero, start - 1)
        out = np.empty((6, hi - lo))
        ex = np.empty((6, hi - lo))
        for i in range(6):
            row = inc[i]
            np.take(row, before, out=ex[i])
            np.subtract(row[lo:hi], ex[i], out=out[i])
        bk = k // WINDOW_BLOCK
        bs = start // WINDOW_BLOCK
        span = np.flatnonzero(bs != bk)
        if span.size:
            bks, bss = bk[span], bs[span]
            tail = self.totals[:, bss] - ex[:, span]
            out[:, span] = (tail + (self.g[:, bks] - self.g[:, bss + 1])) + inc[:, k[span]]
        return out


def infer_batch(
    t: npt.ArrayLike,
    head_pos: npt.ArrayLike,
    head_wxyz: npt.ArrayLike,
    proxy_pos: npt.ArrayLike,
    proxy_wxyz: npt.ArrayLike,
    config: InferenceConfig | None = None,
    engine: str = "auto",
    gripper_pos: npt.ArrayLike | None = None,
) -> BatchEstimate:
    """Run the head-hand inference over N samples in order.

    Gives the numbers that feeding the same samples one by one to a fresh
    :class:`~adaptive_autonomy.inference.HeadHandInference` gives (to ~1e-15 with the
    numpy engine, bit for bit with the compiled one).

    Args:
        t: Timestamps, shape (N,), [s].
        head_pos: Head positions, shape (N, 3), [m].
        head_wxyz: Head quaternions (w, x, y, z), shape (N, 4).
        proxy_pos: Proxy positions, shape (N, 3), [m].
        proxy_wxyz: Proxy quaternions (w, x, y, z), shape (N, 4).
        config: Inference options; the thesis's defaults when None.
        engine: "numpy" (vectorised, always there), "compiled" (a numba loop, extra
            ``[fast]``; several times faster on long recordings, a second or two to load
            the first time), or "auto": compiled when numba is installed and N is at least
            100,000, numpy otherwise.
        gripper_pos: The robot's gripper position at each sample, shape (N, 3), [m], for
            ``gaze_gripper`` (a row with a value that is not finite: not known then), as
            the pipeline gives the streaming form the robot state's; None: not known.

    Raises:
        InputShapeError: if the arrays do not have the shapes above.
        ConfigError: for an unknown engine, or "compiled" without numba.
    """
    cfg = config if config is not None else InferenceConfig()
    ts = _check("t", t, None, None)
    n = ts.shape[0]
    hp = _check("head_pos", head_pos, n, 3)
    hq = _check("head_wxyz", head_wxyz, n, 4)
    pp = _check("proxy_pos", proxy_pos, n, 3)
    pq = _check("proxy_wxyz", proxy_wxyz, n, 4)
    gp = None if gripper_pos is None else _check("gripper_pos", gripper_pos, n, 3)
    if not cfg.attention.gripper:
        gp = None
    compiled = _use_compiled(engine, n)
    good, resyncs = stamp_mask(ts, cfg.max_jump_s, cfg.resync_samples)
    if resyncs.size:  # the source's clock restarted: each time base is a stream anew
        cuts = [0, *resyncs.tolist(), n]
        gps = [None if gp is None else gp[a:b] for a, b in itertools.pairwise(cuts)]
        parts = [
            _infer_stream(cfg, ts[a:b], hp[a:b], hq[a:b], pp[a:b], pq[a:b], good[a:b], compiled, g)
            for (a, b), g in zip(itertools.pairwise(cuts), gps, strict=True)
        ]
        return BatchEstimate(
            *(np.concatenate([getattr(e, f.name) for e in parts]) for f in fields(BatchEstimate))
        )
    return _infer_stream(cfg, ts, hp, hq, pp, pq, good, compiled, gp)


def _infer_stream(
    cfg: InferenceConfig,
    ts: FloatArray,
    hp: FloatArray,
    hq: FloatArray,
    pp: FloatArray,
    pq: FloatArray,
    good: npt.NDArray[np.bool_],
    compiled: bool,
    gp: FloatArray | None = None,
) -> BatchEstimate:
    """One time base of :func:`infer_batch`: ``good`` says which stamps are accepted;
    ``gp`` the gripper's positions, or None."""
    if compiled:
        from .batch_chunks import infer_stream

        return infer_stream(cfg, ts, hp, hq, pp, pq, good, gp)
    est = _infer_numpy(cfg, ts, hp, hq, pp, pq, good)
    params = cfg.attention
    if params.plain:
        return est
    accepted = (est.status & REJECTED) == 0
    from .attention import filter_batch

    alpha, rubber = filter_batch(
        params, cfg.axis, ts, hp, hq, pp, est.target, est.alpha, est.rubber, accepted,
        pq, cfg.rays, cfg.parallel_tol, est.distance, gp, cfg.max_abs_position,
    )  # fmt: skip
    return replace(est, alpha=alpha, rubber=rubber)


def _infer_numpy(
    cfg: InferenceConfig,
    ts: FloatArray,
    hp: FloatArray,
    hq: FloatArray,
    pp: FloatArray,
    pq: FloatArray,
    good_t: npt.NDArray[np.bool_],
) -> BatchEstimate:
    """The numpy engine; ``good_t``: the accepted stamps (:func:`~.stamps.stamp_mask`)."""
    n = ts.shape[0]

    # Optimistic: one fused pass over all samples; if some are rejected, find them all and
    # run again on the accepted ones.
    ta, p0 = ts, pp
    lines = _Lines(cfg, hp, hq, pp, pq)
    window = _Window(cfg, ts, lines, pp)
    all_ok = _fused(lines, window, good_t)
    if not all_ok:
        lines = _Lines(cfg, hp, hq, pp, pq)
        _map_chunks(lines, n)
        accepted = good_t & lines.head_ok & lines.proxy_ok
        head_ok, proxy_ok = lines.head_ok, lines.proxy_ok
        idx = np.flatnonzero(accepted)
        ta, p0 = ts[idx], pp[idx]
        lines = _Lines(cfg, hp[idx], hq[idx], p0, pq[idx])
        window = _Window(cfg, ta, lines, p0)
        _fused(lines, window, None)

    point = lines.point.T
    target, rubber, rubber_q = window.target.T, window.rubber.T, lines.qp.T
    dist, geo, sigma, alpha, count = lines.dist, lines.geo, window.sigma, window.alpha, window.count
    if all_ok:
        return BatchEstimate(ts, point, dist, target, sigma, alpha, rubber, rubber_q, geo, count)
    # Rejected samples carry the last valid estimate (zeros before the first), alpha 0.
    flags = (
        np.where(good_t, 0, int(Status.BAD_TIME))
        | np.where(head_ok, 0, int(Status.INVALID_HEAD))
        | np.where(proxy_ok, 0, int(Status.INVALID_PROXY))
    ).astype(np.uint8)
    last = np.maximum.accumulate(np.where(accepted, np.arange(n), -1))
    take = np.where(last >= 0, np.cumsum(accepted), 0)

    def spread(values: npt.NDArray, empty: npt.ArrayLike) -> npt.NDArray:
        base = np.broadcast_to(np.asarray(empty, dtype=values.dtype), (1, *values.shape[1:]))
        return np.concatenate([base, values])[take]

    return BatchEstimate(
        t=np.where(np.isfinite(ts), ts, spread(ta, 0.0)),
        point=spread(point, 0.0),
        distance=spread(dist, 0.0),
        target=spread(target, 0.0),
        sigma_n=spread(sigma, 0.0),
        alpha=np.where(accepted, spread(alpha, 0.0), 0.0),
        rubber=spread(rubber, 0.0),
        rubber_wxyz=spread(rubber_q, (1.0, 0.0, 0.0, 0.0)),
        status=np.where(accepted, spread(geo, 0), flags).astype(np.uint8),
        window_count=spread(count, 0),
    )


#: With engine="auto", recordings at least this long use the compiled engine.
AUTO_COMPILED_MIN = 100_000


def compiled_available() -> bool:
    """True if the compiled engine (numba) can be used."""
    return importlib.util.find_spec("numba") is not None


def _use_compiled(engine: str, n: int) -> bool:
    if engine == "numpy":
        return False
    if engine == "compiled":
        if not compiled_available():
            raise ConfigError(
                "engine='compiled' needs numba: pip install 'adaptive-autonomy[fast]'"
            )
        return True
    if engine == "auto":
        return n >= AUTO_COMPILED_MIN and compiled_available()
    raise ConfigError(f"unknown engine {engine!r}; valid engines: 'auto', 'numpy', 'compiled'")
