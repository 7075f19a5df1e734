from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.operators.latency import LatencyModel
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.trials.session import Session, SessionConfig


@pytest.mark.parametrize("mode", ["D", "I", "S"])
def test_the_scripted_reach_succeeds_through_the_pipeline(cell, mode):
    result = Session(cell, ScriptedReach(), SessionConfig(mode=mode, seconds=8.0)).run(seed=1)
    assert result.success
    assert 1.0 < result.time_s < 8.0
    assert result.path_length_m > 0.1 and result.peak_speed_mps > 0.05
    # 90 Hz samples, those sent more than the link's delay before the end delivered.
    assert 90 * (result.time_s - 0.4) < result.samples <= 90 * result.time_s + 1
    assert 0.0 <= result.mean_alpha <= 1.0


def test_same_seed_same_trajectory_bit_for_bit(cell):
    cfg = SessionConfig(mode="I", seconds=3.0, trace=True, stop_on_success=False)
    a = Session(cell, ScriptedReach(), cfg).run(seed=7)
    b = Session(cell, ScriptedReach(), cfg).run(seed=7)
    c = Session(cell, ScriptedReach(), cfg).run(seed=8)
    assert a.trace is not None and b.trace is not None and c.trace is not None
    assert a.trace.ticks.q.shape == (round(3.0 / cell.dt), 6)
    for key in ("q", "tcp", "speed"):
        np.testing.assert_array_equal(getattr(a.trace.ticks, key), getattr(b.trace.ticks, key))
    np.testing.assert_array_equal(a.trace.samples.alpha, b.trace.samples.alpha)
    assert not np.array_equal(a.trace.ticks.q, c.trace.ticks.q)
    assert (a.path_length_m, a.mean_alpha) == (b.path_length_m, b.mean_alpha)


def test_latency_delays_the_first_motion(cell):
    def first_motion(latency):
        cfg = SessionConfig(
            mode="D", seconds=1.0, trace=True, latency=latency, stop_on_success=False
        )
        r = Session(cell, ScriptedReach(), cfg).run(seed=0)
        moving = np.flatnonzero(r.trace.ticks.speed > 0)
        return r.trace.ticks.t[moving[0]]

    # A sample acts from the first control tick that starts after it arrives; ticks
    # report the time they end.
    assert first_motion(LatencyModel(0.0, 0.0)) <= 2 * cell.dt + 1e-9
    assert 0.3 < first_motion(LatencyModel(0.3, 0.0)) <= 0.3 + 2 * cell.dt + 1e-9


def test_mode_i_holds_while_the_operator_looks_away(cell):
    class LookingAway(ScriptedReach):
        def sample(self, t, robot):
            s = super().sample(t, robot)
            from adaptive_autonomy.geometry import Pose
            from adaptive_autonomy.pipeline import Sample

            # The head turned around: its line passes far from the proxy's.
            back = Pose(s.head.position, (0.0, 0.0, 0.0, 1.0))
            return Sample(s.t, back, s.proxy, s.tracking, s.gripper_closed)

    from adaptive_autonomy.config import InferenceConfig

    focused_cfg = InferenceConfig(distance_scale=0.05, sigma_scale=0.05, rays=True)
    cfg = SessionConfig(mode="I", seconds=4.0, inference=focused_cfg, stop_on_success=False)
    away = Session(cell, LookingAway(), cfg).run(seed=0)
    focused = Session(cell, ScriptedReach(), cfg).run(seed=0)
    assert away.mean_alpha < 0.2 < 0.8 < focused.mean_alpha
    assert away.path_length_m < 0.5 * focused.path_length_m


def test_mode_s_reaches_and_reports_its_metrics_and_holds_when_the_operator_looks_away(cell):
    from adaptive_autonomy.config import InferenceConfig

    focused_cfg = InferenceConfig(distance_scale=0.05, sigma_scale=0.05, rays=True)
    cfg = SessionConfig(mode="S", seconds=6.0, inference=focused_cfg, trace=True)
    r = Session(cell, ScriptedReach(), cfg).run(seed=2)
    assert r.success and r.trace is not None
    tr = r.trace.samples
    assert np.all(np.isfinite(tr.auto_alpha)) and np.all(tr.predicted_goal == 0)
    assert np.all((tr.helpfulness >= -1) & (tr.helpfulness <= 1))
    assert np.all((tr.friendliness >= -1 - 1e-12) & (tr.friendliness <= 1 + 1e-12))
    assert tr.helpfulness.max() > 0.3  # the autonomy heads for the cup
    # The safety property in the simulator: looking away stops the arm in mode S too.
    held = SessionConfig(mode="S", seconds=4.0, inference=focused_cfg, stop_on_success=False)
    away = Session(cell, _LookingAway(), held).run(seed=0)
    focused = Session(cell, ScriptedReach(), held).run(seed=0)
    assert away.path_length_m < 0.5 * focused.path_length_m


class _LookingAway(ScriptedReach):
    def sample(self, t, robot):
        from adaptive_autonomy.geometry import Pose
        from adaptive_autonomy.pipeline import Sample

        s = super().sample(t, robot)
        back = Pose(s.head.position, (0.0, 0.0, 0.0, 1.0))  # the head turned around
        return Sample(s.t, back, s.proxy, s.tracking, s.gripper_closed)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mode": "Q"}, "valid modes"),
        ({"seconds": 0}, "seconds"),
        ({"seconds": 1e9}, r"seconds must be in \(0, 86400\] \(a day"),  # (once ~17 GB per 1e6 s)
        ({"sample_rate_hz": -1}, "sample_rate"),
    ],
)
def test_session_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        SessionConfig(**kwargs)


def test_mode_s_on_three_cups_compares_the_predictors_on_the_same_inputs():
    from adaptive_autonomy.sim import Cell, CellConfig
    from adaptive_autonomy.sim.scene import SceneConfig

    cell3 = Cell(CellConfig(scene=SceneConfig(cups=3)))
    cfg = SessionConfig(mode="S", seconds=8.0, trace=True, compare_predictors=True)
    r = Session(cell3, ScriptedReach(), cfg).run(seed=4)
    assert r.trace is not None
    tr = r.trace.samples
    assert r.success  # the operator's cup: the first
    for key in ("predicted_goal", "predicted_goal_memory", "predicted_goal_amnesic"):
        assert np.all(np.isin(getattr(tr, key), [0, 1, 2])), key
    np.testing.assert_array_equal(tr.predicted_goal, tr.predicted_goal_memory)
    assert tr.predicted_goal_memory[-1] == 0  # at the end, both know the goal
    assert tr.predicted_goal_amnesic[-1] == 0


def test_the_meter_sees_what_the_session_delivers_and_the_listeners_too(cell):
    """One meter, fed per sample and per tick: its mean alpha and sample count are the
    session's; the path while distracted is inside the whole path."""
    from adaptive_autonomy.operators import DistractedOperator
    from adaptive_autonomy.trials.meter import TrialMeter

    op = DistractedOperator()
    meter = TrialMeter(0.5, op.distraction.bell_s)
    seen = []
    cfg = SessionConfig(mode="D", seconds=5.0, stop_on_success=False)
    r = Session(cell, op, cfg, listeners=[lambda s, c, rb: seen.append(s.t)]).run(3, meter=meter)
    assert meter.samples == r.samples == len(seen)
    assert meter.mean_alpha == pytest.approx(r.mean_alpha, abs=1e-12)
    path, peak = meter.distracted_motion()
    assert 0.0 < path < r.path_length_m and 0.0 < peak <= r.peak_speed_mps + 1e-12
    trace = meter.trace()
    start, end = op.distraction_interval()
    inside = (trace.t >= start) & (trace.t < end)
    np.testing.assert_array_equal(trace.distracted, inside.astype(float))
    assert meter.low_alpha_share == np.mean(trace.alpha < 0.5)
    assert 0.0 < meter.low_alpha_share < 1.0  # the look away's samples, at least


def test_a_trial_rows_false_alarms_are_its_low_samples_without_the_distractor(cell):
    """trials.csv's false_alarm_share: a trial without the distractor, its samples with
    alpha below the threshold; a trial with it has none (its low alphas are right)."""
    from adaptive_autonomy.operators.kinds import WorkGazeOperator
    from adaptive_autonomy.study import StudyConfig
    from adaptive_autonomy.trials.meter import TrialMeter, trial_row
    from adaptive_autonomy.trials.protocol import plan_trials

    specs = plan_trials(StudyConfig(subjects=2, trials=6))
    for spec in (
        next(s for s in specs if not s.distractor),
        next(s for s in specs if s.distractor),
    ):
        meter = TrialMeter(0.5, None if spec.distraction is None else spec.distraction.bell_s)
        # Scales of 1 cm: alpha falls below 0.5 often, focused or not.
        tight = InferenceConfig(distance_scale=0.01, sigma_scale=0.01)
        cfg = SessionConfig(mode="D", seconds=4.0, inference=tight)
        Session(cell, WorkGazeOperator(distraction=spec.distraction), cfg).run(1, meter=meter)
        row = trial_row(spec, "x", "simulated", 1, False, 4.0, 4.0, meter)
        if spec.distraction is None:
            share = float(np.mean(meter.trace().alpha < 0.5))
            assert row["false_alarm_share"] == share and 0.0 < share < 1.0
        else:
            assert row["false_alarm_share"] == ""


def test_a_distracted_s_trial_stops_then_resumes_and_succeeds(cell):
    """The recommended preset: the arm stops while the operator looks away and resumes
    once the operator looks back, and the reach succeeds."""
    from adaptive_autonomy.operators import DistractedOperator
    from adaptive_autonomy.trials.meter import TrialMeter

    op = DistractedOperator()
    meter = TrialMeter(0.5, op.distraction.bell_s)
    cfg = SessionConfig(mode="S", seconds=20.0)  # the default preset: recommended
    r = Session(cell, op, cfg).run(4, meter=meter)
    start, end = op.distraction_interval()
    assert r.success and r.time_s > end
    trace = meter.trace()
    away = (trace.t > start + 0.3) & (trace.t < end)
    assert np.all(trace.alpha[away] < 0.5)  # stopped while away
    path, _ = meter.distracted_motion()
    teleop = TrialMeter(0.5, op.distraction.bell_s)
    Session(cell, DistractedOperator(), SessionConfig(mode="D", seconds=20.0)).run(4, meter=teleop)
    assert path < 0.5 * teleop.distracted_motion()[0]  # the same trial in D moves far more


def test_control_ticks_of_four_physics_steps_reach_as_ticks_of_one_do():
    """The controller at 125 Hz (the default) against 500 Hz, the physics at 500 Hz in
    both: the same reaches, to within a few control ticks and a few millimetres."""
    from adaptive_autonomy.sim import Cell, CellConfig

    fine, coarse = Cell(CellConfig(substeps=1)), Cell()
    assert fine.dt == pytest.approx(0.002) and coarse.dt == pytest.approx(0.008)
    assert coarse.physics_dt == fine.physics_dt == pytest.approx(0.002)
    try:
        for mode in ("D", "I", "S"):
            cfg = SessionConfig(mode=mode, seconds=8.0)
            a = Session(fine, ScriptedReach(), cfg).run(seed=3)
            b = Session(coarse, ScriptedReach(), cfg).run(seed=3)
            assert a.success and b.success
            assert b.time_s == pytest.approx(a.time_s, abs=4 * coarse.dt)
            assert b.path_length_m == pytest.approx(a.path_length_m, rel=0.02)
            assert b.ticks * coarse.dt == pytest.approx(a.ticks * fine.dt, abs=4 * coarse.dt)
    finally:
        fine.close()
        coarse.close()


@pytest.mark.parametrize("substeps", [0, -1, 2.5, 51])
def test_substeps_out_of_range_are_refused(substeps):
    from adaptive_autonomy.sim import CellConfig

    with pytest.raises(ConfigError, match="substeps"):
        CellConfig(substeps=substeps)


@pytest.mark.parametrize("enabled", [True, False])
def test_an_episode_pauses_the_garbage_collector_and_leaves_it_as_it_was(cell, enabled):
    """The cyclic collector is off while the episode runs (its passes cost a tenth of a
    trial) and as it was afterwards, whether the episode ends or raises."""
    import gc

    seen: list[bool] = []
    cfg = SessionConfig(mode="D", seconds=0.5)
    listen = [lambda s, c, rb: seen.append(gc.isenabled())]
    (gc.enable if enabled else gc.disable)()
    try:
        Session(cell, ScriptedReach(), cfg, listeners=listen).run(0)
        assert seen and not any(seen)
        assert gc.isenabled() is enabled

        def boom(s, c, rb):
            raise RuntimeError("listener failed")

        with pytest.raises(RuntimeError, match="listener failed"):
            Session(cell, ScriptedReach(), cfg, listeners=[boom]).run(0)
        assert gc.isenabled() is enabled
    finally:
        gc.enable()


def test_the_send_times_are_header_stamps_shared_read_only():
    """Every episode of a rate and length shares one list of send times, each as a
    message header holds it, and no episode can change it."""
    from adaptive_autonomy.transport.messages import stamp_seconds
    from adaptive_autonomy.trials.session import _send_times

    sends, floats = _send_times(1.0 / 90.0, 1801)
    assert _send_times(1.0 / 90.0, 1801)[0] is sends
    assert floats == tuple(stamp_seconds(k / 90.0) for k in range(1801))
    assert sends.tolist() == list(floats)
    with pytest.raises(ValueError):
        sends[3] = 0.0


def test_an_episode_stopped_after_the_look_away_measures_it_as_the_whole_one(cell):
    """With ``stop_after_look_away`` the episode ends at the first tick past the end of
    the look away, and the path and peak while distracted are the whole episode's, to
    the bit (the study's floors run so)."""
    from adaptive_autonomy.operators import Distraction, draw_subject, make_operator
    from adaptive_autonomy.trials.meter import TrialMeter

    def run(stop: bool):
        op = make_operator(
            "distracted", subject=draw_subject(np.random.default_rng(4)),
            distraction=Distraction(0.8, (-0.5, 1.2, 1.2)),
        )  # fmt: skip
        cfg = SessionConfig(mode="D", seconds=8.0, stop_on_success=False,
                            stop_after_look_away=stop)  # fmt: skip
        meter = TrialMeter()
        result = Session(cell, op, cfg).run(5, meter=meter)
        return result, meter.distracted_motion(), op.distraction_interval()

    whole, motion, (_, end) = run(False)
    short, motion_short, _interval = run(True)
    assert whole.ticks == round(8.0 / cell.dt) and motion[0] > 0.0
    assert motion_short == motion
    assert (short.ticks - 1) * cell.dt >= end > (short.ticks - 2) * cell.dt


@pytest.mark.parametrize("mode", ["D", "I", "S"])
def test_an_episode_leaves_almost_nothing_for_the_cyclic_collector(cell, mode):
    """The collector is paused through an episode, which is safe only while the
    episode's objects go by reference counting: a reference cycle made per sample would
    leave hundreds here (a 4 s episode has 360 samples and 500 ticks)."""
    import gc

    gc.collect()
    cfg = SessionConfig(mode=mode, seconds=4.0, stop_on_success=False, trace=True)
    Session(cell, ScriptedReach(), cfg).run(2)
    assert gc.collect() < 50
