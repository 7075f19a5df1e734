from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adaptive_autonomy import HeadHandInference, InferenceConfig, Pose, Status, infer_batch
from adaptive_autonomy.errors import ConfigError, InputShapeError
from adaptive_autonomy.synthetic import synthetic_session

TOL = 1e-12

ENGINES = ["numpy", "compiled"]


@pytest.fixture(params=ENGINES)
def engine(request):
    if request.param == "compiled":
        from adaptive_autonomy.batch import compiled_available

        from .conftest import require_or_skip

        require_or_skip(compiled_available(), "numba is not installed ([fast])")
    return request.param


def _stream(t, hp, hq, pp, pq, config=None):
    inf = HeadHandInference(config)
    return [inf.update(t[i], Pose(hp[i], hq[i]), Pose(pp[i], pq[i])) for i in range(len(t))]


def assert_same(stream, batch, exact=False):
    assert len(stream) == len(batch)
    for i, e in enumerate(stream):
        assert int(e.status) == int(batch.status[i]), i
        assert e.window_count == batch.window_count[i], i
        if exact:  # the compiled engine: the streaming form's numbers, bit for bit
            assert (e.t, e.distance, e.sigma_n, e.alpha) == (
                batch.t[i],
                batch.distance[i],
                batch.sigma_n[i],
                batch.alpha[i],
            ), i
            assert np.array_equal(e.rubber.position, batch.rubber[i]), i
            assert np.array_equal(e.target, batch.target[i]), i
            assert np.array_equal(e.point, batch.point[i]), i
            assert np.array_equal(e.rubber.wxyz, batch.rubber_wxyz[i]), i
        for name, mine, theirs in (
            ("t", e.t, batch.t[i]),
            ("distance", e.distance, batch.distance[i]),
            ("sigma_n", e.sigma_n, batch.sigma_n[i]),
            ("alpha", e.alpha, batch.alpha[i]),
        ):
            assert abs(mine - theirs) <= TOL * max(1.0, abs(mine)), (i, name, mine, theirs)
        for name, mine, theirs in (
            ("point", e.point, batch.point[i]),
            ("target", e.target, batch.target[i]),
            ("rubber", e.rubber.position, batch.rubber[i]),
            ("rubber_wxyz", e.rubber.wxyz, batch.rubber_wxyz[i]),
        ):
            scale = np.maximum(1.0, np.abs(mine))
            assert np.all(np.abs(mine - theirs) <= TOL * scale), (i, name, mine, theirs)


def test_streaming_equals_batch_on_a_session(engine):
    s = synthetic_session(seed=3).samples
    for cfg in (
        None,
        InferenceConfig(rays=True, distance_scale=0.1, sigma_scale=0.1),
        InferenceConfig(max_samples=7, window_s=1.0),
        InferenceConfig(forward_axis="-z"),
        # The attention pass (compiled in the compiled engine): every preset, and an
        # axis of its own.
        InferenceConfig.preset("recommended"),
        InferenceConfig.preset("thesis"),
        replace(InferenceConfig.preset("recommended"), forward_axis="-z", still_mps=0.0),
        replace(InferenceConfig.preset("recommended"), gaze_lead_gain=1.0),
        replace(InferenceConfig.preset("recommended"), gaze_lead_noise=2.0),
        replace(InferenceConfig.preset("recommended"), gaze_return_deg=15.0),
        replace(InferenceConfig.preset("recommended"), gaze_ray_m=0.0),
        replace(InferenceConfig.preset("recommended"), gaze_ray_m=0.2),  # the reach binds
        replace(InferenceConfig.preset("recommended"), rays=False),  # the ray on lines
        replace(InferenceConfig.preset("recommended"), agreement_m=0.0),  # still alone
        replace(InferenceConfig.preset("recommended"), agreement_m=0.02, trust_alpha=0.0),
        # The surface through the session's targets (they span 0.68-1.36 m): some pull
        # whole, some faded, some gone; and the surface alone.
        replace(InferenceConfig.preset("recommended"), surface_z=1.0),
        replace(
            InferenceConfig.preset("recommended"), surface_z=0.95, still_mps=0.0, agreement_m=0.0
        ),
    ):
        args = (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
        batch = infer_batch(*args, config=cfg, engine=engine)
        assert_same(_stream(*args, config=cfg), batch, exact=engine == "compiled")


@pytest.mark.parametrize("sd", [2.0, 4.0, 6.0])
def test_streaming_equals_batch_with_a_lead_that_follows_the_heads_jitter(engine, sd):
    """``gaze_lead_adapt`` where it acts: a head jittering by 2, 4 and 6 deg a sample
    (k ramping up; the gain fading; no lead), rejected heads in between."""
    from .conftest import jittered_heads

    s = synthetic_session(seed=5).samples
    hq = jittered_heads(s.head_wxyz, sd, seed=1)
    hq[::37] = 0.0  # rejected: the jitter reads over the accepted ones
    args = (s.t, s.head_pos, hq, s.proxy_pos, s.proxy_wxyz)
    cfg = InferenceConfig.preset("recommended")
    batch = infer_batch(*args, config=cfg, engine=engine)
    assert_same(_stream(*args, config=cfg), batch, exact=engine == "compiled")
    whole = infer_batch(*args, config=replace(cfg, gaze_lead_adapt=False), engine=engine)
    assert not np.array_equal(whole.alpha, batch.alpha)  # it acted


def test_streaming_equals_batch_across_many_blocks(engine):
    # 4000 Hz: a 0.5 s window holds 2000 samples, spanning up to 5 blocks of 512.
    s = synthetic_session(seed=4, focused_s=1.0, distracted_s=1.0, rate_hz=4000.0).samples
    args = (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    batch = infer_batch(*args, engine=engine)
    assert batch.window_count.max() >= 2000
    assert_same(_stream(*args), batch, exact=engine == "compiled")


def test_streaming_equals_batch_with_bad_samples_mixed_in(engine):
    rng = np.random.default_rng(7)
    s = synthetic_session(seed=2).samples
    t, hp, hq = s.t.copy(), s.head_pos.copy(), s.head_wxyz.copy()
    pp, pq = s.proxy_pos.copy(), s.proxy_wxyz.copy()
    n = len(t)
    for arr, bad in ((hp, np.nan), (pq, 0.0), (hq, np.inf), (pp, 1e12)):
        rows = rng.choice(n, size=40, replace=False)
        arr[rows] = bad
    t[rng.choice(n, 20, replace=False)] = np.nan
    rows = rng.choice(np.arange(1, n), 20, replace=False)
    t[rows] = t[rows - 1]  # repeats
    pq[rng.choice(n, 30, replace=False)] *= 1e120  # huge but valid
    args = (t, hp, hq, pp, pq)
    batch = infer_batch(*args, engine=engine)
    assert np.count_nonzero(batch.status & Status.rejected_mask()) > 100
    assert_same(_stream(*args), batch, exact=engine == "compiled")
    assert np.all(np.isfinite(batch.alpha)) and np.all(np.isfinite(batch.rubber))


sane = st.floats(-3, 3, allow_nan=False)
wild = st.one_of(sane, st.sampled_from([0.0, math.nan, math.inf, -math.inf, 1e300, 1e-300]))
row = st.tuples(
    st.one_of(st.floats(0.0005, 0.3), st.sampled_from([0.0, -0.1, math.nan, 5.0, -5.0, 1e6])),
    st.tuples(wild, sane, sane),
    st.tuples(wild, wild, sane, sane),
    st.tuples(sane, wild, sane),
    st.tuples(sane, sane, wild, wild),
)


@settings(max_examples=1000)
@given(
    st.lists(row, min_size=0, max_size=60),
    st.booleans(),
    st.sampled_from([None, 1, 5]),
    st.sampled_from([0.05, 0.5]),
)
def test_streaming_equals_batch_property(rows, rays, max_samples, window_s):
    _property(rows, rays, max_samples, window_s, "numpy")


@settings(max_examples=500)
@given(
    st.lists(row, min_size=0, max_size=60),
    st.booleans(),
    st.sampled_from([None, 1, 5]),
    st.sampled_from([0.05, 0.5]),
)
def test_compiled_equals_streaming_property(rows, rays, max_samples, window_s):
    from adaptive_autonomy.batch import compiled_available

    from .conftest import require_or_skip

    require_or_skip(compiled_available(), "numba is not installed ([fast])")
    _property(rows, rays, max_samples, window_s, "compiled")


def _property(rows, rays, max_samples, window_s, engine):
    cfg = InferenceConfig(rays=rays, max_samples=max_samples, window_s=window_s)
    t = np.cumsum([r[0] if not math.isnan(r[0]) else 0.0 for r in rows]) if rows else np.zeros(0)
    t = np.where([math.isnan(r[0]) for r in rows], np.nan, t) if rows else t
    hp = np.array([r[1] for r in rows]).reshape(-1, 3)
    hq = np.array([r[2] for r in rows]).reshape(-1, 4)
    pp = np.array([r[3] for r in rows]).reshape(-1, 3)
    pq = np.array([r[4] for r in rows]).reshape(-1, 4)
    batch = infer_batch(t, hp, hq, pp, pq, config=cfg, engine=engine)
    assert_same(_stream(t, hp, hq, pp, pq, cfg), batch, exact=engine == "compiled")
    for field in ("point", "target", "rubber", "rubber_wxyz", "distance", "sigma_n", "alpha"):
        assert np.all(np.isfinite(getattr(batch, field)))
    assert np.all((batch.alpha >= 0) & (batch.alpha <= 1))


def test_inputs_are_not_modified(engine):
    rng = np.random.default_rng(0)
    arrays = [
        np.arange(5.0),
        rng.normal(size=(5, 3)),
        rng.normal(size=(5, 4)) * 3,
        rng.normal(size=(5, 3)),
        np.zeros((5, 4)),
    ]
    arrays[2][1] = 0.0
    arrays[2][2] = 1e-300
    copies = [a.copy() for a in arrays]
    infer_batch(*arrays, engine=engine)
    infer_batch(
        *(a[:1] for a in arrays), engine=engine
    )  # (1, 4) transposes are views: still untouched
    for a, c in zip(arrays, copies, strict=True):
        np.testing.assert_array_equal(a, c)


def test_empty_input(engine):
    z3, z4 = np.zeros((0, 3)), np.zeros((0, 4))
    out = infer_batch(np.zeros(0), z3, z4, z3, z4, engine=engine)
    assert len(out) == 0 and out.point.shape == (0, 3) and out.rubber_wxyz.shape == (0, 4)


def test_engine_choice(monkeypatch):
    import adaptive_autonomy.batch as batch_module

    z = (np.arange(3.0), np.zeros((3, 3)), np.ones((3, 4)), np.zeros((3, 3)), np.ones((3, 4)))
    with pytest.raises(ConfigError, match="valid engines"):
        infer_batch(*z, engine="gpu")
    monkeypatch.setattr(batch_module, "compiled_available", lambda: False)
    with pytest.raises(ConfigError, match=r"\[fast\]"):
        infer_batch(*z, engine="compiled")
    assert len(infer_batch(*z, engine="auto")) == 3  # falls back to numpy


@pytest.mark.parametrize(
    ("field", "shape"),
    [
        ("t", (5, 1)),
        ("head_pos", (5, 4)),
        ("head_wxyz", (5, 3)),
        ("proxy_pos", (4, 3)),
        ("proxy_wxyz", (6, 4)),
    ],
)
def test_shape_errors_name_the_argument(field, shape):
    args = {
        "t": np.arange(5.0),
        "head_pos": np.zeros((5, 3)),
        "head_wxyz": np.ones((5, 4)),
        "proxy_pos": np.zeros((5, 3)),
        "proxy_wxyz": np.ones((5, 4)),
    }
    args[field] = np.zeros(shape)
    with pytest.raises(InputShapeError, match=field):
        infer_batch(**args)
