"""Our Pose (w, x, y, z) <-> geometry_msgs/PoseStamped (x, y, z, w): in this one place.

Messages are the typestore classes of rosbags (ROS 2 Humble definitions, identical on
the wire to ROS 1's for these two types).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..geometry import Pose


def typestore() -> Any:
    """The rosbags typestore with the standard message definitions."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def stamp_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a time [s], as a message header holds it (NaN and inf: 0).

    Raises:
        ValueError: for a time a header's int32 seconds cannot hold.
    """
    t = float(t) if math.isfinite(t) else 0.0
    if not -(2**31) <= t < 2**31 - 1:
        raise ValueError(f"a message stamp holds seconds in int32; {t!r} s is out of range")
    sec = math.floor(t)
    nanosec = round((t - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, 0
    return int(sec), nanosec


def stamp_seconds(t: float) -> float:
    """The time [s] that a round trip through a message header gives back: sources that
    record stamp their samples with it, so that a replay sees the very same numbers."""
    sec, nanosec = stamp_parts(t)
    return sec + nanosec * 1e-9


def _stamp(ts: Any, t: float) -> Any:
    sec, nanosec = stamp_parts(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def pose_to_msg(ts: Any, pose: Pose, t: float, frame_id: str = "world") -> Any:
    """A geometry_msgs/msg/PoseStamped for a pose at time t [s]."""
    T = ts.types
    w, x, y, z = (float(v) for v in pose.wxyz)
    px, py, pz = (float(v) for v in pose.position)
    return T["geometry_msgs/msg/PoseStamped"](
        header=T["std_msgs/msg/Header"](stamp=_stamp(ts, t), frame_id=frame_id),
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=px, y=py, z=pz),
            orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
    )


def msg_to_pose(msg: Any) -> tuple[float, Pose]:
    """(stamp [s], Pose) of a PoseStamped; the quaternion is reordered to (w, x, y, z)."""
    st = msg.header.stamp
    p, q = msg.pose.position, msg.pose.orientation
    return st.sec + st.nanosec * 1e-9, Pose((p.x, p.y, p.z), (q.w, q.x, q.y, q.z))


def float_to_msg(ts: Any, value: float) -> Any:
    """A std_msgs/msg/Float64."""
    return ts.types["std_msgs/msg/Float64"](data=float(value))


def pose_arrays(msgs: list[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps (N,), positions (N, 3) and wxyz (N, 4) of PoseStamped messages."""
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    pos = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in msgs])
    q = np.array(
        [
            [m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z]
            for m in msgs
        ]
    ).reshape(-1, 4)
    return t, pos.reshape(-1, 3), q
