from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.pipeline import RobotState
from adaptive_autonomy.study import StudyConfig, load_config, plan_trials
from adaptive_autonomy.trials.config import dump_toml


def test_the_default_is_the_thesis_study():
    specs = plan_trials(StudyConfig())
    assert len(specs) == 120
    assert {s.subject for s in specs} == set(range(1, 7))
    assert [s.trial for s in specs if s.subject == 1] == list(range(1, 21))


def test_plan_is_reproducible_and_seed_dependent():
    a, b = plan_trials(StudyConfig(seed=5)), plan_trials(StudyConfig(seed=5))
    assert a == b
    c = plan_trials(StudyConfig(seed=6))
    assert [s.condition for s in a] != [s.condition for s in c]


def test_conditions_are_drawn_at_random_per_trial():
    specs = plan_trials(StudyConfig(subjects=20, trials=50))
    counts = Counter(s.condition for s in specs)
    assert set(counts) == {"0D", "0I", "0S", "1D", "1I", "1S"}
    p = 1 / 6  # 1000 trials, six conditions equally likely: each within 5 sd
    for c in counts.values():
        assert abs(c - 1000 * p) < 5 * np.sqrt(1000 * p * (1 - p))
    # Not a fixed pattern: subjects get different sequences, with runs as chance makes them.
    seqs = {tuple(s.condition for s in specs if s.subject == k) for k in range(1, 21)}
    assert len(seqs) == 20
    # Each trial has its own seed and, with a distractor, its own bell and place.
    assert len({s.seed for s in specs}) == len(specs)
    bells = [s.distraction.bell_s for s in specs if s.distraction]
    assert len(set(bells)) == len(bells)


def test_the_mode_is_hidden_from_the_operator():
    robot = RobotState(0.0, Pose((0.5, 0.0, 0.35)), (Pose((0.7, 0.2, 0.06)),))
    spec = next(s for s in plan_trials(StudyConfig()) if s.distractor)
    twins = [replace(spec, mode=m) for m in ("D", "I")]
    traces = []
    for s in twins:
        op = s.operator()
        assert not hasattr(op, "mode")
        op.reset(robot, np.random.default_rng(s.seed))
        traces.append([op.sample(t, robot) for t in np.arange(0, 8, 0.05)])
    for a, b in zip(*traces, strict=True):
        np.testing.assert_array_equal(a.proxy.position, b.proxy.position)
        np.testing.assert_array_equal(a.head.wxyz, b.head.wxyz)


def test_toml_round_trip_and_errors(tmp_path):
    cfg = StudyConfig(subjects=2, trials=3, time_limit_s=12.0)
    path = tmp_path / "study.toml"
    path.write_text(dump_toml(cfg))
    assert load_config(path) == cfg
    # The recommended variant's inference, its table's top off (None, where the preset's is
    # a height), and options of other kinds, come back as they were.
    options = {"surface_z": None, "max_samples": 40, "forward_axis": (0.0, 0.0, -1.0)}
    rec = InferenceConfig.from_dict({**InferenceConfig.preset("recommended").to_dict(), **options})
    cfg = StudyConfig(recommended_inference=rec)
    path.write_text(dump_toml(cfg))
    assert load_config(path) == cfg and load_config(path).recommended_inference.surface_z is None
    path.write_text("[study]\nsubjectz = 3\n")
    with pytest.raises(ConfigError, match="unknown \\[study\\] keys"):
        load_config(path)
    path.write_text("[study\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(path)
    with pytest.raises(ConfigError, match="valid modes"):
        StudyConfig(modes=("D", "Q"))
    assert StudyConfig(modes=("d", "S")).modes == ("D", "S")
    with pytest.raises(ConfigError, match="calibration_seed"):
        StudyConfig(seed=7, calibration_seed=7)
    assert load_config(None) == StudyConfig()


def test_the_example_config_is_the_default():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "study.toml"
    assert load_config(path) == StudyConfig()


def test_the_goal_first_example_is_the_default_study_with_only_that_kind():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "goal-first.toml"
    cfg = load_config(path)
    assert cfg.operators == ("goal_first",)
    assert cfg == replace(StudyConfig(), operators=("goal_first",))
    kinds = {spec.kind for spec in plan_trials(cfg)}
    assert kinds == {"goal_first"}


def _bearings(specs):
    from adaptive_autonomy.operators.models import HEAD_POSITION

    out = []
    for s in specs:
        if s.distraction is not None:
            dx, dy = (s.distraction.position[i] - HEAD_POSITION[i] for i in (0, 1))
            out.append(np.degrees(np.arctan2(dy, dx)) % 360.0)
    return np.array(out)


def test_the_distractor_appears_within_its_bearing_range():
    base = StudyConfig(subjects=10, trials=20)
    default = _bearings(plan_trials(base))
    assert len(default) > 50 and default.min() >= 70.0 and default.max() <= 290.0
    near = replace(base, distractor_azimuth_deg=(35.0, 70.0))
    specs, specs_near = plan_trials(base), plan_trials(near)
    b = _bearings(specs_near)
    assert b.min() >= 35.0 and b.max() <= 70.0 and b.max() - b.min() > 20.0
    # Only where the distractor stands changes: the same draws, in the same order.
    for s, t in zip(specs, specs_near, strict=True):
        assert (s.seed, s.mode, s.distractor, s.params) == (t.seed, t.mode, t.distractor, t.params)
        if s.distraction is not None:
            assert s.distraction.bell_s == t.distraction.bell_s
            assert s.distraction.colour == t.distraction.colour
    # A range past 360 deg wraps: the right side near the table is (290, 325).
    right = _bearings(plan_trials(replace(base, distractor_azimuth_deg=(-70.0, -35.0))))
    assert right.min() >= 290.0 and right.max() <= 325.0


def test_a_bad_distractor_bearing_range_is_one_clear_error(tmp_path):
    for bad in ((70.0,), (80.0, 70.0), (0.0, 400.0), (0.0, float("nan")), ("a", 3.0)):
        with pytest.raises(ConfigError, match="distractor_azimuth_deg"):
            StudyConfig(distractor_azimuth_deg=bad)  # type: ignore[arg-type]
    path = tmp_path / "study.toml"
    path.write_text("[study]\ndistractor_azimuth_deg = 50\n")
    with pytest.raises(ConfigError, match="distractor_azimuth_deg must be a list"):
        load_config(path)
    path.write_text("[study]\ndistractor_azimuth_deg = [35, 70]\n")
    assert load_config(path).distractor_azimuth_deg == (35.0, 70.0)
