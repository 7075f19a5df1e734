from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import erf

import adaptive_autonomy.inference as inference_module
from adaptive_autonomy import HeadHandInference, InferenceConfig, Pose, Status
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.quaternion import look_rotation, same_rotation
from adaptive_autonomy.synthetic import synthetic_session

any_float = st.floats(allow_nan=True, allow_infinity=True)
sane = st.floats(-3, 3, allow_nan=False)
quat = st.tuples(sane, sane, sane, sane).filter(lambda q: math.hypot(*q) > 1e-3)
vec3 = st.tuples(sane, sane, sane)


def _pose(position, wxyz):
    return Pose(position, wxyz)


def _looking_at(position, target):
    return Pose(position, look_rotation(np.subtract(target, position)))


def test_docstring_example():
    failures, _ = doctest.testmod(inference_module)
    assert failures == 0


def test_thesis_formulas_on_a_hand_case():
    # Head at (0, 0, 1.6) looking along +x; proxy at (0.4, -0.5, 1.0) aimed at 45 degrees.
    inf = HeadHandInference()
    head = Pose((0, 0, 1.6), (1, 0, 0, 0))
    c, s = math.cos(math.pi / 8), math.sin(math.pi / 8)
    proxy = Pose((0.4, -0.5, 1.0), (c, 0, 0, s))
    est = inf.update(0.0, head, proxy)
    # The proxy line reaches y = 0 at x = 0.9, z = 1.0; the head line is at z = 1.6 above it.
    np.testing.assert_allclose(est.point, [0.9, 0.0, 1.3], atol=1e-12)
    assert est.distance == pytest.approx(0.6, abs=1e-12)
    assert est.sigma_n == 0.0  # one sample in the window
    assert est.alpha == pytest.approx(math.erf(1 / 0.6) * 1.0, abs=1e-15)
    d_i = np.linalg.norm(est.target - proxy.position)
    rubber_dist = np.linalg.norm(est.rubber.position - proxy.position)
    assert rubber_dist == pytest.approx(math.atan(d_i) / math.pi, abs=1e-12)
    assert same_rotation(est.rubber.wxyz, proxy.wxyz, atol=1e-9)


def test_window_is_by_duration_half_open():
    inf = HeadHandInference(InferenceConfig(window_s=0.5))
    head = _looking_at((0, 0, 1.5), (1, 0, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    counts = [inf.update(t, head, proxy).window_count for t in (0.0, 0.25, 0.5, 0.75, 2.0)]
    # At t = 0.5 the window (0, 0.5] holds 0.25 and 0.5 only.
    assert counts == [1, 2, 2, 2, 1]


def test_max_samples_caps_the_window():
    inf = HeadHandInference(InferenceConfig(window_s=10.0, max_samples=3))
    head = _looking_at((0, 0, 1.5), (1, 0, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    counts = [inf.update(0.1 * i, head, proxy).window_count for i in range(6)]
    assert counts == [1, 2, 3, 3, 3, 3]


def _reference_sigma(points):
    return float(np.mean(np.std(np.asarray(points), axis=0, ddof=0)))


@pytest.mark.parametrize("rate_hz", [90.0, 3000.0])  # 3000 Hz: windows span 3 blocks
def test_target_and_sigma_match_two_pass_statistics(rate_hz):
    s = synthetic_session(seed=5, focused_s=2.0, distracted_s=2.0, rate_hz=rate_hz).samples
    inf = HeadHandInference()
    ests = [
        inf.update(
            s.t[i], Pose(s.head_pos[i], s.head_wxyz[i]), Pose(s.proxy_pos[i], s.proxy_wxyz[i])
        )
        for i in range(len(s))
    ]
    points = np.array([e.point for e in ests])
    start = np.searchsorted(s.t, s.t - 0.5, side="right")
    worst_mean = worst_sigma = 0.0
    for i in range(0, len(s), 3):
        window = points[start[i] : i + 1]
        assert ests[i].window_count == len(window)
        worst_mean = max(worst_mean, float(np.max(np.abs(ests[i].target - window.mean(axis=0)))))
        worst_sigma = max(worst_sigma, abs(ests[i].sigma_n - _reference_sigma(window)))
    assert worst_mean < 1e-9
    assert worst_sigma < 1e-6


def test_scales_change_alpha_as_documented():
    head = _looking_at((0, 0, 1.5), (1, 0.3, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    base = HeadHandInference().update(0.0, head, proxy)
    scaled = HeadHandInference(InferenceConfig(distance_scale=0.1, sigma_scale=0.2)).update(
        0.0, head, proxy
    )
    assert base.distance == scaled.distance > 0
    assert scaled.alpha == pytest.approx(erf(0.1 / scaled.distance), abs=1e-15)
    assert scaled.alpha < base.alpha


def test_rejected_samples_keep_last_estimate_with_alpha_zero():
    inf = HeadHandInference()
    head = _looking_at((0, 0, 1.5), (1, 0, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    first = inf.update(0.0, Pose([np.nan, 0, 0]), proxy)
    assert first.status == Status.INVALID_HEAD and first.alpha == 0.0
    assert first.target.tolist() == [0.0, 0.0, 0.0]  # nothing valid yet: zeros
    good = inf.update(0.1, head, proxy)
    assert good.alpha > 0.9
    cases = [
        (0.2, head, Pose([0, 0, 1], [0, 0, 0, 0]), Status.INVALID_PROXY),
        (0.3, Pose([0, 0, 1], [np.inf, 0, 0, 0]), proxy, Status.INVALID_HEAD),
        (0.4, Pose([1e9, 0, 1]), proxy, Status.INVALID_HEAD),
        (0.1, head, proxy, Status.BAD_TIME),  # repeated
        (0.05, head, proxy, Status.BAD_TIME),  # backwards
        (math.nan, head, proxy, Status.BAD_TIME),
        (math.inf, head, proxy, Status.BAD_TIME),
        (
            0.5,
            Pose([math.nan] * 3, [math.nan] * 4),
            Pose([0, 0, 0], [0] * 4),
            Status.INVALID_HEAD | Status.INVALID_PROXY,
        ),
    ]
    for t, h, p, status in cases:
        est = inf.update(t, h, p)
        assert est.status == status
        assert est.status.rejected
        assert est.alpha == 0.0
        np.testing.assert_array_equal(est.target, good.target)
        assert est.rubber == good.rubber
        assert est.distance == good.distance and est.sigma_n == good.sigma_n
    # Repeated time after rejections: the clock is the last good timestamp (0.5 here).
    assert inf.update(0.5, head, proxy).status == Status.BAD_TIME
    assert inf.update(0.6, head, proxy).status == Status.OK


def test_non_unit_quaternions_are_normalised():
    rng = np.random.default_rng(0)
    s = synthetic_session(seed=1, focused_s=1.0, distracted_s=1.0).samples
    a, b = HeadHandInference(), HeadHandInference()
    for i in range(len(s)):
        k1, k2 = 10 ** rng.uniform(-3, 3, size=2)
        ea = a.update(
            s.t[i], Pose(s.head_pos[i], s.head_wxyz[i]), Pose(s.proxy_pos[i], s.proxy_wxyz[i])
        )
        eb = b.update(
            s.t[i],
            Pose(s.head_pos[i], k1 * s.head_wxyz[i]),
            Pose(s.proxy_pos[i], k2 * s.proxy_wxyz[i]),
        )
        np.testing.assert_allclose(eb.target, ea.target, rtol=1e-9, atol=1e-9)
        assert eb.alpha == pytest.approx(ea.alpha, abs=1e-9)
        assert np.linalg.norm(eb.rubber.wxyz) == pytest.approx(1.0, abs=1e-15)


def test_huge_and_tiny_quaternions_are_rescaled_not_rejected():
    inf = HeadHandInference()
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    for i, scale in enumerate((1e-200, 1e200, 1e-310)):
        est = inf.update(float(i), Pose((0, 0, 1.5), np.array([1.0, 0, 0, 0]) * scale), proxy)
        assert not est.status.rejected
        assert est.alpha == pytest.approx(inf.update(i + 0.5, Pose((0, 0, 1.5)), proxy).alpha)


def test_timestamps_beyond_the_window_resolution_keep_the_current_sample():
    # At t = 1e200, t - window_s == t: the window still holds the current sample (the
    # jumps allowed here: the rule on them is tested apart).
    inf = HeadHandInference(InferenceConfig(max_jump_s=1e300))
    head = _looking_at((0, 0, 1.5), (1, 0, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    for t in (1.0, 1e200, 2e200):
        est = inf.update(t, head, proxy)
        assert est.window_count == 1 and math.isfinite(est.sigma_n) and est.alpha > 0.9


def test_parallel_and_identical_lines_are_defined():
    inf = HeadHandInference()
    same = _looking_at((0, 0, 1), (1, 0, 1))
    est = inf.update(0.0, same, same)
    assert est.status == Status.PARALLEL
    assert est.distance == 0.0 and est.alpha == 1.0
    np.testing.assert_array_equal(est.point, same.position)
    beside = Pose((0, 0.3, 1), same.wxyz)
    est = inf.update(0.1, same, beside)
    assert est.status == Status.PARALLEL
    assert est.distance == pytest.approx(0.3)


def test_behind_is_flagged_and_rays_moves_the_point_forward():
    head = _looking_at((0, 0, 1), (1, 0, 1))  # looks +x
    proxy = _looking_at((-1, -1, 1), (-1, 1, 1))  # points +y, crossing the head line behind it
    lines = HeadHandInference().update(0.0, head, proxy)
    rays = HeadHandInference(InferenceConfig(rays=True)).update(0.0, head, proxy)
    assert lines.status & Status.BEHIND_HEAD and rays.status & Status.BEHIND_HEAD
    np.testing.assert_allclose(lines.point, [-1, 0, 1], atol=1e-12)
    # Rays: the head end is clamped to the head (t = 0), the proxy end is the proxy ray's
    # closest point to it, (-1, 0, 1); the inferred point is their midpoint.
    np.testing.assert_allclose(rays.point, [-0.5, 0, 1], atol=1e-12)
    assert rays.distance == pytest.approx(1.0)
    assert lines.distance == pytest.approx(0.0, abs=1e-12)


sample_strategy = st.tuples(
    st.one_of(st.floats(0.001, 0.1), st.sampled_from([0.0, -0.05, math.nan])),  # dt
    st.one_of(vec3, st.tuples(any_float, any_float, any_float)),
    st.one_of(quat, st.tuples(any_float, any_float, any_float, any_float)),
    st.one_of(vec3, st.tuples(any_float, any_float, any_float)),
    st.one_of(quat, st.tuples(any_float, any_float, any_float, any_float)),
)


@settings(max_examples=2000)
@given(st.lists(sample_strategy, min_size=1, max_size=40), st.booleans())
def test_bad_values_never_give_nan_and_alpha_stays_in_range(samples, rays):
    inf = HeadHandInference(InferenceConfig(rays=rays))
    t = 0.0
    for dt, hp, hq, pp, pq in samples:
        t = t + dt
        est = inf.update(t, Pose(hp, hq), Pose(pp, pq))
        values = [est.distance, est.sigma_n, est.alpha, est.t]
        values += est.point.tolist() + est.target.tolist()
        values += est.rubber.position.tolist() + est.rubber.wxyz.tolist()
        assert all(math.isfinite(v) for v in values)
        assert 0.0 <= est.alpha <= 1.0
        if est.status.rejected:
            assert est.alpha == 0.0


@settings(max_examples=2000)
@given(st.lists(st.tuples(st.floats(0.001, 0.2), vec3, quat, vec3, quat), min_size=1, max_size=40))
def test_rubber_target_on_segment_within_half_a_metre(samples):
    inf = HeadHandInference()
    t = 0.0
    for dt, hp, hq, pp, pq in samples:
        t += dt
        est = inf.update(t, Pose(hp, hq), Pose(pp, pq))
        proxy = np.asarray(pp)
        to_rubber = est.rubber.position - proxy
        to_target = est.target - proxy
        d_r, d_i = np.linalg.norm(to_rubber), np.linalg.norm(to_target)
        assert d_r < 0.5
        assert d_r == pytest.approx(math.atan(d_i) / math.pi, rel=1e-9, abs=1e-12)
        assert d_r <= d_i + 1e-12  # between the proxy and the target
        if d_r > 1e-9:
            cos = to_rubber @ to_target / (d_r * d_i)
            assert cos == pytest.approx(1.0, abs=1e-9)


@given(
    st.lists(st.tuples(st.floats(0.001, 0.2), vec3, quat, vec3, quat), min_size=1, max_size=30),
    st.lists(st.tuples(st.booleans(), st.booleans()), min_size=30, max_size=30),
)
def test_q_and_minus_q_give_the_same_result(samples, flips):
    a, b = HeadHandInference(), HeadHandInference()
    t = 0.0
    for (dt, hp, hq, pp, pq), (fh, fp) in zip(samples, flips, strict=False):
        t += dt
        ea = a.update(t, Pose(hp, hq), Pose(pp, pq))
        hq2 = tuple(-v for v in hq) if fh else hq
        pq2 = tuple(-v for v in pq) if fp else pq
        eb = b.update(t, Pose(hp, hq2), Pose(pp, pq2))
        assert eb.status == ea.status
        np.testing.assert_array_equal(eb.point, ea.point)
        np.testing.assert_array_equal(eb.target, ea.target)
        assert (eb.alpha, eb.distance, eb.sigma_n) == (ea.alpha, ea.distance, ea.sigma_n)
        assert same_rotation(eb.rubber.wxyz, ea.rubber.wxyz)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"window_s": 0}, "window_s"),
        ({"window_s": math.nan}, "window_s"),
        ({"distance_scale": -1}, "distance_scale"),
        ({"sigma_scale": "1"}, "sigma_scale"),
        ({"max_samples": 0}, "max_samples"),
        ({"max_samples": 2.5}, "max_samples"),
        ({"rays": 1}, "rays"),
        ({"forward_axis": "up"}, "available axis names"),
        ({"parallel_tol": 1.0}, "parallel_tol"),
    ],
)
def test_config_errors_say_what_is_valid(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        InferenceConfig(**kwargs)


def test_config_from_dict():
    cfg = InferenceConfig.from_dict({"window_s": 0.3, "forward_axis": [0, 0, -1]})
    assert cfg.window_s == 0.3 and cfg.axis == (0.0, 0.0, -1.0)
    assert InferenceConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="unknown inference options"):
        InferenceConfig.from_dict({"window": 0.3})


def test_reset_forgets_everything():
    inf = HeadHandInference()
    head = _looking_at((0, 0, 1.5), (1, 0, 1))
    proxy = _looking_at((0.5, -0.5, 1), (1, 0, 1))
    first = inf.update(5.0, head, proxy)
    inf.update(6.0, head, proxy)
    inf.reset()
    again = inf.update(5.0, head, proxy)  # time may start over after a reset
    assert again.status == Status.OK and again.window_count == 1
    np.testing.assert_array_equal(again.target, first.target)
