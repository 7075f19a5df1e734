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
