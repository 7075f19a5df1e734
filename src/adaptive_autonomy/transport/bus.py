"""What a node of the thesis's graph needs from middleware, and nothing more: subscribe
to a topic, a publisher for a topic, and a clock. ROS 1 (:mod:`.ros1`) and Zenoh
(:mod:`.zenoh_link`) implement it; the nodes (``graph/nodes.py``) are written once
against it.

Messages reach a callback decoded to plain values, never to arrays (a node's
per-message cost is most of what it adds to the latency):

- geometry_msgs/PoseStamped: ``(stamp [s], (px, py, pz, w, x, y, z))``;
- std_msgs/Float64: ``(stamp or None, value)``: the message has no header, so the stamp
  is what the middleware carries beside it (Zenoh's attachment), or None (ROS 1);
- std_msgs/String: ``(None, text)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

Callback = Callable[[float | None, Any], None]
"""``callback(stamp, value)`` of a subscription."""


class Publisher(Protocol):
    """One topic's publisher."""

    def pose(self, values: Sequence[float], stamp: float) -> None:
        """Publish a PoseStamped given as ``(px, py, pz, w, x, y, z)``, stamped [s]."""
        ...

    def value(self, value: float, stamp: float) -> None:
        """Publish a Float64 (``stamp`` [s] goes where the middleware carries one)."""
        ...

    def text(self, text: str) -> None:
        """Publish a String."""
        ...

    def wanted(self) -> bool:
        """Whether anyone subscribes (a node may skip what nobody reads)."""
        ...


class Bus(Protocol):
    """A node's view of the middleware.

    Attributes:
        float_stamps: True when Float64 messages arrive with the stamp they were
            published with (else with None, and a node pairs them by order).
    """

    float_stamps: bool

    def subscribe(self, name: str, callback: Callback) -> None:
        """Call ``callback(stamp, value)`` for each valid message on a topic of the
        table; malformed messages are dropped and counted by the bus."""
        ...

    def publisher(self, name: str) -> Publisher:
        """The publisher of a topic of the table."""
        ...

    def now(self) -> float:
        """The bus's clock, [s] (what a source stamps its messages with)."""
        ...


class SampleBridge:
    """Publishes each operator sample's head and proxy poses on a bus, stamped with the
    sample's time: a driver (the console) acting as /vr_rig. Call it as a sample
    listener; :meth:`close` closes the bus.

    Args:
        bus: The bus (a :class:`~.ros1.Ros1Bus` or a :class:`~.zenoh_link.ZenohNode`).
    """

    def __init__(self, bus: Any):
        from . import topics

        self.bus = bus
        self._head = bus.publisher(topics.HEAD)
        self._proxy = bus.publisher(topics.PROXY)

    def __call__(self, sample: Any, command: Any = None) -> None:
        for pub, pose in ((self._head, sample.head), (self._proxy, sample.proxy)):
            pub.pose((*pose.position.tolist(), *pose.wxyz.tolist()), sample.t)

    def close(self) -> None:
        """Close the bus."""
        self.bus.close()


class _LocalPublisher:
    def __init__(self, bus: LocalBus, name: str):
        self._bus, self._name = bus, name

    def pose(self, values: Sequence[float], stamp: float) -> None:
        self._bus.deliver(self._name, float(stamp), tuple(float(v) for v in values))

    def value(self, value: float, stamp: float) -> None:
        self._bus.deliver(self._name, float(stamp) if self._bus.float_stamps else None, value)

    def text(self, text: str) -> None:
        self._bus.deliver(self._name, None, str(text))

    def wanted(self) -> bool:
        return bool(self._bus._subs.get(self._name))


class LocalBus:
    """A bus inside one process: each message reaches every subscriber at once, on the
    publisher's thread. For running a graph without middleware, and for testing nodes.

    Args:
        float_stamps: Deliver a Float64 with its stamp (as Zenoh does) or without (as
            ROS 1 does).
    """

    def __init__(self, float_stamps: bool = True):
        self.float_stamps = float_stamps
        self.clock = 0.0
        self._subs: dict[str, list[Callback]] = {}
        self.sent: dict[str, int] = {}
        self.publishers: set[str] = set()

    def subscribe(self, name: str, callback: Callback) -> None:
        from .topics import topic

        topic(name)  # only topics of the table
        self._subs.setdefault(name, []).append(callback)

    def publisher(self, name: str) -> _LocalPublisher:
        from .topics import topic

        topic(name)
        self.publishers.add(name)
        return _LocalPublisher(self, name)

    def subscribed(self) -> set[str]:
        """The topics someone subscribed to."""
        return set(self._subs)

    def deliver(self, name: str, stamp: float | None, value: Any) -> None:
        """Hand a message to the topic's subscribers."""
        self.sent[name] = self.sent.get(name, 0) + 1
        for cb in self._subs.get(name, ()):
            cb(stamp, value)

    def now(self) -> float:
        """:attr:`clock`, set by the owner, [s]."""
        return self.clock

    def close(self) -> None:
        """Nothing to close."""
