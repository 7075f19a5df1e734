"""The IK tick's arithmetic: compiled (numba) and in Python it gives the same numbers, so
a trial does not depend on whether numba is installed; its rotation error is MuJoCo's;
and the single-vector fast paths of quaternion.py equal their array forms bit for bit."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from adaptive_autonomy.quaternion import look_rotation, matrix_to_quat, quat_multiply
from adaptive_autonomy.sim import ik_kernel


def _case(rng: np.random.Generator) -> tuple:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    mat = np.empty(9)
    r = rng.normal(size=4)
    mujoco.mju_quat2Mat(mat, r / np.linalg.norm(r))
    target = np.concatenate([rng.uniform(-1.5, 1.5, 3), q])
    limits = np.array([-1.2, -1.2, 0.02, 1.2, 1.2, 1.3, 0.0, 0.0, 0.1273, 1.25])
    params = ik_kernel.pack_params(
        np.full(6, 2.0), np.full(6, 4.0), np.full(6, -6.0), np.full(6, 6.0), limits,
        np.arange(6), 0.05**2, 6.0, 4.0 / 6.0,
    )  # fmt: skip
    jacp, jacr = rng.normal(size=(3, 8)), rng.normal(size=(3, 8))
    q_ref, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
    return target, params, rng.normal(size=3), mat, jacp, jacr, q_ref, qd


@pytest.mark.skipif(not ik_kernel.COMPILED, reason="numba is not installed (extra [fast])")
def test_compiled_and_python_ticks_give_the_same_numbers() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        target, params, xpos, mat, jacp, jacr, q_ref, qd = _case(rng)
        speed = float(rng.uniform(0.05, 1.0))
        outs = []
        for fn in (ik_kernel.tick, ik_kernel._tick):
            q, v, work = q_ref.copy(), qd.copy(), np.zeros((ik_kernel.WORK_ROWS, 6))
            status = fn(target, params, xpos, mat, jacp, jacr, q, v, work, speed, 0.002)
            outs.append((status, q.tolist(), v.tolist(), work.tolist()))
        assert outs[0] == outs[1]


def test_the_rotation_error_is_mujocos() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        target, params, xpos, mat, *_ = _case(rng)
        err = np.zeros(6)
        ik_kernel._task_error(target, params[30:40], xpos, mat, 1.0, err)
        cur, want = np.empty(4), np.empty(3)
        mujoco.mju_mat2Quat(cur, mat)
        mujoco.mju_negQuat(cur, cur)
        e = np.empty(4)
        mujoco.mju_mulQuat(e, target[3:], cur)
        if e[0] < 0:
            e *= -1
        mujoco.mju_quat2Vel(want, e, 1.0)
        np.testing.assert_allclose(err[3:], want, atol=1e-12)
        assert np.linalg.norm(want) <= math.pi + 1e-12


def test_single_vector_fast_paths_equal_the_array_forms() -> None:
    rng = np.random.default_rng(2)
    dirs = rng.normal(size=(300, 3))
    dirs[:5] = [(0, 0, 1), (0, 0, -2), (1, 0, 0), (0, -1, 0), (1e-9, 0, 1)]
    batch = look_rotation(dirs)
    for d, want in zip(dirs, batch, strict=True):
        assert look_rotation(d).tolist() == want.tolist()
        assert look_rotation(tuple(d.tolist())).tolist() == want.tolist()
    qs = rng.normal(size=(300, 4))
    for a, b in zip(qs[:150], qs[150:], strict=True):
        assert quat_multiply(a, b).tolist() == quat_multiply(a[None], b[None])[0].tolist()
    mats = np.empty((300, 3, 3))
    for k, q in enumerate(qs / np.linalg.norm(qs, axis=1, keepdims=True)):
        m = np.empty(9)
        mujoco.mju_quat2Mat(m, q)
        mats[k] = m.reshape(3, 3)
    many = matrix_to_quat(mats)
    for m, want in zip(mats, many, strict=True):
        assert matrix_to_quat(m).tolist() == want.tolist()


def _reference_step(c, position, wxyz, speed, dt):  # the numpy form the kernel replaced
    cfg = c.config
    p, _ = c.clamp(np.asarray(position, dtype=np.float64))
    q = np.asarray(wxyz, dtype=np.float64) / np.linalg.norm(wxyz)
    ref, site = c._ref, c.site_id
    ref.qpos[c.qadr] = c.q_ref
    mujoco.mj_kinematics(c.model, ref)
    mujoco.mj_comPos(c.model, ref)
    jacp, jacr = np.zeros((3, c.model.nv)), np.zeros((3, c.model.nv))
    mujoco.mj_jacSite(c.model, ref, jacp, jacr, site)
    jac = np.vstack([jacp[:, c.dofs], jacr[:, c.dofs]])
    err = np.zeros(6)
    err[:3] = p - ref.site_xpos[site]
    cur, e = np.empty(4), np.empty(4)
    mujoco.mju_mat2Quat(cur, ref.site_xmat[site])
    mujoco.mju_negQuat(cur, cur)
    mujoco.mju_mulQuat(e, q, cur)
    if e[0] < 0:
        e *= -1.0
    mujoco.mju_quat2Vel(err[3:], e, 1.0)
    err[3:] *= cfg.orientation_gain / cfg.position_gain
    to_go = jac.T @ np.linalg.solve(jac @ jac.T + np.eye(6) * cfg.damping**2, err)
    qd = cfg.position_gain * to_go
    accel = np.asarray(cfg.accel)
    over = (np.abs(qd) / (np.sqrt(2 * accel * 0.81 * np.abs(to_go)) + 1e-12)).max()
    cap = c._vmax * speed
    over = max(over, (np.abs(qd) / cap).max())
    if over > 1.0:
        qd /= over
    prev = np.clip(c.qd_cmd, -cap, cap)
    change = qd - prev
    over = (np.abs(change) / (accel * dt)).max()
    if over > 1.0:
        change /= over
    qd = np.clip(prev + change, -cap, cap)
    return np.clip(c.q_ref + qd * dt, c._lo, c._hi)


def test_the_compiled_tick_is_the_documented_algorithm() -> None:
    from adaptive_autonomy.sim import DT, Cell

    cell = Cell()
    c = cell.controller
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(40):
        cell.reset(int(rng.integers(1000)))
        c.reset()
        target = np.array([0.6, 0.0, 0.35]) + rng.uniform(-0.7, 0.7, 3)
        quat, speed = rng.normal(size=4), float(rng.uniform(0.1, 1.0))
        for _ in range(60):
            want = _reference_step(c, target, quat, speed, DT)
            c.step(target, quat, speed, DT)
            worst = max(worst, float(np.abs(c.q_ref - want).max()))
            mujoco.mj_step(cell.model, cell.data)
    cell.close()
    assert worst < 1e-12, worst
