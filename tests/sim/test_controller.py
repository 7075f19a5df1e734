from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.sim import ControllerConfig, ControlStatus
from adaptive_autonomy.sim.ur10 import HOME, VMAX, forward_kinematics

VMAX_A = np.array(VMAX)
TCP_IN_FLANGE = np.array([0.0, 0.0, 0.11])
TCP_ROT = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # columns in flange


def _tcp_pose(q):
    t = forward_kinematics(q)
    from adaptive_autonomy.quaternion import matrix_to_quat

    return t[:3, 3] + t[:3, :3] @ TCP_IN_FLANGE, matrix_to_quat(t[:3, :3] @ TCP_ROT)


def _reachable_targets(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = np.array(HOME) + rng.uniform(-0.6, 0.6, 6)
        p, quat = _tcp_pose(q)
        if 0.15 < p[2] < 1.0 and np.linalg.norm(p[:2]) > 0.35:
            out.append((p, quat))
    return out


def _run_to(cell, target, quat, speed, seconds, check_speed=True):
    """Step toward a target; returns the time it took to get within 5 mm, or None."""
    cap = speed * VMAX_A
    for i in range(int(seconds / cell.dt)):
        cell.step_toward(target, quat, speed, False)
        qd = cell.data.qvel[cell.controller.dofs]
        if check_speed:
            assert np.all(np.abs(cell.controller.qd_cmd) <= cap + 1e-12)  # commanded
            assert np.all(np.abs(qd) <= cap)  # and measured, at every step
        if np.linalg.norm(cell.tcp_position() - target) < 0.005:
            return (i + 1) * cell.dt
    return None


def test_alpha_zero_holds_exactly_still(cell):
    q0 = cell.data.qpos[cell.controller.qadr].copy()
    far = np.array([0.9, 0.6, 0.9])
    for _ in range(int(2.0 / cell.dt)):
        status = cell.step_toward(far, np.array([1.0, 0, 0, 0]), 0.0, False)
        assert status & ControlStatus.HOLDING
    motion = np.max(np.abs(cell.data.qpos[cell.controller.qadr] - q0))
    assert motion < 1e-9


def test_twenty_random_targets_are_reached_within_5mm_never_too_fast(cell):
    for p, quat in _reachable_targets(20, seed=1):
        cell.reset(0)
        t = _run_to(cell, p, quat, 1.0, 8.0)
        assert t is not None, f"did not reach {p}"


def test_time_to_reach_grows_as_alpha_falls(cell):
    p, quat = _reachable_targets(1, seed=2)[0]
    times = []
    for alpha in (1.0, 0.5, 0.25):
        cell.reset(0)
        t = _run_to(cell, p, quat, alpha, 20.0)
        assert t is not None
        times.append(t)
    assert times[0] < times[1] < times[2]


def test_a_step_in_alpha_is_acceleration_limited(cell):
    accel = np.array(ControllerConfig().accel)
    target = np.array([0.6, -0.4, 0.3])
    prev = np.zeros(6)
    for i in range(200):
        speed = 0.0 if i < 20 else 1.0
        cell.step_toward(target, np.array([1.0, 0, 0, 0]), speed, False)
        qd = cell.controller.qd_cmd
        assert np.all(np.abs(qd - prev) <= accel * cell.dt + 1e-12)
        prev = qd.copy()
    # And a drop in alpha slows the arm at once.
    cell.step_toward(target, np.array([1.0, 0, 0, 0]), 0.1, False)
    assert np.all(np.abs(cell.controller.qd_cmd) <= 0.1 * VMAX_A + 1e-12)


@pytest.mark.parametrize(
    "target",
    [
        (np.array([math.nan, 0.0, 0.5]), np.array([1.0, 0, 0, 0])),
        (np.array([0.5, 0.0, math.inf]), np.array([1.0, 0, 0, 0])),
        (np.array([0.5, 0.0, 0.5]), np.array([0.0, 0, 0, 0])),
        (np.array([0.5, 0.0, 0.5]), np.array([math.nan, 0, 0, 0])),
    ],
)
def test_invalid_target_holds_with_status(cell, target):
    q0 = cell.data.qpos[cell.controller.qadr].copy()
    for _ in range(250):
        status = cell.step_toward(*target, 1.0, False)
        assert status & ControlStatus.INVALID_TARGET and status & ControlStatus.HOLDING
    assert np.max(np.abs(cell.data.qpos[cell.controller.qadr] - q0)) < 1e-9
    assert cell.state().status & ControlStatus.INVALID_TARGET


def test_targets_outside_the_workspace_are_clamped(cell):
    cfg = ControllerConfig()
    status = cell.step_toward(np.array([0.5, 0.0, -0.5]), np.array([1.0, 0, 0, 0]), 1.0, False)
    assert status & ControlStatus.CLAMPED
    for _ in range(2500):
        cell.step_toward(np.array([0.5, 0.0, -0.5]), np.array([1.0, 0, 0, 0]), 1.0, False)
    assert cell.tcp_position()[2] > cfg.workspace_lo[2] - 0.005  # never into the table


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"position_gain": 0}, "position_gain"),
        ({"vmax": (1, 2)}, "vmax"),
        ({"velocity_margin": 1.5}, "velocity_margin"),
        ({"workspace_lo": (2, 0, 0)}, "workspace_lo"),
    ],
)
def test_controller_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ControllerConfig(**kwargs)
