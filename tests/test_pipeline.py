from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy import Command, Mode, Pipeline, Pose, RobotState, Sample
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.quaternion import look_rotation, same_rotation
from adaptive_autonomy.synthetic import synthetic_session

HEAD = Pose((0, 0, 1.5), look_rotation((1, 0, -0.5)))
PROXY = Pose((0.5, -0.5, 1.0), look_rotation((0.5, 0.5, 0.0)))


def test_mode_parse():
    assert Mode.parse("d") is Mode.TELEOPERATION
    assert Mode.parse("inference") is Mode.INFERENCE
    with pytest.raises(ConfigError, match="valid modes"):
        Mode.parse("X")


def test_teleoperation_follows_the_proxy_at_full_speed():
    pipe = Pipeline("D")
    cmd = pipe.step(Sample(0.0, HEAD, Pose(PROXY.position, 2 * PROXY.wxyz)))
    assert isinstance(cmd, Command)
    assert cmd.speed == 1.0 and not cmd.holds
    np.testing.assert_array_equal(cmd.target.position, PROXY.position)
    assert same_rotation(cmd.target.wxyz, PROXY.wxyz)
    assert np.linalg.norm(cmd.target.wxyz) == pytest.approx(1.0)
    # Teleoperation does not need the head: a bad head does not stop it.
    cmd = pipe.step(Sample(0.1, Pose((np.nan, 0, 0)), PROXY))
    assert cmd.speed == 1.0
    assert cmd.user.status.rejected


def test_inference_follows_the_rubber_target_at_alpha():
    pipe = Pipeline("I")
    cmd = pipe.step(Sample(0.0, HEAD, PROXY))
    assert cmd.speed == cmd.user.alpha > 0
    assert cmd.target == cmd.user.rubber


def test_bad_input_holds_at_the_last_target():
    pipe = Pipeline("I")
    good = pipe.step(Sample(0.0, HEAD, PROXY))
    for sample in (
        Sample(0.1, HEAD, Pose((0, 0, 0), (0, 0, 0, 0))),
        Sample(math.nan, HEAD, PROXY),
        Sample(0.0, HEAD, PROXY),  # time repeated
    ):
        cmd = pipe.step(sample)
        assert cmd.holds and cmd.hold_reason and "rejected" in cmd.hold_reason
        assert cmd.target == good.target
        assert math.isfinite(cmd.t)
    tele = Pipeline("D")
    cmd = tele.step(Sample(0.0, HEAD, Pose((np.inf, 0, 0))), RobotState(0.0, Pose((1, 2, 3))))
    assert cmd.holds and cmd.hold_reason == "invalid proxy pose"
    np.testing.assert_array_equal(cmd.target.position, [1, 2, 3])  # holds where the robot is


def test_tracking_off_holds():
    for mode in ("D", "I"):
        pipe = Pipeline(mode)
        first = pipe.step(Sample(0.0, HEAD, PROXY))
        moved = Pose(PROXY.position + 0.2, PROXY.wxyz)
        cmd = pipe.step(Sample(0.1, HEAD, moved, tracking=False, gripper_closed=True))
        assert cmd.holds and cmd.hold_reason == "tracking off"
        assert cmd.target == first.target
        assert cmd.gripper_closed


def test_the_pipeline_composes_the_three_stages():
    from adaptive_autonomy.stages import ArbitrationStage, AutonomyStage, UserStage

    pipe = Pipeline("I")
    assert isinstance(pipe.user, UserStage)
    assert isinstance(pipe.autonomy, AutonomyStage)
    assert isinstance(pipe.arbitration, ArbitrationStage)
    assert pipe.inference is pipe.user.inference


@pytest.mark.parametrize(
    ("alpha", "expected"), [(0.55, 0.5), (0.9, 1.0), (0.2, 0.0), (math.nan, 0.0), (-3.0, 0.0)]
)
def test_the_arbitration_gates_mode_s_by_the_user_alpha_alone(alpha, expected):
    from adaptive_autonomy.arbitration import SpeedPolicy
    from adaptive_autonomy.stages import ArbitrationStage

    arb = ArbitrationStage(SpeedPolicy(0.3, 0.8))
    rubber, auto = Pose((1, 0, 0)), Pose((0, 1, 0))
    d = arb.step(Mode.SHARED, PROXY, rubber, alpha, auto, 1.0, gripper=Pose((5, 5, 5)))
    assert d.speed == pytest.approx(expected)
    if expected > 0:  # the autonomy's alpha 1: its target, whatever the user's alpha
        np.testing.assert_array_equal(d.target.position, [0, 1, 0])
    else:  # no speed: the arm holds where it is, and says why
        np.testing.assert_array_equal(d.target.position, [5, 5, 5])
        assert d.hold_reason == "no confidence"


def test_the_arbitration_holds_the_last_target_when_speed_drops_to_zero():
    from adaptive_autonomy.stages import ArbitrationStage

    arb = ArbitrationStage()
    first = arb.step(Mode.INFERENCE, PROXY, Pose((1, 2, 3)), 0.7)
    assert first.speed == 0.7 and first.hold_reason is None
    held = arb.step(Mode.INFERENCE, PROXY, Pose((9, 9, 9)), 0.0)
    assert held.speed == 0.0 and held.target == first.target
    off = arb.step(Mode.TELEOPERATION, PROXY, Pose((9, 9, 9)), 1.0, tracking=False)
    assert off.hold_reason == "tracking off" and off.target == first.target
    arb.reset()
    assert arb.step(Mode.INFERENCE, PROXY, Pose((9, 9, 9)), 0.0).target == Pose.identity()


@pytest.mark.parametrize("mode", [m for m in Mode if m is not Mode.SHARED])
def test_every_mode_runs_finite_and_repeats_exactly(mode):
    """The registry-wide check: every mode on the synthetic session, twice."""

    def run():
        s = synthetic_session(seed=11, focused_s=2.0, distracted_s=2.0).samples
        pipe = Pipeline(mode)
        out = []
        for i in range(len(s)):
            cmd = pipe.step(
                Sample(
                    s.t[i],
                    Pose(s.head_pos[i], s.head_wxyz[i]),
                    Pose(s.proxy_pos[i], s.proxy_wxyz[i]),
                )
            )
            out.append((cmd.speed, *cmd.target.position.tolist(), *cmd.target.wxyz.tolist()))
        return np.array(out)

    a, b = run(), run()
    assert np.all(np.isfinite(a))
    assert np.all((a[:, 0] >= 0) & (a[:, 0] <= 1))
    np.testing.assert_array_equal(a, b)


def test_a_pipeline_from_a_preset_takes_its_inference_and_its_speed_rules():
    from adaptive_autonomy import InferenceConfig

    thesis, recommended = Pipeline.from_preset("thesis"), Pipeline.from_preset("recommended")
    assert thesis.user.config == InferenceConfig()
    assert recommended.user.config == InferenceConfig.preset("recommended")
    # Mode I: the thesis moves at alpha; the recommended preset at full speed above 0.6.
    d_t = thesis.arbitration.step(Mode.INFERENCE, PROXY, Pose((1, 0, 0)), 0.7)
    d_r = recommended.arbitration.step(Mode.INFERENCE, PROXY, Pose((1, 0, 0)), 0.7)
    assert d_t.speed == pytest.approx(0.7) and d_r.speed == 1.0
