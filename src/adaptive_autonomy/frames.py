"""Converting poses from other conventions into this package's (docs/conventions.md).

Ours: a right-handed world with z up, x forward, y left (ROS REP 103), and poses whose
forward axis is their +x. Each function takes a pose in the source's own frame and
convention and returns a :class:`~adaptive_autonomy.geometry.Pose` in ours, so that the
core never needs to know where a pose came from.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from .geometry import Pose
from .quaternion import wxyz_to_xyzw, xyzw_to_wxyz

FloatArray = npt.NDArray[np.float64]

#: three.js / WebXR world (x right, y up, z toward the viewer) into ours.
THREEJS_TO_OURS = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Unity world (x right, y up, z forward; left-handed) into ours. A reflection.
UNITY_TO_OURS = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Our body axes (x forward, y left, z up) written in OpenCV camera axes (x right,
#: y down, z forward), as columns.
OURS_IN_OPENCV_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def _conjugate(m: FloatArray, position: npt.ArrayLike, xyzw: npt.ArrayLike) -> Pose:
    """Change of frame by the orthogonal map m for both the world and the body axes."""
    r = Rotation.from_quat(np.asarray(xyzw, dtype=np.float64)).as_matrix()
    ours = Rotation.from_matrix(m @ r @ m.T)
    return Pose(m @ np.asarray(position, dtype=np.float64), xyzw_to_wxyz(ours.as_quat()))


def from_threejs(position: npt.ArrayLike, xyzw: npt.ArrayLike) -> Pose:
    """A three.js / WebXR pose (y up; cameras and controllers look along -z) in ours.

    Args:
        position: Shape (3,), [m], three.js world.
        xyzw: three.js quaternion order (x, y, z, w).
    """
    return _conjugate(THREEJS_TO_OURS, position, xyzw)


def from_unity(position: npt.ArrayLike, xyzw: npt.ArrayLike) -> Pose:
    """A Unity pose (left-handed, y up; ``transform.forward`` is +z) in ours.

    Args:
        position: Shape (3,), [m], Unity world.
        xyzw: Unity's quaternion (x, y, z, w).
    """
    return _conjugate(UNITY_TO_OURS, position, xyzw)


def from_opencv_camera(position: npt.ArrayLike, wxyz: npt.ArrayLike) -> Pose:
    """An OpenCV-convention camera pose (looks along +z, y down), as viser reports its
    camera, in a world that is already ours (z up): only the body axes change.

    Args:
        position: Shape (3,), [m].
        wxyz: The camera's orientation (w, x, y, z) in the world.
    """
    r = Rotation.from_quat(wxyz_to_xyzw(np.asarray(wxyz, dtype=np.float64))).as_matrix()
    ours = Rotation.from_matrix(r @ OURS_IN_OPENCV_CAMERA)
    return Pose(position, xyzw_to_wxyz(ours.as_quat()))


#: The conventions samples may come in (``aa infer --frame``), by name: the map of the
#: source's world into ours. "ros" is ours.
FRAMES: dict[str, FloatArray] = {
    "ros": np.eye(3),
    "threejs": THREEJS_TO_OURS,  # WebXR too
    "unity": UNITY_TO_OURS,
}


def convert_poses(
    frame: str, position: FloatArray, wxyz: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """N poses, shapes (N, 3) and (N, 4) with quaternions (w, x, y, z), from a source
    convention of :data:`FRAMES` into ours: the arrays form of :func:`from_threejs` and
    :func:`from_unity`, on the columns of a samples file.

    The rotation ``M R Mᵀ`` of a unit quaternion (w, v) is (w, det(M) M v): ``M`` rotates
    the vector part (and a reflection, Unity's, flips it, since -M is then proper). So a
    quaternion keeps its length, a zero or non-finite one stays so (the inference rejects
    it with its status, as it would have), and nothing raises.

    Raises:
        ConfigError: for a frame not in :data:`FRAMES`.
    """
    from .errors import ConfigError

    if frame not in FRAMES:
        raise ConfigError(f"unknown frame {frame!r}; frames: {list(FRAMES)}")
    if frame == "ros":
        return position, wxyz
    m = FRAMES[frame]
    sign = float(round(np.linalg.det(m)))
    q = np.empty_like(wxyz)
    q[:, 0] = wxyz[:, 0]
    q[:, 1:] = sign * (wxyz[:, 1:] @ m.T)
    return position @ m.T, q


def convert_positions(frame: str, position: FloatArray) -> FloatArray:
    """N positions, shape (N, 3), from a source convention of :data:`FRAMES` into ours
    (:func:`convert_poses`'s positions: a samples file's gripper columns).

    Raises:
        ConfigError: for a frame not in :data:`FRAMES`.
    """
    return convert_poses(frame, position, np.ones((position.shape[0], 4)))[0]
