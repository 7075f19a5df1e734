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


def test_shared_mode_brings_the_built_in_arbitration():
    from adaptive_autonomy.arbitration import SharedAutonomy

    assert isinstance(Pipeline("S").autonomy, SharedAutonomy)
    pipe = Pipeline("I")
    assert pipe.autonomy is None  # made only when mode S is chosen
    pipe.mode = "S"
    assert isinstance(pipe.autonomy, SharedAutonomy)


class _FixedAutonomy:
    """A unit-test stand-in for the autonomy seam: returns a fixed target and speed."""

    def __init__(self, speed):
        self.speed = speed

    def blend(self, sample, user, robot):
        return Pose((1, 1, 1)), self.speed


@pytest.mark.parametrize(
    ("given", "expected"), [(0.4, 0.4), (7.0, 1.0), (-1.0, 0.0), (math.nan, 0.0)]
)
def test_shared_mode_uses_the_seam_and_clamps_its_speed(given, expected):
    pipe = Pipeline("S", autonomy=_FixedAutonomy(given))
    cmd = pipe.step(Sample(0.0, HEAD, PROXY))
    assert cmd.mode is Mode.SHARED and cmd.speed == expected
    np.testing.assert_array_equal(cmd.target.position, [1, 1, 1])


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
