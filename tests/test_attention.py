"""The attention options (docs/method.md, "Attention"): hand-made traces for each, the
presets, and the streaming and batch forms agreeing."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from adaptive_autonomy import HeadHandInference, InferenceConfig, Pose, infer_batch
from adaptive_autonomy.batch import compiled_available
from adaptive_autonomy.errors import ConfigError, InputShapeError
from adaptive_autonomy.quaternion import look_rotation, quat_from_axis_angle, quat_multiply

HEAD = np.array([-0.3, -0.7, 0.85])
CUP = np.array([0.8, 0.25, 0.1])
START = np.array([0.5, 0.0, 0.35])
RATE = 90.0
RECOMMENDED = InferenceConfig.preset("recommended")


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def reach(seconds: float, turn_at: float | None = None, turn_s: float = 0.3,
          back_at: float | None = None, seed: int = 0, reach_s: float = 3.0,
          noise_deg: float = 0.6, yaw_deg: float = 90.0, yaw_of=None):  # fmt: skip
    """A focused reach toward the cup in ``reach_s`` (the head on the cup, with
    ``noise_deg`` of noise); with ``turn_at``, the head yaws ``yaw_deg`` away in
    ``turn_s`` (min-jerk) and, with ``back_at``, turns back the same way; ``yaw_of(t)``
    [deg], if given, is the head's yaw away from the cup instead."""
    rng = np.random.default_rng(seed)
    n = round(seconds * RATE)
    t = np.arange(n) / RATE
    hand = START + (CUP - START) * np.array([_min_jerk(x / reach_s) for x in t])[:, None]
    aim = look_rotation(CUP - START)
    proxy_q = np.tile(aim, (n, 1))
    look = look_rotation(CUP - HEAD)
    head_q = np.empty((n, 4))
    for i, ti in enumerate(t):
        yaw = 0.0
        if turn_at is not None:
            yaw = math.radians(yaw_deg) * _min_jerk((ti - turn_at) / turn_s)
            if back_at is not None and ti >= back_at:
                yaw = math.radians(yaw_deg) * (1 - _min_jerk((ti - back_at) / turn_s))
        if yaw_of is not None:
            yaw = math.radians(yaw_of(ti))
        noise = quat_from_axis_angle(rng.normal(size=3), math.radians(noise_deg) * rng.normal())
        turn = quat_from_axis_angle((0.0, 0.0, 1.0), yaw)
        head_q[i] = quat_multiply(quat_multiply(turn, look), noise)
    return t, np.tile(HEAD, (n, 1)), head_q, hand, proxy_q


def stream(cfg, t, hp, hq, pp, pq):
    inf = HeadHandInference(cfg)
    return [inf.update(t[i], Pose(hp[i], hq[i]), Pose(pp[i], pq[i])) for i in range(len(t))]


def test_a_steady_focused_reach_keeps_alpha_at_or_above_0_9():
    est = stream(RECOMMENDED, *reach(4.0))
    alpha = np.array([e.alpha for e in est])
    assert alpha.min() >= 0.9, alpha.min()


@pytest.mark.parametrize("seed", range(5))
def test_a_90_degree_head_turn_in_0_3_s_drops_alpha_below_0_5_within_0_1_s(seed):
    """docs/method.md states it: within 0.1 s of the turn's start (at 90 Hz), a sample
    sooner than with the growth added once (``gaze_lead_gain`` 1)."""
    t, *rest = reach(4.0, turn_at=1.5, seed=seed)
    alpha = np.array([e.alpha for e in stream(RECOMMENDED, t, *rest)])
    first = t[np.flatnonzero((t >= 1.5) & (alpha < 0.5))[0]]
    assert first - 1.5 <= 0.1 + 1e-9
    once = replace(RECOMMENDED, gaze_lead_gain=1.0)
    alpha_once = np.array([e.alpha for e in stream(once, t, *rest)])
    assert t[np.flatnonzero((t >= 1.5) & (alpha_once < 0.5))[0]] > first
    assert alpha[t < 1.5].min() >= 0.9  # no alarm before it
    thesis = np.array([e.alpha for e in stream(InferenceConfig(), t, *rest)])
    assert thesis[(t > 1.5) & (t < 2.0)].min() > 0.9  # the thesis's 1 m scales never fall


@pytest.mark.parametrize("seed", range(3))
def test_the_lead_beyond_the_trackers_noise_still_catches_a_turn_at_once(seed):
    """With ``gaze_lead_noise`` the same 90 deg turn drops alpha below 0.5 within a
    sample of the growth's whole lead (0.6 deg of tracker noise)."""
    t, *rest = reach(4.0, turn_at=1.5, seed=seed)
    cfg = replace(RECOMMENDED, gaze_lead_noise=2.0)
    alpha = np.array([e.alpha for e in stream(cfg, t, *rest)])
    first = t[np.flatnonzero((t >= 1.5) & (alpha < 0.5))[0]]
    assert first - 1.5 <= 0.1 + 1 / RATE + 1e-9
    assert alpha[t < 1.5].min() >= 0.9


WHOLE = replace(RECOMMENDED, gaze_lead_adapt=False)  # the lead counted whole, always


def test_the_lead_beyond_the_trackers_noise_is_not_fooled_by_its_jitter():
    """A head tracker with 6 deg of noise a sample: the whole lead reads its jitter as
    turns and alarms on a focused reach; counting only what exceeds twice its running
    RMS, it (almost) never does."""
    cfg = replace(WHOLE, gaze_lead_noise=2.0)
    plain, spared = [], []
    for seed in range(5):
        args = reach(8.0, seed=seed, noise_deg=6.0)
        plain.append(np.mean([e.alpha < 0.5 for e in stream(WHOLE, *args)]))
        spared.append(np.mean([e.alpha < 0.5 for e in stream(cfg, *args)]))
    assert np.mean(plain) > 0.05  # the jitter alone sets off the whole lead
    assert np.mean(spared) < 0.02 and np.mean(spared) < np.mean(plain) / 5


def _jitter_read(cfg, *args) -> float:
    inf = HeadHandInference(cfg)
    for i in range(len(args[0])):
        inf.update(args[0][i], Pose(args[1][i], args[2][i]), Pose(args[3][i], args[4][i]))
    return math.degrees(inf._attention.jitter)


@pytest.mark.parametrize("sd", [0.3, 1.0, 2.0, 4.0, 6.0])
def test_the_lead_reads_the_trackers_jitter_as_it_streams(sd):
    """``gaze_lead_adapt``'s running estimate: white noise of sd a sample on the head's
    yaw and pitch reads as sd within 15 %, with a 90 deg look away and back in the
    stream (its turns' own curvature barely counts)."""
    from .conftest import jittered_heads

    t, hp, hq, pp, pq = reach(8.0, turn_at=3.0, back_at=5.0, noise_deg=0.0)
    got = _jitter_read(RECOMMENDED, t, hp, jittered_heads(hq, sd, seed=3), pp, pq)
    assert abs(got - sd) <= 0.15 * sd, (sd, got)
    assert _jitter_read(RECOMMENDED, t, hp, hq, pp, pq) < 0.05  # a smooth head: ~0


def _noise_read(cfg, *args) -> tuple[float, float]:
    inf = HeadHandInference(cfg)
    for i in range(len(args[0])):
        inf.update(args[0][i], Pose(args[1][i], args[2][i]), Pose(args[3][i], args[4][i]))
    return math.degrees(inf._attention.jitter), math.degrees(inf._attention.wander)


@pytest.mark.parametrize("sd", [0.3, 1.0, 2.0, 4.0, 6.0])
def test_the_lead_reads_the_heads_wander_over_its_span_as_it_streams(sd):
    """``gaze_lead_wander``'s running estimate, second differences half the lead's span
    apart: white noise of sd a sample reads as sd within 15 % (as the jitter does), with
    a 90 deg look away and back in the stream; the same noise through a tracker's
    low-pass of 0.1 s reads at least 1.8 times what the jitter from one sample to the
    next reads (which the lead alone would have followed)."""
    from adaptive_autonomy.attention import WANDER_GAIN2, lead_noise_read

    from .conftest import jittered_heads, smoothed_heads

    t, hp, hq, pp, pq = reach(8.0, turn_at=3.0, back_at=5.0, noise_deg=0.0)
    _, wander = _noise_read(RECOMMENDED, t, hp, jittered_heads(hq, sd, seed=3), pp, pq)
    assert abs(wander - sd) <= 0.15 * sd, (sd, wander)
    jitter, wander = _noise_read(RECOMMENDED, t, hp, smoothed_heads(hq, t, sd, seed=3), pp, pq)
    assert wander >= 1.8 * jitter, (sd, jitter, wander)
    # the noise the lead follows: the jitter as white, the wander beyond it as smoothed
    got = lead_noise_read(math.radians(jitter), math.radians(wander))
    want = math.sqrt(jitter**2 + WANDER_GAIN2 * (wander**2 - jitter**2))
    assert math.degrees(got) == pytest.approx(want, rel=1e-12)
    assert lead_noise_read(0.02, 0.01) == 0.02  # a wander under the jitter adds nothing
    assert _noise_read(RECOMMENDED, t, hp, hq, pp, pq)[1] < 0.1  # a smooth head: ~0
    assert 1.41 < WANDER_GAIN2**0.5 < 1.42  # docs/method.md's 1.42


def test_a_smoothing_trackers_wander_is_not_read_as_turns():
    """5 deg of head noise through a tracker's low-pass of 0.1 s: each sample lies near
    the last, so the jitter alone reads about 1.3 deg and keeps the lead whole, which
    reads the ray's wander over 0.1 s as turns (focused samples below 0.5). Following the
    wander too, there are none, and a 90 deg turn in 0.3 s still drops alpha below 0.5
    within 0.15 s."""
    from .conftest import smoothed_heads

    jitter_only = replace(RECOMMENDED, gaze_lead_wander=False)
    assert RECOMMENDED.gaze_lead_wander and RECOMMENDED.gaze_lead_adapt
    without, with_, drops = [], [], []
    for seed in range(4):
        t, hp, hq, pp, pq = reach(6.0, turn_at=4.0, noise_deg=0.0, seed=seed)
        args = (t, hp, smoothed_heads(hq, t, 5.0, seed=seed), pp, pq)
        focused = (t > 0.5) & (t < 4.0)
        a = np.array([e.alpha for e in stream(RECOMMENDED, *args)])
        b = np.array([e.alpha for e in stream(jitter_only, *args)])
        with_.append(np.mean(a[focused] < 0.5))
        without.append(np.mean(b[focused] < 0.5))
        drops.append(t[np.flatnonzero((t >= 4.0) & (a < 0.5))[0]] - 4.0)
    assert np.mean(without) > 0.02, without  # the whole lead reads the wander as turns
    assert max(with_) == 0.0, with_
    assert max(drops) <= 0.15 + 1e-9, drops


@pytest.mark.parametrize("seed", range(3))
def test_a_quiet_trackers_lead_is_counted_whole_bit_for_bit(seed):
    """Below 1.5 deg a sample the adapting lead is the whole lead exactly: the same alpha,
    to the bit, as without the option (a headset's turns caught a sample sooner than
    beyond twice the noise)."""
    args = reach(4.0, turn_at=1.5, back_at=2.8, seed=seed)
    assert 0.0 < _jitter_read(RECOMMENDED, *args) < 1.5
    assert [e.floats for e in stream(RECOMMENDED, *args)] == [
        e.floats for e in stream(WHOLE, *args)
    ]


@pytest.mark.parametrize("sd", [4.0, 5.0, 6.0])
def test_a_noisy_trackers_lead_follows_its_jitter_and_still_catches_a_turn(sd):
    """4, 5 and 6 deg a sample (the lead's gain fading, then none): the whole lead's
    false alarms on focused work, after the first 0.5 s the estimate takes to settle, are
    gone, and a 90 deg turn in 0.3 s still drops alpha below 0.5 within 0.2 s."""
    from .conftest import jittered_heads

    whole, adapted, drops = [], [], []
    for seed in range(4):
        t, hp, hq, pp, pq = reach(6.0, turn_at=4.0, noise_deg=0.0, seed=seed)
        args = (t, hp, jittered_heads(hq, sd, seed=seed), pp, pq)
        focused = t < 4.0
        a = np.array([e.alpha for e in stream(RECOMMENDED, *args)])
        w = np.array([e.alpha for e in stream(WHOLE, *args)])
        whole.append(np.mean(w[focused & (t > 0.5)] < 0.5))
        adapted.append(np.mean(a[focused & (t > 0.5)] < 0.5))
        drops.append(t[np.flatnonzero((t >= 4.0) & (a < 0.5))[0]] - 4.0)
    assert np.mean(whole) > 0.01, whole  # the jitter sets off the whole lead
    assert np.mean(adapted) <= 0.01 and np.mean(adapted) < np.mean(whole) / 3, adapted
    assert max(drops) <= 0.2 + 1e-9, drops


def test_recovery_follows_the_documented_ramp():
    """Back from a distraction: alpha stays down until the score has been up for hold_s,
    then closes the gap to the score by 1 - exp(-dt / release_s) per sample."""
    cfg = RECOMMENDED
    t, *rest = reach(5.0, turn_at=1.0, back_at=2.0)
    est = stream(cfg, t, *rest)
    alpha = np.array([e.alpha for e in est])
    inf = HeadHandInference(cfg)  # the raw scores, from the filter's own state
    raw = []
    for i in range(len(t)):
        inf.update(t[i], Pose(rest[0][i], rest[1][i]), Pose(rest[2][i], rest[3][i]))
        raw.append(inf._attention._last_raw)  # type: ignore[union-attr]
    raw = np.array(raw)
    up = np.flatnonzero((t > 2.0) & (raw >= 0.5))[0]  # the score is back
    held = (t >= t[up]) & (t < t[up] + cfg.hold_s - 1e-9)
    assert np.all(alpha[held] <= alpha[up - 1] + 1e-12)  # no rise during the hold
    k = 1 - math.exp(-1 / RATE / cfg.release_s)
    after = np.flatnonzero(t >= t[up] + cfg.hold_s)[:10]
    for i in after:
        if raw[i] > alpha[i - 1]:
            assert alpha[i] == pytest.approx(alpha[i - 1] + (raw[i] - alpha[i - 1]) * k, abs=1e-12)
    assert alpha[-1] > 0.9  # and it does come back


def test_the_rubber_target_does_not_follow_a_turned_away_head():
    """While alpha is low the rubber target heads for the last trusted target: the head
    turns 90 deg, and the target keeps pointing where the work was."""
    t, hp, hq, pp, pq = reach(4.0, turn_at=1.0)
    pp = np.tile(pp[int(1.0 * RATE)], (len(t), 1))  # the hand holds still meanwhile
    est = stream(RECOMMENDED, t, hp, hq, pp, pq)
    plain = stream(
        InferenceConfig(**{**RECOMMENDED.to_dict(), "trust_alpha": 0.0, "still_mps": 0.0}),
        t, hp, hq, pp, pq,
    )  # fmt: skip  # without the rule: the thesis's pull
    before = est[int(1.0 * RATE)].rubber.position  # as the turn starts
    late = [i for i in range(len(t)) if t[i] > 1.6]
    assert all(est[i].alpha < 0.5 for i in late)
    moved = max(np.linalg.norm(est[i].rubber.position - before) for i in late)
    swung = max(np.linalg.norm(plain[i].rubber.position - before) for i in late)
    assert moved < 0.02 and moved < 0.2 * swung  # without the rule it swings with the gaze


def test_a_hand_at_rest_puts_the_arm_on_the_proxy_and_a_moving_one_is_pulled():
    """still_mps: the head ray misses the cup by 5 deg; once the hand rests at the cup
    the rubber target is the proxy, while it moves fast the pull is the thesis's."""
    t, hp, hq, pp, pq = reach(2.5, reach_s=1.2)  # a 0.46 m reach, 0.72 m/s at its peak
    off = quat_from_axis_angle((0.0, 0.0, 1.0), math.radians(5.0))
    hq = np.array([quat_multiply(off, q) for q in hq])
    est = stream(RECOMMENDED, t, hp, hq, pp, pq)
    full = stream(InferenceConfig(**{**RECOMMENDED.to_dict(), "still_mps": 0.0}), t, hp, hq, pp, pq)
    rest = [i for i in range(len(t)) if t[i] > 1.5]  # the reach ended at 1.2 s
    for i in rest:
        np.testing.assert_allclose(est[i].rubber.position, pp[i], atol=1e-12)
    assert min(np.linalg.norm(full[i].rubber.position - pp[i]) for i in rest) > 0.01
    lead = round(RECOMMENDED.gaze_lead_s * RATE)  # the speed over the lead, as the filter
    speed = [np.linalg.norm(pp[i] - pp[max(i - lead, 0)]) / (t[i] - t[max(i - lead, 0)])
             if i else 0.0 for i in range(len(t))]  # fmt: skip
    # Fast now and a lead ago (the rubber target heads for the target of a lead ago).
    quick = [v > RECOMMENDED.still_mps * 1.01 for v in speed]
    fast = [i for i in range(lead + 1, len(t)) if all(quick[i - lead - 1 : i + 1])]
    assert len(fast) > 20  # the middle of the reach
    for i in fast:
        np.testing.assert_allclose(est[i].rubber.position, full[i].rubber.position, atol=1e-12)


def test_a_target_where_the_rays_do_not_meet_pulls_only_as_far_as_they_agree():
    """agreement_m: the head points 15 deg below the cup (its eyes do the rest), so its
    ray passes ~0.2 m from the proxy's; mid-reach (the hand fast) the
    pull toward their midpoint is scaled by erf(agreement_m / d), d each sample's
    distance between the lines: much less than without the option. With the head on the
    cup the rays meet and the pull is nearly whole. (The forms agree exactly:
    tests/test_batch.py.)"""
    t, hp, hq, pp, pq = reach(2.5, reach_s=1.2, noise_deg=0.0)
    down = quat_from_axis_angle((0.0, 1.0, 0.0), math.radians(15.0))
    low = np.array([quat_multiply(q, down) for q in hq])  # nose down, about its own y
    off = replace(RECOMMENDED, agreement_m=0.0)
    lead = round(RECOMMENDED.gaze_lead_s * RATE)
    mid = [i for i in range(len(t)) if 0.45 <= t[i] <= 0.75]  # fast now and a lead ago
    assert RECOMMENDED.agreement_m > 0.0
    for head_q, far in ((low, True), (hq, False)):
        on, full = stream(RECOMMENDED, t, hp, head_q, pp, pq), stream(off, t, hp, head_q, pp, pq)
        for i in mid:
            d = on[i].distance
            pull_on = np.linalg.norm(on[i].rubber.position - pp[i])
            pull_full = np.linalg.norm(full[i].rubber.position - pp[i])
            assert all(e.alpha >= 0.9 for e in on[i - lead : i + 1])  # trusted throughout
            if far:
                assert d > 0.1
                # The target kept a lead ago is scaled toward the proxy of then by that
                # sample's erf(agreement_m / d), about 0.3 here; the rubber target is
                # atan(|g - p|)/pi from the proxy of now.
                w = [math.erf(RECOMMENDED.agreement_m / e.distance) for e in on[i - lead : i + 1]]
                assert max(w) < 0.35 and pull_on < 0.6 * pull_full
            else:
                assert d < 0.02 and pull_on > 0.9 * pull_full


def _aimed_at(point, reach_s=1.2, seconds=2.5):
    """The reach toward the cup with the head's and the proxy's rays both aimed at
    ``point``: they meet there (d near 0)."""
    t, hp, _, pp, _ = reach(seconds, reach_s=reach_s, noise_deg=0.0)
    hq = np.tile(look_rotation(point - HEAD), (len(t), 1))
    pq = np.array([look_rotation(point - p) for p in pp])
    return t, hp, hq, pp, pq


def _along(est, t, pp, lead_s):
    """Each estimate's rubber target's part along the proxy's motion over ``lead_s``
    (its displacement from the oldest sample within it), [m], NaN at rest."""
    out = np.full(len(t), np.nan)
    for i in range(len(t)):
        j = int(np.searchsorted(t, t[i] - lead_s, side="left"))
        m = pp[i] - pp[j]
        if np.linalg.norm(m) > 0:
            out[i] = (est[i].rubber.position - pp[i]) @ (m / np.linalg.norm(m))
    return out


def test_pull_ahead_drops_only_the_pull_back_against_the_moving_hand():
    """The head and the hand both aimed at a point behind the reach's start: the inferred
    target lies behind the moving hand. The recommended preset's rubber target then
    pulls the arm back, against the hand; with ``pull_ahead`` it never does, and every
    rubber target of the option off that lies ahead of the hand (or beside it) is kept
    bit for bit. Aimed past the cup it changes nothing but the pull back that the
    trusted target's lead leaves (the target of gaze_lead_s ago, while the hand moved
    on), and alpha not at all. The preset has the option on."""
    assert RECOMMENDED.pull_ahead
    on, off = RECOMMENDED, replace(RECOMMENDED, pull_ahead=False)
    lead = RECOMMENDED.gaze_lead_s
    for point, behind in ((START + 1.5 * (START - CUP), True), (CUP + 0.5 * (CUP - START), False)):
        t, hp, hq, pp, pq = _aimed_at(point)
        off_est, on_est = stream(off, t, hp, hq, pp, pq), stream(on, t, hp, hq, pp, pq)
        a_off, a_on = _along(off_est, t, pp, lead), _along(on_est, t, pp, lead)
        moving = np.isfinite(a_off)
        assert [e.alpha for e in off_est] == [e.alpha for e in on_est]
        if behind:
            assert np.nanmin(a_off) < -0.01  # a pull back of a centimetre and more
            for engine in ("numpy", "compiled") if compiled_available() else ("numpy",):
                b = infer_batch(t, hp, hq, pp, pq, on, engine=engine)  # the same numbers
                want = [e.rubber.position for e in on_est]
                np.testing.assert_allclose(b.rubber, want, atol=1e-12, rtol=0)
        assert np.nanmin(a_on) > -1e-12  # never back
        ahead = moving & (a_off >= 0.0)
        assert behind or ahead.sum() > 20  # aimed past the cup: mostly ahead
        for i in np.flatnonzero(ahead | ~moving):  # kept: ahead, and at rest
            assert on_est[i].floats == off_est[i].floats
        back = moving & (a_off < -1e-9)
        assert back.any()
        for i in np.flatnonzero(back):  # what is left is the pull across the motion
            m = pp[i] - pp[int(np.searchsorted(t, t[i] - lead, side="left"))]
            m = m / np.linalg.norm(m)
            off_pull = off_est[i].rubber.position - pp[i]
            cross = off_pull - (off_pull @ m) * m
            on_pull = on_est[i].rubber.position - pp[i]
            assert abs(on_pull @ m) < 1e-12
            if np.linalg.norm(cross) > 1e-6:  # the same direction across it
                cos = on_pull @ cross / (np.linalg.norm(on_pull) * np.linalg.norm(cross))
                assert cos > 1 - 1e-9
    # a look away: while alpha is under trust_alpha the held target stays as it was
    t, hp, hq, pp, pq = reach(3.0, turn_at=1.0, reach_s=2.0)
    off_est, on_est = stream(off, t, hp, hq, pp, pq), stream(on, t, hp, hq, pp, pq)
    low = [i for i, e in enumerate(off_est) if e.alpha < RECOMMENDED.trust_alpha]
    assert low and all(on_est[i].floats == off_est[i].floats for i in low)


def test_rays_that_meet_under_the_table_do_not_pull_the_arm_down():
    """surface_z: the head and the proxy both point 0.3 m under the cup, so their rays
    meet under the table's top (z = 0, the preset's surface): they agree, and the gaze is
    on the work, but the pull toward where they meet is gone and the rubber target stays
    with the proxy. 0.05 m under the top, the pull is faded by half; over the top, the
    option changes nothing, to the bit."""
    assert RECOMMENDED.surface_z == 0.0
    no_surface = replace(RECOMMENDED, surface_z=None)
    mid = [i for i in range(round(2.5 * RATE)) if 0.45 <= i / RATE <= 0.75]

    def pulls(depth, cfg):
        args = _aimed_at(CUP - np.array([0.0, 0.0, CUP[2] + depth]))
        est = stream(cfg, *args)
        pp = args[3]
        assert min(est[i].alpha for i in mid) >= 0.9  # on the work, trusted
        return np.array([np.linalg.norm(est[i].rubber.position - pp[i]) for i in mid]), est

    deep, est = pulls(0.3, RECOMMENDED)
    assert max(est[i].target[2] for i in mid) < -0.25 and max(e.distance for e in est) < 0.01
    deep_full, _ = pulls(0.3, no_surface)
    assert deep_full.min() > 0.1
    # What is left is the trusted target's lead: it is the proxy of up to gaze_lead_s
    # ago, and the rubber target goes atan(|g - p|) / pi <= |g - p| / pi of the way.
    pp = reach(2.5, reach_s=1.2, noise_deg=0.0)[3]
    lead = round(RECOMMENDED.gaze_lead_s * RATE)
    moved = np.array([np.linalg.norm(pp[i] - pp[i - lead]) for i in mid])
    assert np.all(deep <= moved / math.pi + 1e-12) and np.all(deep < 0.2 * deep_full)
    half, _ = pulls(0.05, RECOMMENDED)
    half_full, _ = pulls(0.05, no_surface)
    assert np.all(half < 0.75 * half_full) and np.all(half > 0.3 * half_full)
    args = _aimed_at(CUP + np.array([0.1, 0.0, 0.0]))  # just past the cup, over the top
    assert min(e.target[2] for e in stream(RECOMMENDED, *args)) > 0.0
    assert [e.floats for e in stream(RECOMMENDED, *args)] == [
        e.floats for e in stream(no_surface, *args)
    ]


def test_surface_z_takes_a_number_or_none():
    assert InferenceConfig(surface_z=-math.inf).surface_z is None  # TOML's "off"
    assert InferenceConfig.from_dict({"surface_z": 0}).surface_z == 0.0
    for bad in (math.nan, math.inf, "0", True):
        with pytest.raises(ConfigError, match="surface_z"):
            InferenceConfig(surface_z=bad)


def test_a_head_on_the_goal_before_the_hand_gets_there_is_on_the_work_with_the_ray():
    """gaze_ray_m: an operator whose eyes and head go to the cup first (Land and Hayhoe),
    in 0.2 s, while the hand, pointing at the cup, starts 0.15 s later and arrives in
    1.2 s. Seen from a head 0.5 m from the work the cup and the hand's start lie ~38 deg
    apart: measured at the proxy alone the quick shift sets alpha off (the lead scores it
    further on still); with the ray the head looks where the hand points."""
    head = np.array([0.65, -0.3, 0.5])
    n = round(2.0 * RATE)
    t = np.arange(n) / RATE
    look = [START + (CUP - START) * _min_jerk(x / 0.2) for x in t]
    hand = np.array([START + (CUP - START) * _min_jerk((x - 0.15) / 1.2) for x in t])
    hq = np.array([look_rotation(g - head) for g in look])
    pq = np.tile(look_rotation(CUP - START), (n, 1))
    hp = np.tile(head, (n, 1))
    a, b = CUP - head, START - head
    assert math.degrees(math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))) > 35.0
    ray = np.array([e.alpha for e in stream(RECOMMENDED, t, hp, hq, hand, pq)])
    assert RECOMMENDED.gaze_ray_m > 0 and ray.min() >= 0.9, ray.min()
    at_hand = replace(RECOMMENDED, gaze_ray_m=0.0)
    assert min(e.alpha for e in stream(at_hand, t, hp, hq, hand, pq)) < 0.5
    # A turn away is still caught: the ray points at the cup, not where the head turns.
    t2, *rest = reach(4.0, turn_at=1.5)
    alpha = np.array([e.alpha for e in stream(RECOMMENDED, t2, *rest)])
    assert t2[np.flatnonzero((t2 >= 1.5) & (alpha < 0.5))[0]] - 1.5 <= 0.1 + 1e-9


def test_the_ray_counts_only_within_gaze_ray_m_of_the_hand():
    """The hand points past the operator's side; the head turns to a point 3 m out along
    that ray. Within 1 m the ray would be on the work, but that point is 55 deg from the
    ray's point 1 m out and 135 deg from the hand: caught. Without the cap the head would
    look where the hand points, and count as on the work."""
    n = round(3.0 * RATE)
    t = np.arange(n) / RATE
    aim = np.array([0.0, -1.0, 0.0])
    hand = np.array([0.5, 0.0, 0.6])
    head = np.array([0.0, -0.8, 0.6])
    pp, hp = np.tile(hand, (n, 1)), np.tile(head, (n, 1))
    pq = np.tile(look_rotation(aim), (n, 1))
    far = hand + 3.0 * aim
    look = [hand + (far - hand) * _min_jerk((x - 1.0) / 0.3) for x in t]
    hq = np.array([look_rotation(g - head) for g in look])
    late = t > 1.6
    capped = np.array([e.alpha for e in stream(RECOMMENDED, t, hp, hq, pp, pq)])
    assert RECOMMENDED.gaze_ray_m == 1.0 and capped[late].max() < 0.5
    uncapped = replace(RECOMMENDED, gaze_ray_m=100.0)
    assert min(e.alpha for e in stream(uncapped, t, hp, hq, pp, pq)) >= 0.9


@pytest.mark.parametrize("preset", ["thesis", "recommended", "smoothed head", "no pull_ahead"])
def test_streaming_and_batch_agree_for_every_preset(preset):
    """Also with a tracker that smooths 5 deg of noise, its stamps uneven (the lead's
    wander then reads, from steps that differ), and the preset without ``pull_ahead``."""
    rng = np.random.default_rng(5)
    t, hp, hq, pp, pq = reach(3.0, turn_at=1.0, back_at=2.0)
    if preset == "smoothed head":
        from .conftest import smoothed_heads

        t = np.sort(t + rng.uniform(-0.3, 0.3, len(t)) / RATE)
        hq = smoothed_heads(hq, t, 5.0, seed=2)
        preset = "recommended"
    hq = hq.copy()
    bad = rng.choice(len(t), 12, replace=False)
    hq[bad[:6]] = 0.0  # rejected samples in between
    t = t.copy()
    t[bad[6:]] = np.nan
    cfg = (
        replace(RECOMMENDED, pull_ahead=False)
        if preset == "no pull_ahead"
        else InferenceConfig.preset(preset)
    )
    est = stream(cfg, t, hp, hq, pp, pq)
    for engine in ("numpy", "compiled"):
        if engine == "compiled":
            pytest.importorskip("numba")
        b = infer_batch(t, hp, hq, pp, pq, cfg, engine=engine)
        np.testing.assert_allclose(b.alpha, [e.alpha for e in est], atol=1e-12, rtol=0)
        np.testing.assert_allclose(b.rubber, [e.rubber.position for e in est], atol=1e-12, rtol=0)
        np.testing.assert_array_equal(b.status, [int(e.status) for e in est])


def test_the_thesis_preset_is_the_default_bit_for_bit():
    assert InferenceConfig.preset("thesis") == InferenceConfig()
    args = reach(3.0, turn_at=1.0)
    a = stream(InferenceConfig(), *args)
    b = stream(InferenceConfig.preset("thesis"), *args)
    assert [e.floats for e in a] == [e.floats for e in b]
    assert [e.alpha for e in a] == [e.alpha for e in b]
    assert HeadHandInference(InferenceConfig())._attention is None  # the thesis's code path


def test_bad_attention_options_are_clear_errors():
    with pytest.raises(ConfigError, match="valid"):
        InferenceConfig(confidence="eyes")
    with pytest.raises(ConfigError, match="presets"):
        InferenceConfig.preset("best")
    for bad in ({"release_s": -1.0}, {"hold_s": math.nan}, {"trust_alpha": 1.5},
                {"gaze_cone_deg": 0.0}, {"gaze_lead_gain": -1.0},
                {"gaze_lead_gain": math.inf}, {"gaze_lead_noise": -1.0},
                {"gaze_lead_noise": math.nan}, {"gaze_ray_m": -1.0},
                {"gaze_ray_m": math.nan}, {"gaze_lead_adapt": 1}, {"pull_ahead": "yes"},
                {"gaze_lead_adapt": "yes"}, {"gaze_lead_wander": 1}):  # fmt: skip
        with pytest.raises(ConfigError):
            InferenceConfig(**bad)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("yaw", "turn_s"), [(35.0, 0.25), (25.0, 0.3)])
def test_a_look_at_a_distractor_near_the_work_stays_caught_until_the_head_is_back(
    seed, yaw, turn_s
):
    """gaze_return_deg (15 deg in the recommended preset): a head that turns 25-35 deg
    away and stays there (a distractor near the work: the head ends inside the 40 deg
    cone) is caught by the lead; without the option alpha then rises again while the
    head is still away, with it alpha stays below 0.5 until the head has turned back to
    within the option's angle of where it turned from, and then recovers on the release
    ramp. The 25 deg turn is caught mid-turn, with the head still within 15 deg of where
    it started: the state must not end there."""
    t, *rest = reach(6.0, turn_at=1.5, back_at=3.5, seed=seed, yaw_deg=yaw, turn_s=turn_s)
    assert RECOMMENDED.gaze_return_deg == 15.0
    off = np.array([e.alpha for e in stream(replace(RECOMMENDED, gaze_return_deg=0.0), t, *rest)])
    cfg = RECOMMENDED
    on = np.array([e.alpha for e in stream(cfg, t, *rest)])
    turning = (t >= 1.5) & (t < 2.0)
    assert off[turning].min() < 0.5 and on[turning].min() < 0.5  # both catch the turn
    assert off[(t > 2.5) & (t < 3.5)].min() > 0.5  # without: back up while still away
    assert on[(t >= 2.0) & (t < 3.5)].max() < 0.5  # with: low all the while it is away
    assert on[t < 1.5].min() >= 0.9 and on[t > 5.0].min() >= 0.9  # focused, and back
    # Back: the head is within 15 deg of where it turned from once its turn back is
    # (yaw - 15) / yaw done; alpha then follows the hold and the release ramp.
    back = t[np.flatnonzero((t >= 3.5) & (on >= 0.5))[0]]
    ramp = RECOMMENDED.hold_s + math.log(2) * RECOMMENDED.release_s
    assert 3.5 + ramp <= back <= 3.5 + turn_s + ramp + 2 / RATE
    # The batch forms give the same numbers.
    for engine in ("numpy", "compiled"):
        batch = infer_batch(t, *rest, config=cfg, engine=engine)
        np.testing.assert_allclose(batch.alpha, on, rtol=0, atol=1e-12)


def test_a_small_quick_shift_leaves_no_look_away_behind():
    """gaze_return_deg: a quick shift of the head that the lead scores as a turn, but that
    leaves the gaze angle under the option's 15 deg (about 14 deg here), ends as it does
    without the option, once its score is back and the head has stopped; a later slow
    drift to about 22 deg, inside the cone, is then scored as it is without the option,
    not held at 0 by the shift's alarm."""

    def yaw(ti: float) -> float:
        if ti < 1.5:
            return 0.0
        if ti < 3.0:
            return 16.0 * _min_jerk((ti - 1.5) / 0.05)
        return 16.0 + 9.0 * _min_jerk((ti - 3.0) / 1.5)

    t, *rest = reach(6.0, seed=1, yaw_of=yaw)
    off = np.array([e.alpha for e in stream(replace(RECOMMENDED, gaze_return_deg=0.0), t, *rest)])
    on = np.array([e.alpha for e in stream(RECOMMENDED, t, *rest)])
    assert on[(t >= 1.5) & (t < 1.7)].min() < 0.5  # the lead reads the shift as a turn
    late = t >= 3.0
    assert off[late].min() > 0.5  # without the option: back up, and on through the drift
    # With it the same, but for the ramp's start, a few samples later (once the head has
    # stopped): not held at 0.
    assert on[late].min() > 0.5 and np.abs(on[late] - off[late]).max() < 0.01


def _work_gaze(seconds: float, gripper, switch_s: float = 0.7, shift_s: float = 0.1,
               away_at: float | None = None, seed: int = 0,
               yaw_deg: float = 90.0):  # fmt: skip
    """A reach whose head looks at the cup and at the arm's gripper in turn, ``switch_s``
    each (a min-jerk shift of ``shift_s``), as an operator on the work does; the gripper,
    ``gripper(t)``, lags the hand. With ``away_at``, the head then yaws ``yaw_deg`` away
    from where it looked, in 0.3 s. Returns the reach's five arrays and the gripper's
    positions."""
    rng = np.random.default_rng(seed)
    t, hp, _, pp, pq = reach(seconds)
    grip = np.array([gripper(x) for x in t])
    hq = np.empty((len(t), 4))
    for i, ti in enumerate(t):
        phase = ti % (2 * switch_s)
        s = _min_jerk((phase - switch_s) / shift_s) if phase >= switch_s else 0.0
        if phase < shift_s and ti >= switch_s:  # (back from the gripper to the cup)
            s = 1.0 - _min_jerk(phase / shift_s)
        at_cup, at_grip = look_rotation(CUP - HEAD), look_rotation(grip[i] - HEAD)
        # (a small-angle blend of two looks is a look between them)
        q = (1 - s) * at_cup + s * (at_grip if at_grip @ at_cup >= 0 else -at_grip)
        q /= np.linalg.norm(q)
        if away_at is not None and ti >= away_at:
            yaw = math.radians(yaw_deg) * _min_jerk((ti - away_at) / 0.3)
            q = quat_multiply(quat_from_axis_angle((0.0, 0.0, 1.0), yaw), q)
        noise = quat_from_axis_angle(rng.normal(size=3), math.radians(0.6) * rng.normal())
        hq[i] = quat_multiply(q, noise)
    return (t, hp, hq, pp, pq), grip


def _lagging(t: float) -> np.ndarray:
    """A gripper 30-40 deg off the hand seen from the head (36 deg about the vertical),
    as far from the head: an arm that lags the reach."""
    hand = START + (CUP - START) * _min_jerk(t / 3.0)
    turn = quat_from_axis_angle((0.0, 0.0, 1.0), math.radians(36.0))
    w, x, y, z = turn
    v = hand - HEAD
    u = np.array([x, y, z])
    return HEAD + v + 2.0 * w * np.cross(u, v) + 2.0 * np.cross(u, np.cross(u, v))


def _gripper_stream(cfg, args, grip):
    inf = HeadHandInference(cfg)
    t, hp, hq, pp, pq = args
    return np.array([
        inf.update(t[i], Pose(hp[i], hq[i]), Pose(pp[i], pq[i]), tuple(grip[i])).alpha
        for i in range(len(t))
    ])  # fmt: skip


def test_a_look_at_a_lagging_gripper_is_on_the_work_with_gaze_gripper():
    """gaze_gripper: an operator who looks at the cup and at the arm in turn, the arm
    30-40 deg off the hand seen from the head, is on the work. Without the
    option each look at the arm is an alarm (the lead reads the shift as a turn, and
    the gripper is at the cone's edge); with it alpha stays at or above 0.9. Without a
    gripper position (None, or not finite) the option does nothing."""
    args, grip = _work_gaze(4.0, _lagging)
    t, hp, hq, pp, _ = args
    off_angle = [
        math.degrees(math.acos(np.dot(g - h, p - h) / np.linalg.norm(g - h)
                               / np.linalg.norm(p - h)))
        for g, h, p in zip(grip, hp, pp, strict=True)
    ]  # fmt: skip
    assert 30.0 < min(off_angle) and max(off_angle) < 40.0
    cfg = replace(RECOMMENDED, gaze_gripper=True)
    without = _gripper_stream(RECOMMENDED, args, grip)
    assert without.min() < 0.5
    with_it = _gripper_stream(cfg, args, grip)
    assert with_it.min() >= 0.9, with_it.min()
    unknown = np.full_like(grip, np.nan)
    np.testing.assert_array_equal(_gripper_stream(cfg, args, unknown), without)
    inf = HeadHandInference(cfg)
    plain = [
        inf.update(t[i], Pose(hp[i], hq[i]), Pose(pp[i], args[4][i])).alpha for i in range(len(t))
    ]
    np.testing.assert_array_equal(plain, without)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("yaw_deg", [90.0, -90.0])
def test_a_turn_away_from_the_work_and_the_gripper_is_caught_as_fast_with_gaze_gripper(
    seed, yaw_deg
):
    """The option does not blunt the lead: a 90 deg turn in 0.3 s, from a look at the
    gripper or at the cup, drops alpha below 0.5 within 0.1 s of its start. A turn that
    sweeps over the gripper (+90 deg from the cup: the gripper is on that side) or over
    the work (-90 deg from the gripper) looks at it while it passes, and is caught
    within 0.1 s of the head's passing it. Alpha stays low while the head is away."""
    from adaptive_autonomy.geometry import forward_scalar

    def angles(points, hq, hp):
        return [
            math.acos(np.clip(np.dot(forward_scalar(*q, (1.0, 0.0, 0.0)), p - h)
                              / np.linalg.norm(p - h), -1.0, 1.0))
            for q, h, p in zip(hq, hp, points, strict=True)
        ]  # fmt: skip

    for away_at in (1.2, 1.9):  # from the gripper; from the cup
        args, grip = _work_gaze(3.5, _lagging, away_at=away_at, seed=seed, yaw_deg=yaw_deg)
        t, hp, hq = args[0], args[1], args[2]
        alpha = _gripper_stream(replace(RECOMMENDED, gaze_gripper=True), args, grip)
        turn = np.flatnonzero((t >= away_at) & (t <= away_at + 0.3))
        cup = np.tile(CUP, (len(turn), 1))
        # The turn's start, or when it passes the gripper or the cup, whichever is later.
        start = max(
            t[turn[int(np.argmin(angles(grip[turn], hq[turn], hp[turn])))]],
            t[turn[int(np.argmin(angles(cup, hq[turn], hp[turn])))]],
        )
        sweeps = (yaw_deg > 0) == (away_at == 1.9)
        assert (start > away_at + 0.05) == sweeps
        first = t[np.flatnonzero((t >= away_at) & (alpha < 0.5))[0]]
        assert first - start <= 0.1 + 1e-9, (away_at, start, first)
        assert alpha[t >= away_at + 0.3].max() < 0.5


@pytest.mark.parametrize("sd", [0.0, 2.0])
def test_streaming_and_batch_agree_with_gaze_gripper(sd):
    """Both batch engines take the gripper's positions (rows not finite: not known) and
    give the streaming form's numbers, the compiled one bit for bit; also with a head
    that jitters 2 deg a sample, whose lead counts only beyond its noise (the gripper's
    growth less the same share)."""
    from .conftest import jittered_heads

    args, grip = _work_gaze(4.0, _lagging, away_at=2.5)
    if sd:
        args = (args[0], args[1], jittered_heads(args[2], sd, seed=3), args[3], args[4])
    grip = grip.copy()
    grip[100:140] = np.nan  # not known for a while
    grip[200, 1] = 1e9  # out of the cell
    cfg = replace(RECOMMENDED, gaze_gripper=True)
    want = _gripper_stream(cfg, args, grip)
    for engine in ("numpy", "compiled"):
        if engine == "compiled":
            pytest.importorskip("numba")
        b = infer_batch(*args, cfg, engine=engine, gripper_pos=grip)
        if engine == "compiled":
            np.testing.assert_array_equal(b.alpha, want)
        np.testing.assert_allclose(b.alpha, want, atol=1e-12, rtol=0)
        plain = infer_batch(*args, cfg, engine=engine)
        assert not np.array_equal(plain.alpha, b.alpha)  # it acted
    with pytest.raises(InputShapeError):
        infer_batch(*args, cfg, gripper_pos=grip[:, :2])
