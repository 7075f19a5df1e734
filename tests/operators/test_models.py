"""Every operator model runs, is finite, has unit quaternions and repeats exactly."""

from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import (
    OPERATORS,
    Distraction,
    SubjectParams,
    draw_subject,
    make_operator,
)
from adaptive_autonomy.pipeline import RobotState

from ..conftest import assert_same_but_libm

ROBOT = RobotState(0.0, Pose((0.5, 0.0, 0.35)), (Pose((0.75, 0.2, 0.06)),))


def _trace(name, seed):
    """The operator's samples with an ideal arm: the gripper is where the proxy was."""
    op = make_operator(name, subject=draw_subject(np.random.default_rng(seed)))
    op.reset(ROBOT, np.random.default_rng(seed))
    rows = []
    robot = ROBOT
    for t in np.arange(0, 12.0, 1 / 90):
        s = op.sample(float(t), robot)
        robot = RobotState(float(t), Pose(s.proxy.position), ROBOT.cups)
        rows.append(
            [*s.head.position, *s.head.wxyz, *s.proxy.position, *s.proxy.wxyz, s.gripper_closed]
        )
    return np.array(rows, dtype=float)


@pytest.mark.parametrize("name", sorted(OPERATORS))
def test_every_model_is_finite_unit_and_repeatable(name):
    a, b, c = _trace(name, 1), _trace(name, 1), _trace(name, 2)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(np.linalg.norm(a[:, 3:7], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(a[:, 10:14], axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a[-1, 14] == 1.0  # closed by the end: each closes once it sees the gripper on the cup


def test_focused_reaches_the_cup_and_looks_ahead():
    op = make_operator("focused", subject=SubjectParams(reach_s=3.0, hand_noise_m=0.0))
    op.reset(ROBOT, np.random.default_rng(0))
    end = op.sample(3.5, ROBOT)
    np.testing.assert_allclose(end.proxy.position, ROBOT.cups[0].position, atol=1e-9)
    # Early on, the gaze anchors ahead of the hand on the route, not at the hand.
    early = op.sample(0.3, ROBOT)
    route = ROBOT.cups[0].position - ROBOT.gripper.position
    gaze = early.head.forward()
    to_hand = early.proxy.position - early.head.position
    to_anchor = ROBOT.gripper.position + 0.35 * route - early.head.position
    assert gaze @ to_anchor / np.linalg.norm(to_anchor) > gaze @ to_hand / np.linalg.norm(to_hand)


def test_distracted_turns_to_the_distractor_and_the_hand_drifts():
    subject = SubjectParams(reach_s=3.0, reaction_s=0.4, turn_s=0.3, dwell_s=2.0, drift_mps=0.05)
    distraction = Distraction(1.0, (-0.5, 1.2, 1.2), "green")
    op = make_operator("distracted", subject=subject, distraction=distraction)
    op.reset(ROBOT, np.random.default_rng(0))
    away, back = op.distraction_interval()
    assert away == pytest.approx(1.4) and back == pytest.approx(1.4 + 0.3 + 2.0 + 0.3)
    mid = op.sample(2.5, ROBOT)
    to_distractor = np.asarray(distraction.position) - mid.head.position
    cos = mid.head.forward() @ to_distractor / np.linalg.norm(to_distractor)
    assert cos > 0.99  # looking at it
    assert op.distracted_at(2.5) and not op.distracted_at(1.0) and not op.distracted_at(4.5)
    moved = np.linalg.norm(
        op.sample(3.9, ROBOT).proxy.position - op.sample(1.45, ROBOT).proxy.position
    )
    assert moved > 0.05  # the hand did not stay still
    done = op.sample(op.reach_done_s() + 0.5, ROBOT)
    np.testing.assert_allclose(done.proxy.position, ROBOT.cups[0].position, atol=0.02)


def test_unknown_operator():
    with pytest.raises(ConfigError, match="registered"):
        make_operator("sleepy")
    with pytest.raises(ConfigError):
        SubjectParams(reach_s=0)


def _array_head(op, t, gaze):
    """The head pose as the array form computes it (the reference for the float path)."""
    import math

    from adaptive_autonomy.operators.models import EYE_RANGE_DEG
    from adaptive_autonomy.quaternion import look_rotation, quat_from_axis_angle, quat_multiply

    p, gain = op._plan, op.subject.head_gain
    look = gaze - p["head"]
    if gain < 1.0:
        body = p["start"] - p["head"]
        b, g = body / np.linalg.norm(body), look / np.linalg.norm(look)
        angle = math.acos(min(1.0, max(-1.0, float(b @ g))))
        if angle < 1e-9:
            look = g
        else:
            eyes = min((1.0 - gain) * angle, math.radians(EYE_RANGE_DEG))
            w = (angle - eyes) / angle
            look = (math.sin((1 - w) * angle) * b + math.sin(w * angle) * g) / math.sin(angle)
    base = look_rotation(look)
    wobble = p["gaze_noise"][op._index(t)] * op.subject.head_noise_rad
    angle = float(np.linalg.norm(wobble))
    q = quat_multiply(quat_from_axis_angle(wobble, angle), base) if angle > 0 else base
    return np.concatenate([p["head"], q])


@pytest.mark.parametrize("gain", [1.0, 0.6])
def test_the_head_in_floats_is_the_array_forms_head(gain):
    op = make_operator("distracted", subject=SubjectParams(head_gain=gain, head_noise_rad=0.02))
    op.reset(ROBOT, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for t in np.linspace(0.0, 10.0, 200):
        gaze = np.array([0.75, 0.2, 0.06]) + rng.normal(0, 0.5, 3)
        head = op._head(float(t), gaze)
        want = _array_head(op, float(t), gaze)
        assert_same_but_libm([*head.position.tolist(), *head.wxyz.tolist()], want)


def _array_hand(op, t):
    """The distracted operator's hand as the array form computes it (the reference for
    the float path): reach, drift while away, resume."""
    from adaptive_autonomy.geometry import norm3
    from adaptive_autonomy.operators.scripted import min_jerk

    p = op._plan
    start, goal, away, back = p["start"], p["goal"], p["away"], p["back"]
    route = goal - start
    if t < away:
        return start + op.progress(t) * route
    until = min(t, back)
    held = start + op.progress(op._clock(until)) * route
    toward = np.asarray(op.distraction.position) - held
    toward /= max(norm3(toward), 1e-9)
    drifted = held + toward * op.drift_speed() * (until - away)
    drifted = drifted + p["wander"][op._index(until)] - p["wander"][op._index(away)]
    if t < back:
        return drifted
    left = max(1.0 - op.progress(op._clock(back)), 0.2)
    return drifted + min_jerk((t - back) / (p["reach_s"] * left)) * (goal - drifted)


def _array_endpoint(op, t):
    """The reach's endpoint error as the array form computes it."""
    from adaptive_autonomy.operators.scripted import min_jerk

    p, done = op._plan, op.reach_done_s()
    if t < done:
        return p["primary_error"] * min_jerk(t / done)
    w = min_jerk((t - p["corr_t0"]) / op.subject.correction_s)
    return p["offset_from"] + w * (p["offset_to"] - p["offset_from"])


def _reset_distracted():
    """A distracted operator of one subject, reset for an episode."""
    op = make_operator(
        "distracted", subject=draw_subject(np.random.default_rng(8)),
        distraction=Distraction(1.0, (-0.5, 1.2, 1.2)),
    )  # fmt: skip
    op.reset(ROBOT, np.random.default_rng(9))
    return op


def test_the_hand_and_proxy_in_floats_are_the_array_forms_exactly():
    """The proxy is the hand plus its noise plus the reach's endpoint error, each step as
    numpy's element operations would do it: the same bits."""
    op = _reset_distracted()
    p = op._plan
    away, back = op.distraction_interval()
    times = [*np.linspace(0.0, 12.0, 400).tolist(), away, back, (away + back) / 2]
    for t in times:
        hand = _array_hand(op, t)
        assert list(op._hand(t)) == hand.tolist()
        want = hand + p["hand_noise"][op._index(t)] + _array_endpoint(op, t)
        assert op._proxy(t, op._hand(t)).position.tolist() == want.tolist()


def test_the_noise_rows_are_made_floats_as_samples_reach_them():
    """The noise is drawn whole at reset and made plain floats in blocks as the samples
    reach its rows: whatever order the times come in (past the horizon it repeats), a
    row in floats is the drawn row."""
    op = _reset_distracted()
    p = op._plan
    assert p["filled"] == 0 and p["hand_noise_f"] == []
    for t in (0.0, 0.5, 25.0, 3.0, op.horizon_s + 0.5, op.horizon_s - 0.001):
        op.sample(t, ROBOT)
        i = op._index(t)
        assert i < p["filled"] == len(p["gaze_noise_f"]) <= p["rows"]
        for name in ("hand_noise", "gaze_noise", "aim_noise", "wander"):
            assert p[name + "_f"] == p[name][: p["filled"]].tolist()
    assert p["filled"] == p["rows"] == len(p["hand_noise"])


def test_the_moving_mean_is_the_convolutions_mean_without_blas():
    """The operators' smoothed noise: each row the mean of the ``width`` rows from it on,
    as ``np.convolve`` gives it up to the order of its sum (BLAS's, which the CPU picks)."""
    from adaptive_autonomy.geometry import moving_mean

    raw = np.random.default_rng(3).normal(size=(130, 3))
    for width in (1, 12, 25, 60):
        got = moving_mean(raw, width, 130 - width)
        kernel = np.ones(width) / width
        want = np.stack(
            [np.convolve(raw[:, i], kernel, mode="valid")[: 130 - width] for i in range(3)], 1
        )
        assert got.shape == (130 - width, 3)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
        assert got[5, 1] == sum(raw[5 + j, 1] * (1.0 / width) for j in range(width))
