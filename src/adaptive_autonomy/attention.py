"""Attention: a confidence that reacts fast and recovers carefully (the ``gaze`` and
filter options of :class:`~adaptive_autonomy.config.InferenceConfig`; the thesis's
formula stays the default). docs/method.md, "Attention", states each equation.

Three parts, each a named option:

- **Gaze on the work** (``confidence="gaze"`` or ``"both"``): the angle theta between
  the head's forward ray and the direction from the head to the interaction proxy. A
  person working looks where the hand works (Land and Hayhoe: the eyes lead the hand to
  its target, a few tens of degrees at most); a person who turns to a distractor looks
  away from the hand. With ``gaze_ray_m``, theta is the smaller of that angle and the
  angle to the point of the proxy's ray (within ``gaze_ray_m`` of the proxy) nearest the
  head's ray: looking where the hand points (the goal, which the eyes reach before the
  hand) counts as on the work too. The score is a logistic of theta around
  ``gaze_cone_deg``, with a lead: what theta grew over the last ``gaze_lead_s`` is added
  ``gaze_lead_gain`` times (a head turning away is caught before it has turned far; a
  quick shift of a few degrees between points of the work adds only those few degrees).
  With ``gaze_lead_noise`` k > 0, only what the growth exceeds k times its running RMS
  (the tracker's jitter and the small shifts of the work) is added. With
  ``gaze_lead_adapt``, the lead follows the head tracker's own jitter, read from the
  second differences of the head's direction as it streams: counted whole on a quiet
  tracker, beyond twice the RMS on a noisy one, and not at all on a very noisy one. With
  ``gaze_lead_wander`` as well, the noise it follows also counts the head's wander over
  the lead's span, read from second differences half the span apart: a tracker that
  smooths its noise reads quiet from one sample to the next while its ray wanders by
  degrees over the span, which the lead would read as turns. With
  ``gaze_return_deg``, once the score has fallen below 0.5 it is 0 while the head is
  further than that angle from where it turned from, until it is back (a distractor
  near the work, inside the cone, stays caught).
- **Attack and release** (``release_s > 0``): the confidence drops at once to a lower
  score, and rises toward a higher one only after the score has stayed up for
  ``hold_s``, with time constant ``release_s`` (hysteresis: a glance back does not
  restore full speed at once).
- **The trusted target** (``trust_alpha > 0``): while the confidence is below
  ``trust_alpha`` the rubber target is pulled toward the last inferred target that was
  trusted (as of ``gaze_lead_s`` before, so that the start of a turn, before the
  confidence has fallen, does not count), not toward where the head now points.
- **Still hand** (``still_mps > 0``): while the confidence is at or above
  ``trust_alpha``, the pull toward the inferred target is scaled by the proxy's speed
  over ``gaze_lead_s``, full from ``still_mps`` up: while the hand moves the arm is
  pulled ahead toward where the operator looks, and once the hand rests (placing the
  gripper) the arm goes where the hand holds the proxy. The trusted target is this
  scaled one, so a look away does not move the arm back to the full pull. A head ray
  misses a target by a few degrees (the eyes make the last of a gaze shift), which
  would otherwise hold the gripper centimetres off the proxy at the end of every reach.
- **Where the rays agree** (``agree_m > 0``): the pull is also scaled by
  erf(agree_m / d), d the distance between the head's and the proxy's lines.
- **Above the surface** (``surface`` > -inf): the pull toward an inferred target below
  the work surface also fades linearly with its depth, to nothing ``SURFACE_FADE_M``
  down.
- **Ahead of the hand** (``ahead``): while the confidence is at or above
  ``trust_alpha``, the target the rubber target is computed toward (the trusted one,
  with ``trust_alpha``) loses its part behind the proxy along the proxy's motion over
  ``gaze_lead_s``: no pull back against the moving hand.

One :class:`AttentionFilter` step serves the streaming form and the batch form alike,
so both give the same numbers.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from .capped import JITTER_CAP, JITTER_FLOOR, capped_mean
from .geometry import PARALLEL_TOL
from .native import mypyc_attr

#: The confidence below which an operator counts as not attending (the filter's hold,
#: the study's detection threshold).
LOW = 0.5
#: ``gaze_lead_noise``'s running RMS of the lead's growth: its time constant [s], the
#: most one sample's growth counts in it (this many times the RMS), and its start and
#: the least that cap is [rad] (the RMS itself may fall below: a quiet tracker).
NOISE_TAU_S = 2.0
NOISE_CAP = 3.0
NOISE_FLOOR = math.radians(1.0)
#: ``gaze_lead_adapt``: the head's jitter is read from the second differences of its
#: forward direction over consecutive accepted samples, whose length for white noise of
#: sd s per axis is Rayleigh with scale sqrt(6) s, so of mean sqrt(6) sqrt(pi / 2) s
#: (``JITTER_MEAN``); a running mean with ``NOISE_TAU_S``'s time constant (the mean of
#: all so far while they are fewer than that), each sample counting at most
#: ``JITTER_CAP`` times the estimate (or ``JITTER_FLOOR``, if that is more), so that a
#: turn's own curvature moves it little. Then k is ``ADAPT_K`` times the estimate's ramp
#: over ``ADAPT_K_DEG`` (below it, 0: the whole lead, as without the option), and the
#: lead's gain is scaled by 1 minus its ramp over ``ADAPT_OFF_DEG`` [deg a sample].
JITTER_MEAN = math.sqrt(6.0) * math.sqrt(math.pi / 2.0)
ADAPT_K = 2.0
ADAPT_K_DEG = (1.5, 2.5)
ADAPT_OFF_DEG = (3.5, 4.5)
_K_LO, _K_HI = math.radians(ADAPT_K_DEG[0]), math.radians(ADAPT_K_DEG[1])
_OFF_LO, _OFF_HI = math.radians(ADAPT_OFF_DEG[0]), math.radians(ADAPT_OFF_DEG[1])
#: ``gaze_lead_wander``: the head's wander w is read as the jitter j is, but from second
#: differences of its direction half the lead's span apart (the sample at or before half
#: the span back, and the one at or before the whole span back, weighted for uneven
#: steps), each scaled by its weights' norm and ``RAYLEIGH_MEAN`` so that white noise of
#: sd s a sample reads s at either lag. Noise that a tracker has smoothed reads more at
#: the longer lag. The lead's growth (two samples a span apart) carries white noise of s
#: as sqrt(2) s, and noise smoothed with a time constant of the span itself (the
#: smoothing whose wander the lead reads most: a longer one moves less over the span, a
#: shorter one is nearly white) as sqrt(2 (1 - e^-1)) s, which reads as w = sqrt((6 - 8
#: e^-1/2 + 2 e^-1) / 6) s: per unit of w, ``WANDER_GAIN2`` ** 0.5 = 1.42 times white's.
#: So j counts as white noise, what w reads beyond it as smoothed, and the lead follows
#: the white noise its growth carries as much as both do: sqrt(j^2 + WANDER_GAIN2 (w^2 -
#: j^2)) (j alone where w is no more than j).
RAYLEIGH_MEAN = math.sqrt(math.pi / 2.0)
WANDER_GAIN2 = (1.0 - math.exp(-1.0)) * 6.0 / (6.0 - 8.0 * math.exp(-0.5) + 2.0 * math.exp(-1.0))
#: The same constants in one array, for the compiled engine: JITTER_MEAN, JITTER_CAP,
#: JITTER_FLOOR, ADAPT_K, the two ramps' ends in radians, RAYLEIGH_MEAN and WANDER_GAIN2.
ADAPT_CONSTANTS = (
    JITTER_MEAN, JITTER_CAP, JITTER_FLOOR, ADAPT_K, _K_LO, _K_HI, _OFF_LO, _OFF_HI,
    RAYLEIGH_MEAN, WANDER_GAIN2,
)  # fmt: skip
#: ``surface``: how far below the work surface an inferred target still pulls the arm at
#: all, [m] (the pull fades linearly from the surface down to here). A cup's centre
#: stands a few centimetres over the table, and the inferred target scatters by about as
#: much; rays that meet a hand's length under the table meet at nothing.
SURFACE_FADE_M = 0.1


@dataclass(frozen=True, slots=True)
class AttentionParams:
    """The attention options of an InferenceConfig, in radians and seconds."""

    gaze: bool
    thesis: bool
    cone: float
    softness: float
    lead_s: float
    release_s: float
    hold_s: float
    trust_alpha: float
    still_mps: float = 0.0
    lead_gain: float = 1.0
    ray_m: float = 0.0
    lead_noise: float = 0.0
    agree_m: float = 0.0
    surface: float = -math.inf
    ret: float = 0.0
    adapt: bool = False
    wander: bool = False
    gripper: bool = False
    ahead: bool = False

    @property
    def plain(self) -> bool:
        """True when nothing here changes the thesis's output."""
        return (
            self.thesis and not self.gaze and self.release_s == 0.0 and self.trust_alpha == 0.0
            and self.still_mps == 0.0 and self.agree_m == 0.0 and self.surface == -math.inf
            and not self.ahead
        )  # fmt: skip


def gaze_angle(
    hx: float, hy: float, hz: float, vh: tuple[float, float, float], px: float, py: float,
    pz: float,
) -> float:  # fmt: skip
    """The angle between the head's unit forward ``vh`` and the direction from the head
    (hx, hy, hz) to the proxy (px, py, pz), [rad] in [0, pi]; 0 when they coincide."""
    ux, uy, uz = px - hx, py - hy, pz - hz
    cx = vh[1] * uz - vh[2] * uy
    cy = vh[2] * ux - vh[0] * uz
    cz = vh[0] * uy - vh[1] * ux
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), vh[0] * ux + vh[1] * uy + vh[2] * uz)


def work_angle(
    hx: float, hy: float, hz: float, vh: tuple[float, float, float], px: float, py: float,
    pz: float, vp: tuple[float, float, float], along: float, ray_m: float,
) -> float:  # fmt: skip
    """The gaze angle the attention filter scores, [rad]: to the proxy (px, py, pz),
    or, with ``ray_m`` > 0, the smaller of that and the angle to the point of the
    proxy's unit forward ray ``vp`` at ``along`` (the closest points' parameter on it,
    clamped to within ``ray_m`` of the proxy)."""
    theta = gaze_angle(hx, hy, hz, vh, px, py, pz)
    if ray_m > 0.0:
        u = min(max(along, -ray_m), ray_m)
        qx, qy, qz = px + u * vp[0], py + u * vp[1], pz + u * vp[2]
        theta = min(theta, gaze_angle(hx, hy, hz, vh, qx, qy, qz))
    return theta


def gripper_angle(
    hx: float, hy: float, hz: float, vh: tuple[float, float, float], gripper: Any, lim: float
) -> float:
    """``gaze_gripper``'s angle between the head's unit forward ``vh`` and the direction
    from the head (hx, hy, hz) to the gripper, (x, y, z) [m], [rad]; NaN for a gripper
    that is not three finite numbers within ``lim`` [m] of the origin (not known)."""
    try:
        gx, gy, gz = gripper
        gx, gy, gz = float(gx), float(gy), float(gz)
    except (TypeError, ValueError):
        return math.nan
    if not (abs(gx) <= lim and abs(gy) <= lim and abs(gz) <= lim):  # (NaN too)
        return math.nan
    return gaze_angle(hx, hy, hz, vh, gx, gy, gz)


def ramp(x: float, lo: float, hi: float) -> float:
    """0 at or below ``lo``, 1 at or above ``hi``, linear between."""
    return 0.0 if x <= lo else 1.0 if x >= hi else (x - lo) / (hi - lo)


def adapted_lead(jitter: float, lead_noise: float, lead_gain: float) -> tuple[float, float]:
    """``gaze_lead_adapt``'s (k, gain) for a head jitter ``jitter`` [rad a sample]: k at
    least ``lead_noise``, ``ADAPT_K`` over ``ADAPT_K_DEG``; the gain ``lead_gain``, fading
    to 0 over ``ADAPT_OFF_DEG``."""
    k = ADAPT_K * ramp(jitter, _K_LO, _K_HI)
    off = ramp(jitter, _OFF_LO, _OFF_HI)
    return (k if k > lead_noise else lead_noise), (
        lead_gain * (1.0 - off) if off > 0.0 else lead_gain
    )


def lead_noise_read(jitter: float, wander: float) -> float:
    """``gaze_lead_wander``'s noise for the lead to follow, from the head's ``jitter``
    and ``wander`` [rad a sample]: sqrt(j^2 + WANDER_GAIN2 (w^2 - j^2)), j where w <= j."""
    extra = wander * wander - jitter * jitter
    if extra <= 0.0:
        return jitter
    return math.sqrt(jitter * jitter + WANDER_GAIN2 * extra)


def gaze_score(theta: float, cone: float, softness: float) -> float:
    """The logistic score of a gaze angle: 1 well inside the cone, 0 well outside, 0.5 on
    its edge [rad]."""
    x = (theta - cone) / softness
    if x > 700.0:
        return 0.0
    return 1.0 / (1.0 + math.exp(x))


@mypyc_attr(serializable=True)  # (a compiled build pickles and copies it too)
class AttentionFilter:
    """The attention state of one stream: the last angle, the filtered confidence, the
    trusted target."""

    __slots__ = (
        "_alpha", "_away_from", "_half", "_high_since", "_jitter", "_jitter_n", "_kept",
        "_last_raw", "_moved", "_noise2", "_out", "_p", "_proxies", "_recent", "_seen", "_t",
        "_trusted", "_v1", "_v2", "_wander", "_wander_n",
    )  # fmt: skip

    def __init__(self, params: AttentionParams):
        self._p = params
        self.reset()

    def reset(self) -> None:
        """Forget the stream."""
        self._t = -math.inf
        # (t, the angle to the work, to the gripper, the smaller of the two) of the lead's span
        self._recent: deque[tuple[float, float, float, float]] = deque()
        self._alpha = math.nan
        self._high_since = -math.inf
        self._trusted: tuple[float, float, float] | None = None
        self._kept: deque[tuple[float, tuple[float, float, float]]] = deque()
        self._last_raw = math.nan
        self._proxies: deque[tuple[float, float, float, float]] = deque()
        self._moved = (0.0, 0.0, 0.0)  # the proxy's displacement over gaze_lead_s
        self._noise2 = NOISE_FLOOR * NOISE_FLOOR  # the lead growth's mean square
        self._away_from = math.nan  # with ``ret``: the angle the head turned away from
        self._out = False  # ... and whether it has been further from it than ``ret`` since
        self._jitter = 0.0  # with ``adapt``: the head's jitter, [rad a sample]
        self._jitter_n = 0  # ... from this many second differences
        self._v1: tuple[float, float, float] | None = None  # the last two head directions
        self._v2: tuple[float, float, float] | None = None
        self._seen: deque[tuple[float, float, float, float]] = deque()  # with ``wander``
        self._wander = 0.0  # ... the head's wander, [rad a sample]
        self._wander_n = 0  # ... from this many second differences
        self._half = 0  # ... and the index in ``_seen`` of the last at or before half a span

    @property
    def jitter(self) -> float:
        """With ``gaze_lead_adapt``: the head tracker's jitter read so far, [rad a
        sample] (0 before three accepted samples)."""
        return self._jitter

    @property
    def wander(self) -> float:
        """With ``gaze_lead_wander``: the head's wander read so far, [rad a sample] (0
        before a lead's span of accepted samples)."""
        return self._wander

    def step(
        self,
        t: float,
        theta: float,
        thesis_alpha: float,
        target: tuple[float, float, float],
        proxy: tuple[float, float, float] = (0.0, 0.0, 0.0),
        distance: float = 0.0,
        head: tuple[float, float, float] | None = None,
        grip_theta: float = math.nan,
    ) -> tuple[float, float, tuple[float, float, float]]:
        """One accepted sample: (alpha, the raw score before filtering, the target the
        rubber target heads for).

        Args:
            t: The sample's time, [s] (increasing).
            theta: The gaze angle, [rad].
            thesis_alpha: The thesis's ``erf(d0/d) * erf(s0/sigma_n)``.
            target: The inferred target (the window's mean), [m].
            proxy: The proxy's position, [m] (used with ``still_mps``).
            distance: The distance between the head's and the proxy's lines, [m] (used
                with ``agree_m``; 0 counts as meeting).
            head: The head's unit forward direction (used with ``adapt``).
            grip_theta: The angle between the head's ray and the gripper, [rad], or NaN
                (not known; always without ``gaze_gripper``).
        """
        p = self._p
        dt = t - self._t
        raw = thesis_alpha if p.thesis else 1.0
        if p.gaze:
            recent = self._recent
            while recent and recent[0][0] < t - p.lead_s:
                recent.popleft()
            # ``seen``: the angle to the work or to the gripper, whichever is smaller.
            seen = grip_theta if grip_theta < theta else theta  # (NaN: theta)
            if recent:
                _, old, old_grip, old_seen = recent[0]
                grown, grip_grown, moving = theta - old, grip_theta - old_grip, seen - old_seen
            else:
                grown = grip_grown = moving = 0.0
            recent.append((t, theta, grip_theta, seen))
            k, gain = p.lead_noise, p.lead_gain
            if k > 0.0 or p.adapt:
                decay = 1.0 - math.exp(-dt / NOISE_TAU_S)  # (both running means' weight)
                if p.adapt:
                    if head is not None:
                        self._read_jitter(head, decay)
                        if p.wander:
                            self._read_wander(t, head, decay)
                    noise = self._jitter
                    if p.wander:
                        noise = lead_noise_read(noise, self._wander)
                    if noise > _K_LO:  # (below, the lead as set)
                        k, gain = adapted_lead(noise, k, gain)
                if k > 0.0 and grip_theta == grip_theta:
                    grip_grown -= k * math.sqrt(self._noise2)  # (the RMS before this sample)
                grown = self._beyond_noise(grown, dt, k, decay)
            ahead = theta + gain * grown if grown > 0.0 else theta
            if grip_theta == grip_theta:  # each angle led apart: a shift to the gripper
                # shrinks its own, so it is not read as a turn away
                grip_ahead = grip_theta + gain * grip_grown if grip_grown > 0.0 else grip_theta
                if grip_ahead < ahead:
                    ahead = grip_ahead
            score = gaze_score(ahead, p.cone, p.softness)
            if p.ret > 0.0:
                base = self._away_from
                if base == base:  # away: until the head is back near where it turned from
                    if seen > base + p.ret:
                        self._out, score = True, 0.0
                    elif self._out or (score >= LOW and moving <= 0.0):
                        # back; or a shift too small to go that far, over
                        self._away_from, self._out = math.nan, False
                elif score < LOW:
                    self._away_from = min(a[3] for a in recent)
            raw *= score
        self._t, self._last_raw = t, raw
        alpha = raw
        if p.release_s > 0.0:
            prev = self._alpha
            if raw < LOW:
                self._high_since = math.inf
            elif self._high_since == math.inf or self._high_since == -math.inf:
                self._high_since = t
            if prev == prev and raw > prev:  # rising: hold, then follow the release ramp
                if t - self._high_since < p.hold_s:
                    alpha = prev
                else:
                    alpha = prev + (raw - prev) * (1.0 - math.exp(-dt / p.release_s))
        self._alpha = alpha
        if p.still_mps > 0.0 or p.agree_m > 0.0 or p.surface > -math.inf or p.ahead:
            # (_motion also keeps the proxy's displacement, for ``ahead``; 1 without still_mps)
            w = self._motion(t, proxy) if p.still_mps > 0.0 or p.ahead else 1.0
            if p.agree_m > 0.0 and distance > 0.0:
                w *= math.erf(p.agree_m / distance)
            if target[2] < p.surface:
                w *= max(0.0, 1.0 - (p.surface - target[2]) / SURFACE_FADE_M)
            if alpha >= p.trust_alpha:
                px, py, pz = proxy
                ex, ey, ez = target[0] - px, target[1] - py, target[2] - pz
                target = (px + w * ex, py + w * ey, pz + w * ez)
        if p.trust_alpha > 0.0:
            if alpha >= p.trust_alpha or self._trusted is None:
                # Trusted: the target of gaze_lead_s ago, so that the start of a turn
                # (before alpha has fallen) does not drag it along.
                kept = self._kept
                kept.append((t, target))
                while kept[0][0] < t - p.lead_s:
                    kept.popleft()
                self._trusted = kept[0][1]
            target = self._trusted
        if p.ahead and alpha >= p.trust_alpha:
            target = self._ahead(target, proxy)
        return alpha, raw, target

    def _ahead(
        self, target: tuple[float, float, float], proxy: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """``ahead``: ``target`` without its part behind the proxy along the proxy's
        motion over ``gaze_lead_s``: no pull back against the moving hand."""
        px, py, pz = proxy
        ex, ey, ez = target[0] - px, target[1] - py, target[2] - pz
        mx, my, mz = self._moved
        dot = ex * mx + ey * my + ez * mz
        if not dot < 0.0:
            return target
        r = dot / (mx * mx + my * my + mz * mz)
        return (px + (ex - r * mx), py + (ey - r * my), pz + (ez - r * mz))

    def _beyond_noise(self, grown: float, dt: float, k: float, decay: float) -> float:
        """What the lead's growth exceeds ``k`` times its running RMS (the RMS before
        this sample; with k 0, the growth itself); then this sample's growth, capped,
        joins the RMS with weight ``decay``."""
        nu2 = self._noise2
        if dt < math.inf:  # (the first sample has no growth)
            floor2 = NOISE_FLOOR * NOISE_FLOOR
            cap = NOISE_CAP * NOISE_CAP * nu2
            sq = min(grown * grown, cap if cap > floor2 else floor2)
            self._noise2 = nu2 + (sq - nu2) * decay
        return grown - k * math.sqrt(nu2) if k > 0.0 else grown

    def _read_jitter(self, v: tuple[float, float, float], decay: float) -> None:
        """``adapt``: the second difference of the head's direction joins the jitter's
        running mean (capped; weight ``decay``, or 1/n while that is more); ``v``
        becomes the last direction."""
        v1, v2 = self._v1, self._v2
        if v2 is not None:  # (and so v1)
            x, y, z = v
            x1, y1, z1 = v1  # type: ignore[misc]
            x2, y2, z2 = v2
            dx = (x - 2.0 * x1) + x2
            dy = (y - 2.0 * y1) + y2
            dz = (z - 2.0 * z1) + z2
            s = math.sqrt(dx * dx + dy * dy + dz * dz) / JITTER_MEAN
            self._jitter, self._jitter_n = capped_mean(self._jitter, self._jitter_n, s, decay)
        self._v2, self._v1 = v1, v

    def _read_wander(self, t: float, v: tuple[float, float, float], decay: float) -> None:
        """``wander``: ``v`` at ``t`` joins the span's directions; once they reach a lead's
        span back, the second difference between v, the latest direction at or before half
        the span back (a) and the latest at or before the whole span back (b) joins the
        wander's running mean as the jitter's does: (v - a) - (a - b) r, r the ratio of
        their steps, over its weights' norm sqrt(1 + (1 + r)^2 + r^2) and RAYLEIGH_MEAN."""
        span = self._p.lead_s
        seen = self._seen
        seen.append((t, v[0], v[1], v[2]))
        back = t - span
        ia = self._half  # where a was: it only moves on, as t does
        while len(seen) > 1 and seen[1][0] <= back:
            seen.popleft()
            ia -= 1
        if ia < 0:
            ia = 0
        tb, bx, by, bz = seen[0]
        if tb <= back:
            half = t - 0.5 * span
            last = len(seen) - 1
            while ia < last and seen[ia + 1][0] <= half:
                ia += 1
        self._half = ia
        ta, ax, ay, az = seen[ia]
        if tb > back or ta <= tb or ta >= t:  # (not a span yet; or no sample between)
            return
        r = (t - ta) / (ta - tb)
        dx = (v[0] - ax) - (ax - bx) * r
        dy = (v[1] - ay) - (ay - by) * r
        dz = (v[2] - az) - (az - bz) * r
        norm = math.sqrt(1.0 + (1.0 + r) * (1.0 + r) + r * r) * RAYLEIGH_MEAN
        s = math.sqrt(dx * dx + dy * dy + dz * dz) / norm
        self._wander, self._wander_n = capped_mean(self._wander, self._wander_n, s, decay)

    def _motion(self, t: float, proxy: tuple[float, float, float]) -> float:
        """How much the proxy moves: its speed over ``gaze_lead_s`` over ``still_mps``,
        at most 1 (1 for the first sample, and without ``still_mps``); its displacement
        over that span is kept for ``ahead``."""
        p = self._p
        seen = self._proxies
        seen.append((t, proxy[0], proxy[1], proxy[2]))
        while seen[0][0] < t - p.lead_s:
            seen.popleft()
        t0, x0, y0, z0 = seen[0]
        if t <= t0:
            self._moved = (0.0, 0.0, 0.0)
            return 1.0
        dx, dy, dz = proxy[0] - x0, proxy[1] - y0, proxy[2] - z0
        self._moved = (dx, dy, dz)
        if p.still_mps <= 0.0:
            return 1.0
        speed = math.sqrt(dx * dx + dy * dy + dz * dz) / (t - t0)
        return min(1.0, speed / p.still_mps)


def filter_batch(
    params: AttentionParams,
    axis: tuple[float, float, float],
    t: Any,
    head_pos: Any,
    head_wxyz: Any,
    proxy_pos: Any,
    target: Any,
    alpha: Any,
    rubber: Any,
    accepted: Any,
    proxy_wxyz: Any = None,
    rays: bool = False,
    parallel_tol: float = PARALLEL_TOL,
    distance: Any = None,
    gripper_pos: Any = None,
    max_abs: float = math.inf,
) -> tuple[Any, Any]:
    """The attention pass of :func:`~adaptive_autonomy.batch.infer_batch`: (alpha,
    rubber) after it. The very scalar steps of the streaming form, sample by sample
    (the pass carries state), so that the two agree to the last bit; rejected samples
    keep alpha 0 and carry the last rubber target.

    Args:
        t, head_pos, head_wxyz, proxy_pos: The input, shapes (N,), (N, 3), (N, 4), (N, 3).
        target, alpha, rubber: The thesis's estimates, shapes (N, 3), (N,), (N, 3).
        accepted: Which samples were accepted, shape (N,).
        proxy_wxyz, rays, parallel_tol: The proxy's quaternions, shape (N, 4), and the
            lines' options, for ``params.ray_m`` (the angle to the proxy ray's closest
            point, found as the streaming form finds it).
        distance: The lines' distance d per sample, shape (N,), for ``params.agree_m``.
        gripper_pos: The gripper's position per sample, shape (N, 3) (a row that is not
            finite: not known), for ``params.gripper``; None: not known at all.
        max_abs: A gripper coordinate larger than this in magnitude counts as not
            known (the config's ``max_abs_position``).
    """
    from .geometry import closest_scalar, forward_scalar
    from .quaternion import unit_quaternion

    ray_m = params.ray_m
    if ray_m > 0.0 and proxy_wxyz is None:
        raise ValueError("the ray's gaze angle needs proxy_wxyz")
    pq = proxy_wxyz.tolist() if ray_m > 0.0 else None
    if params.agree_m > 0.0 and distance is None:
        raise ValueError("the pull's agreement needs the lines' distance")
    dd = distance.tolist() if params.agree_m > 0.0 else None
    gp = gripper_pos.tolist() if params.gripper and gripper_pos is not None else None

    out_alpha = alpha.copy()
    out_rubber = rubber.copy()
    f = AttentionFilter(params)
    ts, hp, hq = t.tolist(), head_pos.tolist(), head_wxyz.tolist()
    pp, tg, al = proxy_pos.tolist(), target.tolist(), alpha.tolist()
    last: list[float] | None = None
    for i, ok in enumerate(accepted.tolist()):
        if not ok:
            if last is not None:
                out_rubber[i] = last
            continue
        q = unit_quaternion(*hq[i])
        assert q is not None  # an accepted sample has a valid head
        vh = forward_scalar(q[0], q[1], q[2], q[3], axis)
        (hx, hy, hz), (px, py, pz) = hp[i], pp[i]
        if pq is not None:
            qp = unit_quaternion(*pq[i])
            assert qp is not None  # an accepted sample has a valid proxy
            vp = forward_scalar(qp[0], qp[1], qp[2], qp[3], axis)
            u = closest_scalar((hx, hy, hz), vh, (px, py, pz), vp, rays, parallel_tol)[1]
            theta = work_angle(hx, hy, hz, vh, px, py, pz, vp, u, ray_m)
        else:
            theta = gaze_angle(hx, hy, hz, vh, px, py, pz)
        a, _, (gx, gy, gz) = f.step(
            ts[i], theta, al[i], (tg[i][0], tg[i][1], tg[i][2]), (px, py, pz),
            dd[i] if dd is not None else 0.0, vh,
            math.nan if gp is None else gripper_angle(hx, hy, hz, vh, gp[i], max_abs),
        )  # fmt: skip
        rx, ry, rz = gx - px, gy - py, gz - pz
        d_i = math.sqrt(rx * rx + ry * ry + rz * rz)
        k = math.atan(d_i) / math.pi / d_i if d_i > 0.0 else 0.0
        last = [px + k * rx, py + k * ry, pz + k * rz]
        out_alpha[i] = a
        out_rubber[i] = last
    return out_alpha, out_rubber
