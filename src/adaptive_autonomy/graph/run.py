"""Running nodes of the graph over ROS 1 (one node a process, as ROS 1 wants) or over
Zenoh (any number of nodes on one session)."""

from __future__ import annotations

import signal
import sys
import threading

from . import registry
from .options import NodeOptions


def run_ros1(name: str, options: dict[str, object] | None = None) -> None:
    """Run one node against ROS_MASTER_URI until ROS shuts it down. Its options are its
    private parameters (``_window_s:=0.3``) over ``options``.

    Raises:
        ConfigError: for an unknown node or parameter, or when rospy is not importable.
    """
    from ..transport.ros1 import Ros1Bus, private_params

    registry.check_names([name])
    bus = Ros1Bus(name)
    opts = NodeOptions.from_params({**(options or {}), **private_params()})
    nodes = registry.start(bus, [name], opts)
    stop = threading.Event()
    bus.rospy.on_shutdown(stop.set)
    threads = registry.run_loops(nodes, stop)
    bus.spin()
    stop.set()
    for th in threads:
        th.join(timeout=2)


def owners_of(names: list[str]) -> dict[str, str]:
    """Which of the named nodes uses each topic (the first that does): a shared session
    declares each topic's liveliness token under that node."""
    owners: dict[str, str] = {}
    for n in names:
        cls = registry.NODES[n]
        for t in (*cls.publishes, *cls.subscribes):
            owners.setdefault(t, n)
    return owners


def run_zenoh(
    names: list[str],
    listen: list[str],
    connect: list[str],
    mode: str = "peer",
    options: NodeOptions | None = None,
    domain: int = 0,
    distro: str = "jazzy",
) -> None:
    """Run the named nodes on one Zenoh session (ROS domain ``domain``, peers of ROS 2
    ``distro``: :class:`~adaptive_autonomy.transport.zenoh_link.ZenohNode`) until SIGINT
    or SIGTERM.

    Raises:
        ConfigError: for an unknown node or a bad endpoint.
    """
    from ..transport.zenoh_link import ZenohNode

    registry.check_names(names)
    bus = ZenohNode(names[0], listen=listen, connect=connect, mode=mode, domain=domain,
                    distro=distro, nodes=list(names), owners=owners_of(names))  # fmt: skip
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    nodes = registry.start(bus, names, options if options is not None else NodeOptions())
    threads = registry.run_loops(nodes, stop)
    print(f"zenoh nodes {names} up ({mode}, domain {domain}, {distro}; listen {listen}, "
          f"connect {connect})", flush=True)  # fmt: skip
    try:
        while not stop.is_set():
            stop.wait(0.2)
    finally:
        stop.set()
        for th in threads:
            th.join(timeout=2)
        bus.close()
        sys.stdout.flush()
