"""Every operator kind runs in the cell, with and without a distractor, finite and the
same under the same seed (the registry-wide check), and each does what it is for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.operators import KINDS, Distraction, SubjectParams
from adaptive_autonomy.operators.kinds import GlanceOperator, MovingAwayOperator

BELL = Distraction(1.0, (-0.5, 1.2, 1.2))


def _run(cell, op, mode="D", seed=3):
    from adaptive_autonomy.trials.meter import TrialMeter
    from adaptive_autonomy.trials.session import Session, SessionConfig

    meter = TrialMeter()
    samples = []
    cfg = SessionConfig(mode=mode, seconds=8.0, stop_on_success=False)
    Session(cell, op, cfg, listeners=[lambda s, c, r: samples.append(s)]).run(seed, meter=meter)
    return samples, meter


@pytest.mark.parametrize("distraction", [None, BELL], ids=["no bell", "bell"])
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_runs_finite_and_repeats(cell, kind, distraction):
    def once():
        samples, _ = _run(cell, KINDS[kind](subject=SubjectParams(), distraction=distraction))
        return np.array([[*s.head.position, *s.head.wxyz, *s.proxy.position] for s in samples])

    a, b = once(), once()
    assert a.size and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, b)


def test_without_a_bell_the_glance_and_moving_away_kinds_are_the_focused_operator(cell):
    """The two kinds differ from the standard operator only in how they look away, so
    their focused trials are the standard focused operator's, sample for sample and in
    the arm's path, in both modes (docs/study.md rests its reading of the audit's
    per-kind focused figures on this)."""
    from adaptive_autonomy.operators import FocusedOperator
    from adaptive_autonomy.trials.session import Session, SessionConfig

    subject = SubjectParams(reach_s=2.4, reaction_s=0.4, hand_noise_m=0.004)

    def run(op, mode):
        samples = []
        cfg = SessionConfig(mode=mode, seconds=6.0)
        out = Session(cell, op, cfg, listeners=[lambda s, c, r: samples.append(s)]).run(5)
        rows = [[s.t, *s.head.position, *s.head.wxyz, *s.proxy.position] for s in samples]
        return np.array(rows), (out.success, out.time_s, out.path_length_m, out.mean_alpha)

    for mode in "DI":
        want, want_out = run(FocusedOperator(subject=subject), mode)
        assert want_out[0]  # the reach succeeds: the comparison covers a whole trial
        for kind in (GlanceOperator, MovingAwayOperator):
            got, got_out = run(kind(subject=subject, distraction=None), mode)
            np.testing.assert_array_equal(got, want)
            assert got_out == want_out
    # and a bell makes them differ (the comparison can fail)
    got, _ = run(GlanceOperator(subject=subject, distraction=BELL), "D")
    assert not np.array_equal(got[: len(want), 4:8], want[: len(got), 4:8])


def test_a_glance_is_short_and_the_hand_keeps_reaching(cell):
    op = GlanceOperator(subject=SubjectParams(turn_s=0.3), distraction=BELL, glance_s=0.3)
    samples, _ = _run(cell, op)
    start, end = op.distraction_interval()
    assert end - start == pytest.approx(0.9)
    hand = np.array([s.proxy.position for s in samples])
    t = np.array([s.t for s in samples])
    moving = np.linalg.norm(np.diff(hand[(t > start) & (t < end)], axis=0), axis=1).sum()
    assert moving > 0.03  # still reaching while the head is away


def test_moving_away_moves_the_hand_fast_while_the_head_is_away(cell):
    slow = MovingAwayOperator(subject=SubjectParams(), distraction=BELL, moving_mps=0.05)
    fast = MovingAwayOperator(subject=SubjectParams(), distraction=BELL, moving_mps=0.2)
    paths = []
    for op in (slow, fast):
        samples, _ = _run(cell, op)
        start, end = op.distraction_interval()
        hand = np.array([s.proxy.position for s in samples if start <= s.t < end])
        paths.append(np.linalg.norm(hand[-1] - hand[0]))  # how far the hand went
    assert paths[1] > 2.5 * paths[0]


def test_the_closed_loop_operator_closes_only_at_the_cup(cell):
    from adaptive_autonomy.operators.kinds import ClosedLoopOperator

    op = ClosedLoopOperator(subject=SubjectParams())
    from adaptive_autonomy.trials.session import Session, SessionConfig

    seen = []
    cfg = SessionConfig(mode="I", seconds=8.0, stop_on_success=False)
    r = Session(cell, op, cfg, listeners=[lambda s, c, rb: seen.append((s, rb))]).run(2)
    assert r.success
    closing = next(i for i, (s, _) in enumerate(seen) if s.gripper_closed)
    gap = np.linalg.norm(seen[closing][1].gripper.position - seen[closing][1].cups[0].position)
    assert gap < op.close_radius_m and math.isfinite(gap)  # what it saw, through the link
    assert all(s.gripper_closed for s, _ in seen[closing:])  # and it stays closed


def test_the_goal_first_operator_looks_at_the_cup_from_early_in_the_reach(cell):
    """Its head is on the hand's start until look_s, then on the cup in one gaze shift,
    and stays there while the hand is still on the way; not in the default mix."""
    from adaptive_autonomy.operators.kinds import GoalFirstOperator
    from adaptive_autonomy.trials.config import StudyConfig

    op = GoalFirstOperator(subject=SubjectParams(head_gain=1.0), look_s=0.3)
    samples, _ = _run(cell, op)
    cup, start = cell.state().cup.position, samples[0].proxy.position

    def off(s, point):  # the angle between the head's ray and the point, [deg]
        ray, to = s.head.forward(), point - s.head.position
        return math.degrees(math.acos(np.clip(ray @ to / np.linalg.norm(to), -1.0, 1.0)))

    early = [s for s in samples if s.t < 0.3]
    later = [s for s in samples if 0.35 < s.t < 1.0]
    assert max(off(s, start) for s in early) < 3.0
    assert max(off(s, cup) for s in later) < 3.0
    hand_gap = [np.linalg.norm(s.proxy.position - cup) for s in later]
    assert min(hand_gap) > 0.05  # the hand is still on its way
    assert "goal_first" not in StudyConfig().operators
