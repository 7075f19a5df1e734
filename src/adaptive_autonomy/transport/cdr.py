"""CDR (ROS 2's wire format) for the message types of the thesis's graph, by hand.

geometry_msgs/msg/PoseStamped, std_msgs/msg/Float64 and std_msgs/msg/String have simple
layouts, so ``struct``
encodes them in microseconds where a general serialiser takes tens; the tests check the
bytes against rosbags' serialiser. Written little endian (CDR_LE, as every ROS 2 peer on
x86 and ARM sends it), with the 4-byte encapsulation header; read in either byte order
(CDR_LE or CDR_BE: the header says which, and a peer may send either). Offsets for
alignment count from the end of that header.

The ``*_values`` forms carry a pose as seven floats ``(px, py, pz, w, x, y, z)`` and build
no arrays: the nodes' per-message path uses them (a :class:`Pose` costs numpy calls that a
node woken by the network pays cold, tens of microseconds a message).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from functools import lru_cache

from ..geometry import Pose
from .messages import stamp_parts

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE
_LE = _HEADER[:2]
_BE = b"\x00\x00"  # CDR_BE
_DOUBLES7 = struct.Struct("<7d")
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<4sd")
#: The structs a reader needs, by byte order: (7 doubles, the stamp, a uint32, a double).
_READ = {
    _LE: (_DOUBLES7, _STAMP, _U32, struct.Struct("<d")),
    _BE: (struct.Struct(">7d"), struct.Struct(">iI"), struct.Struct(">I"), struct.Struct(">d")),
}
_isfinite = math.isfinite

PoseValues = tuple[float, float, float, float, float, float, float]
"""A pose as ``(px, py, pz, w, x, y, z)``."""


@lru_cache(maxsize=64)
def _layout(frame_id: str) -> tuple[struct.Struct, bytes, int]:
    """The whole message's layout for one frame id: (struct, frame bytes, its size)."""
    name = frame_id.encode() + b"\x00"
    pad = -(8 + 4 + len(name)) % 8  # the doubles align to 8
    return struct.Struct(f"<4siII{len(name)}s{pad}x7d"), name, len(name)


def encode_pose_values(t: float, values: Sequence[float], frame_id: str = "world") -> bytes:
    """A PoseStamped in CDR from a pose's seven floats ``(px, py, pz, w, x, y, z)``."""
    sec, nanosec = stamp_parts(t)
    layout, name, n = _WORLD_LAYOUT if frame_id == "world" else _layout(frame_id)
    px, py, pz, w, x, y, z = values
    return layout.pack(_HEADER, sec, nanosec, n, name, px, py, pz, x, y, z, w)


def encode_pose_stamped(t: float, pose: Pose, frame_id: str = "world") -> bytes:
    """A PoseStamped in CDR."""
    return encode_pose_values(t, (*pose.position.tolist(), *pose.wxyz.tolist()), frame_id)


_WORLD_LAYOUT = _layout("world")
_WORLD = _WORLD_LAYOUT[0]
_WORLD_FRAME = b"\x06\x00\x00\x00world\x00"


def stamp_key(data: bytes) -> bytes:
    """The header stamp's eight bytes of a message in CDR: equal stamps, equal keys, with
    nothing decoded.

    Raises:
        ValueError: for a message too short to hold a stamp.
    """
    if len(data) < 12:
        raise ValueError("truncated message: no stamp")
    return data[4:12]


def decode_pose_values(data: bytes) -> tuple[float, PoseValues, str]:
    """(stamp [s], ``(px, py, pz, w, x, y, z)``, frame_id) of a PoseStamped in CDR.

    Raises:
        ValueError: for a truncated or malformed message.
    """
    if len(data) == _WORLD.size and data.startswith(_WORLD_FRAME, 12) and data.startswith(_LE):
        _, sec, nanosec, _, _, px, py, pz, x, y, z, w = _WORLD.unpack(data)
        return sec + nanosec * 1e-9, (px, py, pz, w, x, y, z), "world"
    if len(data) < 4 + 12:
        raise ValueError("truncated PoseStamped")
    doubles7, stamp, u32, _ = _reader(data)
    sec, nanosec = stamp.unpack_from(data, 4)
    (n,) = u32.unpack_from(data, 12)
    end = 16 + n
    if n == 0 or end > len(data) or data[end - 1] != 0:
        raise ValueError("bad frame_id")
    frame = data[16 : end - 1].decode(errors="replace")
    off = end + (-(end - 4) % 8)
    if off + 56 > len(data):
        raise ValueError("truncated PoseStamped")
    px, py, pz, x, y, z, w = doubles7.unpack_from(data, off)
    return sec + nanosec * 1e-9, (px, py, pz, w, x, y, z), frame


def _reader(data: bytes) -> tuple[struct.Struct, struct.Struct, struct.Struct, struct.Struct]:
    """The structs that read a message in its byte order, from its encapsulation header.

    Raises:
        ValueError: for a header that is neither CDR_LE nor CDR_BE (XCDR2 and the
            parameter-list encodings are not what ROS 2 sends for these types).
    """
    got = _READ.get(data[:2])
    if got is None:
        raise ValueError(f"not a CDR message (encapsulation 0x{data[:2].hex()}, want 0001 or 0000)")
    return got


def decode_pose_stamped(data: bytes) -> tuple[float, Pose, str]:
    """(stamp [s], pose, frame_id) of a PoseStamped in CDR.

    Raises:
        ValueError: for a truncated or malformed message.
    """
    stamp, v, frame = decode_pose_values(data)
    return stamp, Pose(v[:3], v[3:]), frame


def encode_float64(value: float) -> bytes:
    """A Float64 in CDR."""
    return _F64.pack(_HEADER, float(value))


def decode_float64(data: bytes) -> float:
    """The value of a Float64 in CDR.

    Raises:
        ValueError: for a truncated message.
    """
    if len(data) < 12:
        raise ValueError("truncated Float64")
    return float(_reader(data)[3].unpack_from(data, 4)[0])


def encode_string(text: str) -> bytes:
    """A String in CDR."""
    raw = text.encode() + b"\x00"
    return _HEADER + _U32.pack(len(raw)) + raw


def decode_string(data: bytes) -> str:
    """The text of a String in CDR.

    Raises:
        ValueError: for a truncated or malformed message.
    """
    if len(data) < 9:
        raise ValueError("truncated String")
    (n,) = _reader(data)[2].unpack_from(data, 4)
    if n == 0 or 8 + n > len(data) or data[7 + n] != 0:
        raise ValueError("bad String")
    return data[8 : 7 + n].decode(errors="replace")


def finite_values(values: Sequence[float]) -> bool:
    """True if every one of the floats (a pose's seven, or several poses') is finite."""
    return all(map(_isfinite, values))


def finite_pose(pose: Pose) -> bool:
    """True if every number of the pose is finite."""
    return finite_values((*pose.position.tolist(), *pose.wxyz.tolist()))
