from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from adaptive_autonomy.errors import ConfigError, InputShapeError
from adaptive_autonomy.quaternion import (
    look_rotation,
    parse_axis,
    quat_from_axis_angle,
    quat_multiply,
    quat_normalize,
    quat_to_matrix,
    rotate,
    same_rotation,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
)

from .conftest import random_unit_quaternions


def test_xyzw_round_trip_and_order():
    q = np.array([0.1, 0.2, 0.3, 0.9])  # w x y z
    assert xyzw_to_wxyz(wxyz_to_xyzw(q)).tolist() == q.tolist()
    assert wxyz_to_xyzw(q).tolist() == [0.2, 0.3, 0.9, 0.1]
    batch = np.arange(8.0).reshape(2, 4)
    assert wxyz_to_xyzw(batch)[1].tolist() == [5.0, 6.0, 7.0, 4.0]


def test_matrix_matches_scipy():
    q = random_unit_quaternions(np.random.default_rng(1), 200)
    ours = quat_to_matrix(q)
    theirs = Rotation.from_quat(wxyz_to_xyzw(q)).as_matrix()
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_multiply_composes_rotations():
    rng = np.random.default_rng(2)
    a, b = random_unit_quaternions(rng, 50), random_unit_quaternions(rng, 50)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(rotate(quat_multiply(a, b), v), rotate(a, rotate(b, v)), atol=1e-12)


def test_axis_angle():
    q = quat_from_axis_angle([0, 0, 2.0], np.pi / 2)
    np.testing.assert_allclose(rotate(q, [1.0, 0, 0]), [0, 1, 0], atol=1e-15)


@given(
    st.lists(st.floats(-10, 10), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3)
)
def test_look_rotation_points_x_along_direction(direction):
    q = look_rotation(direction)
    d = np.asarray(direction) / np.linalg.norm(direction)
    np.testing.assert_allclose(rotate(q, [1.0, 0, 0]), d, atol=1e-9)
    assert abs(np.linalg.norm(q) - 1) < 1e-12


def test_look_rotation_rejects_zero():
    with pytest.raises(InputShapeError):
        look_rotation([0.0, 0.0, 0.0])


def test_parse_axis():
    assert parse_axis("+x") == (1.0, 0.0, 0.0)
    assert parse_axis("-Z") == (0.0, 0.0, -1.0)
    assert parse_axis([0, 3, 4]) == pytest.approx((0, 0.6, 0.8))
    with pytest.raises(ConfigError, match="available axis names"):
        parse_axis("forward")
    with pytest.raises(ConfigError):
        parse_axis([0, 0, 0])


def test_same_rotation_treats_q_and_minus_q_alike():
    q = quat_normalize([0.3, -0.2, 0.5, 0.1])
    assert same_rotation(q, -q)
    assert not same_rotation(q, quat_normalize([0.3, 0.2, 0.5, 0.1]))


def test_axis_angle_of_one_rotation_equals_the_array_form():
    rng = np.random.default_rng(5)
    axes, angles = rng.normal(size=(100, 3)), rng.uniform(-4, 4, 100)
    batch = quat_from_axis_angle(axes, angles)
    for axis, angle, want in zip(axes, angles, batch, strict=True):
        np.testing.assert_allclose(quat_from_axis_angle(axis, float(angle)), want, atol=1e-15)
        assert quat_from_axis_angle(tuple(axis), float(angle)).shape == (4,)
