from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adaptive_autonomy import Pose, Status, closest_points
from adaptive_autonomy.errors import InputShapeError, InvalidPoseError
from adaptive_autonomy.geometry import closest_batch, closest_scalar, forward_batch, forward_scalar
from adaptive_autonomy.quaternion import parse_axis, quat_from_axis_angle

from .conftest import random_unit_quaternions

coord = st.floats(-5, 5, allow_nan=False)
vec3 = st.tuples(coord, coord, coord)
direction = vec3.filter(lambda v: math.dist(v, (0, 0, 0)) > 0.05)


# --- Pose -----------------------------------------------------------------------------


def test_pose_is_frozen_and_converts_xyzw():
    p = Pose.from_xyzw([1, 2, 3], [0.0, 0.0, 0.0, 1.0])
    assert p.wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert p.xyzw.tolist() == [0.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError):
        p.position[0] = 5.0
    with pytest.raises(AttributeError):
        p.position = np.zeros(3)  # type: ignore[misc]


def test_own_freezes_the_arrays_it_takes_and_norm3_is_the_length():
    from adaptive_autonomy.geometry import norm3

    position, wxyz = np.array([1.0, 2.0, 3.0]), np.array([1.0, 0.0, 0.0, 0.0])
    p = Pose._own(position, wxyz)
    assert p.position is position and p.wxyz is wxyz
    with pytest.raises(ValueError):
        position[0] = 5.0
    rng = np.random.default_rng(3)
    for v in rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-6, 6, (50, 1)):
        assert norm3(v) == pytest.approx(float(np.linalg.norm(v)), rel=1e-15)


def test_of_and_copied_make_read_only_poses_of_the_same_values():
    position, wxyz = (0.1, -2.5, 1e-300), (0.9238795325112867, 0.0, 0.0, 0.3826834323650898)
    made = Pose(position, wxyz)
    source = np.array(position), np.array(wxyz)
    for p in (Pose._of(position, wxyz), Pose._copied(*source)):
        assert isinstance(p, Pose) and p.position.dtype == np.float64
        assert p.position.tolist() == made.position.tolist()
        assert p.wxyz.tolist() == made.wxyz.tolist()
        assert p.position.shape == (3,) and p.wxyz.shape == (4,)
        with pytest.raises(ValueError):
            p.position[0] = 5.0
        with pytest.raises(ValueError):
            p.wxyz[0] = 5.0
    copied = Pose._copied(*source)
    source[0][0] = 7.0  # (a copy: the simulator's state moving on leaves the pose as it was)
    assert copied.position[0] == 0.1


def test_pose_shape_errors_name_the_field():
    with pytest.raises(InputShapeError, match="position"):
        Pose([1, 2])
    with pytest.raises(InputShapeError, match="wxyz"):
        Pose([1, 2, 3], [1, 0, 0])


def test_pose_normalized_and_invalid():
    p = Pose([0, 0, 0], [2.0, 0, 0, 0]).normalized()
    assert p.wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]
    for bad in (
        Pose([0, 0, 0], [0, 0, 0, 0]),
        Pose([np.nan, 0, 0]),
        Pose([0, 0, 0], [np.inf, 0, 0, 0]),
    ):
        assert not bad.is_valid()
        with pytest.raises(InvalidPoseError):
            bad.normalized()


@pytest.mark.parametrize(
    ("axis", "angle", "expected"),
    [
        ((0, 0, 1), 0.0, (1, 0, 0)),
        ((0, 0, 1), math.pi / 2, (0, 1, 0)),  # yaw left
        ((0, 0, 1), math.pi, (-1, 0, 0)),
        ((0, 1, 0), math.pi / 2, (0, 0, -1)),  # pitch down (right-handed about +y)
        ((0, 1, 0), -math.pi / 2, (0, 0, 1)),
        ((1, 0, 0), 1.234, (1, 0, 0)),  # roll does not move the forward axis
    ],
)
def test_forward_of_known_rotations(axis, angle, expected):
    pose = Pose([0, 0, 0], quat_from_axis_angle(axis, angle))
    np.testing.assert_allclose(pose.forward(), expected, atol=1e-15)


def test_forward_other_axes():
    yaw90 = Pose([0, 0, 0], quat_from_axis_angle((0, 0, 1), math.pi / 2))
    np.testing.assert_allclose(yaw90.forward("+y"), (-1, 0, 0), atol=1e-15)
    np.testing.assert_allclose(yaw90.forward("-z"), (0, 0, -1), atol=1e-15)


def test_forward_thesis_formula_and_batch_agree():
    q = random_unit_quaternions(np.random.default_rng(3), 100)
    w, x, y, z = q.T
    thesis = np.stack([1 - 2 * (y**2 + z**2), 2 * (x * y + z * w), 2 * (x * z - y * w)], 1)
    np.testing.assert_allclose(forward_batch(q), thesis, atol=1e-15)
    for axis in ("+x", "-z", "+y", (0.6, 0.0, 0.8)):
        batch = forward_batch(q, axis)
        unit = parse_axis(axis)
        scalar = np.array([forward_scalar(*qi.tolist(), unit) for qi in q])
        np.testing.assert_array_equal(batch, scalar)
        poses = np.array([Pose([0, 0, 0], qi).forward(axis) for qi in q])
        np.testing.assert_allclose(batch, poses, atol=1e-15)


# --- closest points: hand-computed cases -------------------------------------------------


def test_intersecting_lines():
    # Line a along +x through the origin, line b along +y through (2, -1, 0): meet at (2, 0, 0).
    cp = closest_points([0, 0, 0], [1, 0, 0], [2, -1, 0], [0, 1, 0])
    assert cp.distance == 0.0
    np.testing.assert_allclose(cp.midpoint, [2, 0, 0])
    assert cp.t == pytest.approx(2.0)
    assert cp.u == pytest.approx(1.0)
    assert cp.status == Status.OK


def test_skew_lines_known_answer():
    # a: the x axis; b: parallel to y at height z = 3, through x = 1.
    cp = closest_points([0, 0, 0], [2, 0, 0], [1, 5, 3], [0, -1, 0])
    np.testing.assert_allclose(cp.point_a, [1, 0, 0])
    np.testing.assert_allclose(cp.point_b, [1, 0, 3])
    np.testing.assert_allclose(cp.midpoint, [1, 0, 1.5])
    assert cp.distance == pytest.approx(3.0)
    assert cp.t == pytest.approx(0.5)  # direction has length 2
    assert cp.u == pytest.approx(5.0)


def test_parallel_lines_take_the_proxy_point():
    cp = closest_points([0, 0, 0], [1, 0, 0], [4, 2, 0], [-3, 0, 0])
    assert cp.status == Status.PARALLEL
    np.testing.assert_allclose(cp.point_b, [4, 2, 0])
    np.testing.assert_allclose(cp.point_a, [4, 0, 0])
    assert cp.distance == pytest.approx(2.0)


def test_identical_lines_distance_zero():
    cp = closest_points([0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 0, 1])
    assert cp.status == Status.PARALLEL
    assert cp.distance == 0.0
    np.testing.assert_allclose(cp.midpoint, [0, 0, 2])


def test_behind_flags_and_rays():
    # Lines cross at (-1, 0, 0): behind origin a (t = -1), in front of b.
    cp = closest_points([0, 0, 0], [1, 0, 0], [-1, -1, 0], [0, 1, 0])
    assert cp.status == Status.BEHIND_HEAD
    assert cp.distance == pytest.approx(0.0)
    rays = closest_points([0, 0, 0], [1, 0, 0], [-1, -1, 0], [0, 1, 0], rays=True)
    assert rays.status == Status.BEHIND_HEAD  # flags describe the lines; rays clamp
    assert rays.t >= 0 and rays.u >= 0
    np.testing.assert_allclose(rays.point_a, [0, 0, 0])
    np.testing.assert_allclose(rays.point_b, [-1, 0, 0])
    assert rays.distance == pytest.approx(1.0)


def test_shape_errors():
    with pytest.raises(InputShapeError):
        closest_points([0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0])
    with pytest.raises(InputShapeError, match="same length"):
        closest_points(np.zeros((3, 3)), np.ones((2, 3)), np.zeros((3, 3)), np.ones((3, 3)))


# --- closest points: properties ---------------------------------------------------------


def _lstsq(a0, va, b0, vb):
    m = np.column_stack([va, -np.asarray(vb)])
    (t, u), *_ = np.linalg.lstsq(m, np.asarray(b0) - np.asarray(a0), rcond=None)
    return t, u


def _angle_ok(va, vb):
    va, vb = np.asarray(va), np.asarray(vb)
    s = np.linalg.norm(np.cross(va, vb)) / (np.linalg.norm(va) * np.linalg.norm(vb))
    return s > 0.05


@settings(max_examples=3000)
@given(vec3, direction, vec3, direction)
def test_matches_independent_least_squares(a0, va, b0, vb):
    if not _angle_ok(va, vb):
        return
    cp = closest_points(a0, va, b0, vb)
    t, u = _lstsq(a0, va, b0, vb)
    scale = 1 + abs(t) + abs(u)
    assert abs(cp.t - t) <= 1e-8 * scale
    assert abs(cp.u - u) <= 1e-8 * scale
    # The segment is perpendicular to both lines.
    seg = cp.point_b - cp.point_a
    assert abs(seg @ np.asarray(va)) <= 1e-8 * scale * 10
    assert abs(seg @ np.asarray(vb)) <= 1e-8 * scale * 10


@settings(max_examples=3000)
@given(vec3, direction, vec3, direction, st.booleans())
def test_swapping_lines_swaps_parameters(a0, va, b0, vb, rays):
    if not _angle_ok(va, vb):
        return
    ab = closest_points(a0, va, b0, vb, rays=rays)
    ba = closest_points(b0, vb, a0, va, rays=rays)
    scale = 1 + abs(ab.t) + abs(ab.u)
    assert abs(ab.distance - ba.distance) <= 1e-9 * scale
    if not rays:  # (on rays the minimum can be reached at two points: no unique t, u)
        assert abs(ab.t - ba.u) <= 1e-9 * scale
        assert abs(ab.u - ba.t) <= 1e-9 * scale


@given(vec3, direction, vec3, direction)
def test_rays_never_behind_and_never_closer_than_lines(a0, va, b0, vb):
    lines = closest_points(a0, va, b0, vb)
    rays = closest_points(a0, va, b0, vb, rays=True)
    assert rays.t >= 0 and rays.u >= 0
    if lines.status & Status.PARALLEL:
        # Within parallel_tol the lines count as parallel (docs/method.md): no claim of
        # optimality is made, only a defined, finite answer.
        assert math.isfinite(rays.distance)
        return
    assert rays.distance >= lines.distance - 1e-9
    if lines.t >= 0 and lines.u >= 0 and not lines.status & Status.PARALLEL:
        assert rays.distance == lines.distance
    # Brute force over a grid of ray parameters never beats it.
    grid = np.linspace(0, 30, 61)
    pa = np.asarray(a0) + grid[:, None] * np.asarray(va)
    pb = np.asarray(b0) + grid[:, None] * np.asarray(vb)
    best = np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2))
    assert rays.distance <= best + 1e-9


def test_scalar_and_batch_agree_bit_for_bit():
    rng = np.random.default_rng(4)
    n = 2000
    a0, b0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    va, vb = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    vb[:100] = va[:100] * 2.0  # some parallel pairs
    for rays in (False, True):
        t, u, pa, pb, d, s = closest_batch(a0, va, b0, vb, rays)
        for i in range(n):
            ts, us, pas, pbs, ds, ss = closest_scalar(
                tuple(a0[i]), tuple(va[i]), tuple(b0[i]), tuple(vb[i]), rays
            )
            assert (ts, us, ds, ss) == (t[i], u[i], d[i], s[i])
            assert pas == tuple(pa[i]) and pbs == tuple(pb[i])
