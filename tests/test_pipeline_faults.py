"""The pipeline under bad input: dropped samples leave the last good command standing,
a rejected sample never reaches the autonomy, a robot state from outside the cell is not
used, and a property suite: no exception, no NaN, nothing out of range, in every mode."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.pipeline import Pipeline, RobotState, Sample
from adaptive_autonomy.status import Status

HEAD = Pose((0.0, 0.0, 1.5), (0.9659, 0.0, 0.2588, 0.0))  # looking down the table
CUP = Pose((0.6, 0.2, 0.9))


def _proxy(k: int) -> Pose:
    return Pose((0.2 + 0.004 * k, 0.05 * math.sin(k / 20), 1.0), (0.9659, 0.0, 0.2588, 0.0))


def _robot(t: float) -> RobotState:
    return RobotState(t, Pose((0.3, 0.0, 1.0)), (CUP, Pose((0.5, -0.3, 0.9))))


@pytest.mark.parametrize("mode", ["D", "I", "S"])
def test_a_duplicate_or_late_sample_leaves_the_last_good_command_standing(mode):
    p = Pipeline.from_preset("recommended", mode)
    for k in range(60):
        good = p.step(Sample(k / 90, HEAD, _proxy(k)), _robot(k / 90))
    assert good.speed > 0.5 and not good.dropped
    for t, proxy in ((59 / 90, _proxy(0)), (40 / 90, Pose((2.0, 2.0, 2.0))), (1e9, _proxy(3))):
        c = p.step(Sample(t, HEAD, proxy), _robot(t))
        # The last good command, not a stop and not a chase of the stale proxy.
        assert c.dropped and c.speed == good.speed
        assert np.array_equal(c.target.position, good.target.position)
    assert not p.step(Sample(60 / 90, HEAD, _proxy(60)), _robot(60 / 90)).dropped


def test_a_dropped_sample_before_any_command_holds_at_the_gripper():
    p = Pipeline("I")
    c = p.step(Sample(math.nan, HEAD, _proxy(0)), _robot(0.0))
    assert c.dropped and c.speed == 0.0 and np.allclose(c.target.position, (0.3, 0.0, 1.0))


def test_a_far_away_proxy_does_not_poison_the_goal_predictor():
    p = Pipeline.from_preset("recommended", "S")
    for k in range(30):
        p.step(Sample(k / 90, HEAD, _proxy(k)), _robot(k / 90))
    bad = p.step(Sample(30 / 90, HEAD, Pose((1e154, 1e154, 1e154))), _robot(30 / 90))
    assert bad.speed == 0.0 and bad.user.status.rejected
    for k in range(31, 90):
        c = p.step(Sample(k / 90, HEAD, _proxy(k)), _robot(k / 90))
        assert c.shared is not None and c.shared.auto is not None
        assert np.all(np.isfinite(c.shared.auto.probabilities))
        assert np.all(np.isfinite(c.target.position)) and math.isfinite(c.speed)


@pytest.mark.parametrize(
    "robot",
    [
        RobotState(0.0, Pose((0.3, 0.0, 1.0)), (Pose((1e300, 0.0, 0.9)),)),
        RobotState(0.0, Pose((0.3, 0.0, 1.0)), (CUP, Pose((np.nan, 0.0, 0.9)))),
        RobotState(0.0, Pose((1e300, 0.0, 1.0)), (CUP,)),
        RobotState(0.0, Pose((0.3, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)), (CUP,)),
    ],
)
def test_a_robot_state_from_outside_the_cell_is_not_used(robot):
    p = Pipeline.from_preset("recommended", "S")
    for k in range(20):
        c = p.step(Sample(k / 90, HEAD, _proxy(k)), robot)
        assert np.all(np.isfinite(c.target.position)) and 0.0 <= c.speed <= 1.0


# -- the property suite ---------------------------------------------------------------

SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e300, -1e300, 1e154, 1e-300, 5e-324]
num = st.one_of(st.floats(-3, 3, allow_nan=False), st.sampled_from(SPECIAL))
sane = st.floats(-2, 2, allow_nan=False)


def _pose(coord):
    return st.builds(
        _raw_pose, st.tuples(coord, coord, coord), st.tuples(coord, coord, coord, coord)
    )


def _raw_pose(p, q):
    """A Pose with any values, even ones its constructor would refuse."""
    pose = object.__new__(Pose)
    object.__setattr__(pose, "position", np.array(p, dtype=np.float64))
    object.__setattr__(pose, "wxyz", np.array(q, dtype=np.float64))
    return pose


stamp = st.one_of(st.floats(0.0, 0.05), st.sampled_from([0.0, -1.0, math.nan, 1e12, -1e12]))
step = st.tuples(
    stamp,
    st.one_of(_pose(sane), _pose(num)),
    st.one_of(_pose(sane), _pose(num)),
    st.booleans(),
    st.booleans(),
    st.one_of(
        st.none(),
        st.builds(
            lambda g, cups: RobotState(0.0, g, tuple(cups)),
            st.one_of(_pose(sane), _pose(num)),
            st.lists(st.one_of(_pose(sane), _pose(num)), max_size=3),
        ),
    ),
)


@pytest.mark.parametrize("preset", ["thesis", "recommended"])
@pytest.mark.parametrize("mode", ["D", "I", "S"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(steps=st.lists(step, min_size=1, max_size=40))
def test_the_pipeline_never_raises_and_never_gives_nan(mode, preset, steps):
    p = Pipeline.from_preset(preset, mode)
    t = 0.0
    for dt, head, proxy, tracking, closed, robot in steps:
        t = t + dt if 0.0 <= dt < 1.0 else dt  # mostly increasing, sometimes wild
        c = p.step(Sample(t, head, proxy, tracking, closed), robot)
        assert 0.0 <= c.speed <= 1.0
        assert np.all(np.isfinite(c.target.position)) and np.all(np.isfinite(c.target.wxyz))
        assert abs(float(np.linalg.norm(c.target.wxyz)) - 1.0) < 1e-6
        assert 0.0 <= c.user.alpha <= 1.0 and math.isfinite(c.user.distance)
        assert math.isfinite(c.t)
        if c.shared is not None and c.shared.auto is not None:
            assert np.all(np.isfinite(c.shared.auto.probabilities))
            assert 0.0 <= c.shared.alpha <= 1.0


@pytest.mark.parametrize("preset", ["thesis", "recommended"])
@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_the_batch_form_never_gives_nan_on_bad_samples_and_wild_stamps(preset, engine):
    from adaptive_autonomy import InferenceConfig, infer_batch
    from adaptive_autonomy.batch import compiled_available

    from .conftest import require_or_skip

    if engine == "compiled":
        require_or_skip(compiled_available(), "numba is not installed ([fast])")
    rng = np.random.default_rng(11)
    n = 3000
    t = np.cumsum(rng.choice([1 / 90, 0.0, -0.05, 5.0, -50.0], n,
                             p=[0.92, 0.03, 0.03, 0.01, 0.01]))  # fmt: skip
    t[rng.integers(0, n, 5)] = 1e15  # far-future glitches
    t[rng.integers(0, n, 40)] = np.nan
    hp = rng.normal(size=(n, 3))
    hq = rng.normal(size=(n, 4))
    pp = rng.normal(size=(n, 3))
    pq = rng.normal(size=(n, 4))
    for arr in (hp, hq, pp, pq):
        rows = rng.integers(0, n, 60)
        arr[rows, 0] = rng.choice([np.nan, np.inf, -np.inf, 1e300, 1e154, 0.0], 60)
    est = infer_batch(t, hp, hq, pp, pq, config=InferenceConfig.preset(preset), engine=engine)
    for name in ("point", "target", "rubber", "rubber_wxyz", "distance", "sigma_n", "alpha"):
        assert np.all(np.isfinite(getattr(est, name))), name
    assert np.all((est.alpha >= 0) & (est.alpha <= 1))
    used = (est.status & Status.rejected_mask()) == 0
    assert 0.5 < np.mean(used)  # most samples are used: the stamps latch nothing
    # The thesis's alpha is above 0 wherever a sample is used; the recommended preset's is
    # 0 for most of these: random head and proxy poses rarely look at the hand, and a look
    # away (gaze_return_deg) lasts until the head is back near where it turned from.
    if preset == "thesis":
        assert np.all(est.alpha[used] > 0)
    else:
        assert 0.0 < np.mean(est.alpha[used] > 0) < 0.5
