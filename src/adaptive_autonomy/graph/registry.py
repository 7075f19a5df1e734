"""The one registry of the graph's nodes: the CLI's choices, the docs' list and the
runners all read it."""

from __future__ import annotations

import threading
from typing import Any

from ..errors import ConfigError
from .nodes import AutoInferenceNode, SharedNode, UserInferenceNode
from .options import NodeOptions
from .world import SimNode, VrRigNode

#: Node name -> node class, in the graph's order (operator to robot).
NODES: dict[str, Any] = {
    c.name: c for c in (VrRigNode, UserInferenceNode, AutoInferenceNode, SharedNode, SimNode)
}


def node_names() -> tuple[str, ...]:
    """The nodes' names, in the graph's order."""
    return tuple(NODES)


_OPTION_TEXT = {
    "inference": "the fields of `InferenceConfig` (`window_s`, `distance_scale`, ...)",
    "autonomy": "the fields of `AutonomyConfig` (`predictor`, `rationality`, ...)",
    "policy": "`low`, `high` (the speed policy)",
}


def markdown_table() -> str:
    """The docs' table of the nodes (docs/ros.md holds it; a test keeps it current)."""
    rows = ["| node | subscribes | publishes | options |", "| --- | --- | --- | --- |"]
    for name, cls in NODES.items():
        opts = ", ".join(_OPTION_TEXT.get(u, f"`{u}`") for u in cls.uses)
        rows.append(
            f"| `{name}` | {', '.join(cls.subscribes)} | {', '.join(cls.publishes)} | {opts} |"
        )
    return "\n".join(rows) + "\n"


def check_names(names: list[str] | tuple[str, ...]) -> None:
    """Raises:
    ConfigError: for no names or an unknown one, listing the nodes."""
    bad = [n for n in names if n not in NODES]
    if bad or not names:
        raise ConfigError(f"unknown nodes {bad}; nodes: {list(NODES)}")


def start(bus: Any, names: list[str] | tuple[str, ...], options: NodeOptions) -> list[Any]:
    """Make and start the named nodes on one bus; returns them."""
    check_names(names)
    nodes = [NODES[n](bus, options) for n in names]
    for node in nodes:
        node.start()
    return nodes


def run_loops(nodes: list[Any], stop: threading.Event) -> list[threading.Thread]:
    """Start the loops of the nodes that have one (the simulator, vr_rig) on threads."""
    threads = [
        threading.Thread(target=n.run, args=(stop,), daemon=True, name=n.name)
        for n in nodes
        if hasattr(n, "run")
    ]
    for th in threads:
        th.start()
    return threads
