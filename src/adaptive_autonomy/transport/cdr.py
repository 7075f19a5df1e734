"""CDR (ROS 2's wire format) for the two message types of the thesis's graph, by hand.

geometry_msgs/msg/PoseStamped and std_msgs/msg/Float64 have fixed layouts, so ``struct``
encodes them in microseconds where a general serialiser takes tens; the tests check the
bytes against rosbags' serialiser. Little endian, with the 4-byte encapsulation header;
offsets for alignment count from the end of that header.
"""

from __future__ import annotations

import math
import struct

from ..geometry import Pose
from .messages import stamp_parts

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE
_DOUBLES7 = struct.Struct("<7d")
_STAMP = struct.Struct("<iI")


def encode_pose_stamped(t: float, pose: Pose, frame_id: str = "world") -> bytes:
    """A PoseStamped in CDR."""
    sec, nanosec = stamp_parts(t)
    name = frame_id.encode() + b"\x00"
    body = _STAMP.pack(sec, nanosec) + struct.pack("<I", len(name)) + name
    body += b"\x00" * (-len(body) % 8)  # the doubles align to 8
    w, x, y, z = (float(v) for v in pose.wxyz)
    px, py, pz = (float(v) for v in pose.position)
    return _HEADER + body + _DOUBLES7.pack(px, py, pz, x, y, z, w)


def decode_pose_stamped(data: bytes) -> tuple[float, Pose, str]:
    """(stamp [s], pose, frame_id) of a PoseStamped in CDR.

    Raises:
        ValueError: for a truncated or malformed message.
    """
    if len(data) < 4 + 12 or data[:2] != b"\x00\x01":
        raise ValueError("not a little-endian CDR message")
    sec, nanosec = _STAMP.unpack_from(data, 4)
    (n,) = struct.unpack_from("<I", data, 12)
    end = 16 + n
    if n == 0 or end > len(data) or data[end - 1] != 0:
        raise ValueError("bad frame_id")
    frame = data[16 : end - 1].decode(errors="replace")
    off = end + (-(end - 4) % 8)
    if off + 56 > len(data):
        raise ValueError("truncated PoseStamped")
    px, py, pz, x, y, z, w = _DOUBLES7.unpack_from(data, off)
    return sec + nanosec * 1e-9, Pose((px, py, pz), (w, x, y, z)), frame


def encode_float64(value: float) -> bytes:
    """A Float64 in CDR."""
    return _HEADER + struct.pack("<d", float(value))


def decode_float64(data: bytes) -> float:
    """The value of a Float64 in CDR.

    Raises:
        ValueError: for a truncated message.
    """
    if len(data) < 12 or data[:2] != b"\x00\x01":
        raise ValueError("truncated Float64")
    return struct.unpack_from("<d", data, 4)[0]


def finite_pose(pose: Pose) -> bool:
    """True if every number of the pose is finite."""
    return all(math.isfinite(v) for v in (*pose.position.tolist(), *pose.wxyz.tolist()))
