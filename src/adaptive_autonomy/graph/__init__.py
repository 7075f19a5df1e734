"""The thesis's node graph: its nodes written once against the bus interface, the
registry of nodes, and how to run them over ROS 1 or Zenoh."""

from __future__ import annotations

from .options import NodeOptions
from .registry import NODES, node_names

__all__ = ["NODES", "NodeOptions", "node_names"]
