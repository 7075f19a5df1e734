from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.frames import from_opencv_camera, from_threejs, from_unity
from adaptive_autonomy.quaternion import same_rotation, xyzw_to_wxyz


def test_identity_cameras_look_along_our_x():
    np.testing.assert_allclose(
        from_threejs([0, 0, 0], [0, 0, 0, 1]).forward(), [1, 0, 0], atol=1e-15
    )
    np.testing.assert_allclose(from_unity([0, 0, 0], [0, 0, 0, 1]).forward(), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(
        from_opencv_camera([0, 0, 0], [1, 0, 0, 0]).forward(), [0, 0, 1], atol=1e-15
    )


def test_positions_map_up_to_up():
    np.testing.assert_allclose(from_threejs([0, 1.6, 0], [0, 0, 0, 1]).position, [0, 0, 1.6])
    np.testing.assert_allclose(from_unity([0, 1.6, 0], [0, 0, 0, 1]).position, [0, 0, 1.6])
    # three.js +x is right: our -y. Unity +z is forward: our +x.
    np.testing.assert_allclose(from_threejs([1, 0, 0], [0, 0, 0, 1]).position, [0, -1, 0])
    np.testing.assert_allclose(from_unity([0, 0, 2], [0, 0, 0, 1]).position, [2, 0, 0])


def test_turning_right_in_each_convention_turns_right_in_ours():
    # Unity: +90 deg about its up axis (y, left-handed) turns forward (+z) to the right (+x).
    unity = from_unity([0, 0, 0], Rotation.from_euler("y", 90, degrees=True).as_quat())
    np.testing.assert_allclose(unity.forward(), [0, -1, 0], atol=1e-12)
    # three.js: -90 deg about y (right-handed, y up) turns forward (-z) to the right (+x).
    three = from_threejs([0, 0, 0], Rotation.from_euler("y", -90, degrees=True).as_quat())
    np.testing.assert_allclose(three.forward(), [0, -1, 0], atol=1e-12)
    # An OpenCV camera looking along world +x, right = world -y, down = world -z, is our
    # identity pose.
    cam = Rotation.from_matrix(np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]]))
    pose = from_opencv_camera([0, 0, 0], xyzw_to_wxyz(cam.as_quat()))
    assert same_rotation(pose.wxyz, [1, 0, 0, 0])


@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1))
def test_forward_is_the_source_forward_mapped_into_our_world(q):
    r = Rotation.from_quat(q)
    three = from_threejs([0, 0, 0], r.as_quat())
    m3 = np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(three.forward(), m3 @ r.apply([0, 0, -1]), atol=1e-9)
    unity = from_unity([0, 0, 0], r.as_quat())
    mu = np.array([[0, 0, 1], [-1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(unity.forward(), mu @ r.apply([0, 0, 1]), atol=1e-9)
    assert abs(np.linalg.norm(unity.wxyz) - 1) < 1e-12


def test_convert_poses_is_the_per_pose_converters_on_arrays() -> None:
    from adaptive_autonomy.frames import convert_poses
    from adaptive_autonomy.quaternion import wxyz_to_xyzw

    rng = np.random.default_rng(4)
    p = rng.normal(size=(40, 3))
    q = rng.normal(size=(40, 4))
    for name, one in (("threejs", from_threejs), ("unity", from_unity)):
        pos, wxyz = convert_poses(name, p, q)
        for i in range(40):
            want = one(p[i], wxyz_to_xyzw(q[i]))
            np.testing.assert_allclose(pos[i], want.position, atol=1e-12)
            got = wxyz[i] / np.linalg.norm(wxyz[i])
            assert min(np.abs(got - want.wxyz).max(), np.abs(got + want.wxyz).max()) < 1e-12
        np.testing.assert_allclose(np.linalg.norm(wxyz, axis=1), np.linalg.norm(q, axis=1))
    bad = np.array([[0.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0, 1.0]])
    _, out = convert_poses("unity", np.zeros((2, 3)), bad)  # what the inference rejects
    assert not out[0].any() and np.isnan(out[1]).any()
    pos, wxyz = convert_poses("ros", p, q)
    assert pos is p and wxyz is q
    with pytest.raises(ConfigError, match="unknown frame 'opengl'; frames"):
        convert_poses("opengl", p, q)
