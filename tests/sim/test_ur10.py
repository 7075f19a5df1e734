from __future__ import annotations

import mujoco
import numpy as np

from adaptive_autonomy.sim import ur10


def test_model_kinematics_equal_the_dh_formula(cell):
    rng = np.random.default_rng(0)
    m, d = cell.model, cell.data
    flange = m.body("flange").id
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[cell.controller.qadr] = q
        mujoco.mj_kinematics(m, d)
        t = ur10.forward_kinematics(q)
        assert np.max(np.abs(d.xpos[flange] - t[:3, 3])) < 1e-9
        assert np.max(np.abs(d.xmat[flange].reshape(3, 3) - t[:3, :3])) < 1e-9


def test_dh_zero_configuration_is_the_published_one():
    # At q = 0 the UR10 lies stretched along -x: x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
    t = ur10.forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(
        t[:3, 3], [-0.612 - 0.5723, -(0.163941 + 0.0922), 0.1273 - 0.1157], atol=1e-12
    )


def test_published_masses_and_limits_are_in_the_model(cell):
    m = cell.model
    masses = [m.body_mass[m.body(f"link{i}").id] for i in range(1, 7)]
    np.testing.assert_allclose(masses, ur10.MASSES)
    for name, (lo, hi) in zip(ur10.JOINTS, ur10.RANGES, strict=True):
        np.testing.assert_allclose(m.jnt_range[m.joint(name).id], [lo, hi])
    np.testing.assert_allclose(np.degrees(ur10.VMAX), [120, 120, 120, 180, 180, 180])


def test_gravity_is_compensated(cell):
    m = cell.model
    arm = [m.body(f"link{i}").id for i in range(1, 7)] + [m.body("gripper").id]
    assert np.all(m.body_gravcomp[arm] == 1.0)
