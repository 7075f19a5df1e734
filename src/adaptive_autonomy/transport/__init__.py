"""Transport: the thesis's topic table, message conversions, and recording and replay of
MCAP bags (extra ``[record]``: rosbags, mcap). ROS 1 nodes and Zenoh come in their own
modules (a later step of the transport issue)."""

from __future__ import annotations

from .topics import FLOAT64, POSE_STAMPED, TOPICS, Topic, topic

__all__ = ["FLOAT64", "POSE_STAMPED", "TOPICS", "Topic", "topic"]
