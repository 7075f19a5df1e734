"""The population's motor behaviour: corrective submovements closed loop on the gripper
seen, move-and-wait, practice, trial-to-trial variability, the head's share of a gaze
shift and the hand's pace while the head is away."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import Distraction, SubjectParams, draw_subject, make_operator
from adaptive_autonomy.operators.models import EYE_RANGE_DEG, HEAD_POSITION, ON_TARGET_M
from adaptive_autonomy.operators.subject import POPULATION, on_trial
from adaptive_autonomy.pipeline import RobotState

START = np.array([0.5, 0.0, 0.35])
CUP = Pose((0.75, 0.2, 0.06))


def _run(op, seconds, arm_offset=(0.0, 0.0, 0.0), delay_ticks=0):
    """Drive the operator with an arm that reaches the proxy ``delay_ticks`` later and
    ``arm_offset`` away from it (an arm whose target is not the proxy, as in mode I)."""
    op.reset(RobotState(0.0, Pose(START), (CUP,)), np.random.default_rng(3))
    proxies, samples = [START.copy()], []
    for t in np.arange(0.0, seconds, 1 / 90):
        seen = proxies[max(0, len(proxies) - 1 - delay_ticks)] + np.asarray(arm_offset)
        s = op.sample(float(t), RobotState(float(t), Pose(seen), (CUP,)))
        proxies.append(s.proxy.position.copy())
        samples.append(s)
    return samples, np.array(proxies[1:])


def test_the_primary_reach_undershoots_and_a_correction_reaches_the_cup():
    subject = SubjectParams(reach_s=2.0, hand_noise_m=0.0, undershoot=0.2)
    samples, proxies = _run(make_operator("focused", subject=subject), 6.0)
    route = CUP.position - START
    at_end = proxies[int(2.0 * 90)]  # the primary reach done: 20 % short
    np.testing.assert_allclose(at_end, CUP.position - 0.2 * route, atol=1e-3)
    assert np.linalg.norm(proxies[-1] - CUP.position) <= ON_TARGET_M
    assert samples[-1].gripper_closed and not samples[int(2.0 * 90)].gripper_closed


def test_corrections_follow_the_gripper_seen_not_the_proxy():
    # The arm ends 5 cm beside the proxy: the operator moves the proxy until the gripper
    # it sees is on the cup.
    subject = SubjectParams(reach_s=2.0, hand_noise_m=0.0)
    offset = np.array([0.0, 0.05, 0.0])
    _, proxies = _run(make_operator("focused", subject=subject), 8.0, offset, delay_ticks=13)
    assert np.linalg.norm(proxies[-1] + offset - CUP.position) <= ON_TARGET_M
    assert np.linalg.norm(proxies[-1] - CUP.position) > 0.03  # the proxy is not on it


def test_move_and_wait_no_correction_while_the_seen_gripper_moves():
    subject = SubjectParams(reach_s=2.0, hand_noise_m=0.0, undershoot=0.2)
    op = make_operator("focused", subject=subject)
    op.reset(RobotState(0.0, Pose(START), (CUP,)), np.random.default_rng(3))
    for t in np.arange(0.0, 6.0, 1 / 90):  # the gripper seen keeps moving, 5 cm/s
        moving = START + np.array([0.05 * t, 0.0, 0.0])
        s = op.sample(float(t), RobotState(float(t), Pose(moving), (CUP,)))
    route = CUP.position - START
    np.testing.assert_allclose(s.proxy.position, CUP.position - 0.2 * route, atol=1e-9)


def test_practice_shortens_the_reach_by_the_power_law():
    p = SubjectParams(reach_s=4.0, practice=0.2)
    assert on_trial(p, 1) is p
    assert on_trial(p, 10).reach_s == pytest.approx(4.0 * 10**-0.2)
    assert on_trial(SubjectParams(), 10) == SubjectParams()


def test_the_reach_varies_per_trial_around_its_mean():
    subject = SubjectParams(reach_s=3.0, reach_cv=0.25)
    durations = []
    for seed in range(400):
        op = make_operator("focused", subject=subject)
        op.reset(RobotState(0.0, Pose(START), (CUP,)), np.random.default_rng(seed))
        durations.append(op.reach_done_s())
    d = np.array(durations)
    assert d.mean() == pytest.approx(3.0, rel=0.05)
    assert d.std() / d.mean() == pytest.approx(0.25, rel=0.2)


@pytest.mark.parametrize("gain", [1.0, 0.7])
def test_the_head_makes_its_share_of_the_gaze_shift(gain):
    subject = SubjectParams(head_noise_rad=0.0, head_gain=gain)
    op = make_operator("focused", subject=subject)
    op.reset(RobotState(0.0, Pose(START), (CUP,)), np.random.default_rng(0))
    head = np.asarray(HEAD_POSITION)
    body = (START - head) / np.linalg.norm(START - head)
    for look in (CUP.position - head, np.array([-1.0, 1.0, 0.3])):  # near, and far off
        g = look / np.linalg.norm(look)
        h = np.asarray(op._head_direction(tuple(look.tolist())))
        shift = math.acos(np.clip(body @ g, -1, 1))
        eyes = math.acos(np.clip(h @ g / np.linalg.norm(h), -1, 1))
        want = min((1 - gain) * shift, math.radians(EYE_RANGE_DEG))
        assert eyes == pytest.approx(want, abs=1e-6)


def test_the_hand_goes_on_at_its_pace_while_the_head_is_away():
    def moved(pace):
        subject = SubjectParams(
            reach_s=3.0, hand_noise_m=0.0, drift_mps=0.0, wander_m=0.0, away_pace=pace
        )
        op = make_operator("distracted", subject=subject,
                           distraction=Distraction(0.5, (-0.5, 1.2, 1.2)))  # fmt: skip
        _, proxies = _run(op, 4.0)
        away, back = op.distraction_interval()
        i, j = int(away * 90) + 2, int(back * 90) - 2
        return float(np.linalg.norm(proxies[j] - proxies[i]))

    assert moved(0.0) < 1e-6
    assert moved(0.5) > 0.02


def test_the_population_draws_within_its_ranges():
    for seed in range(20):
        p = draw_subject(np.random.default_rng(seed))
        for name, (lo, hi) in POPULATION.items():
            assert lo <= getattr(p, name) <= hi, name
    with pytest.raises(ConfigError):
        SubjectParams(head_gain=1.5)
