"""``aa record``: every topic of the table seen on Zenoh, into a new MCAP bag."""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from typing import Any

from ..geometry import Pose
from . import topics
from .record import BagRecorder
from .zenoh_link import ZenohNode

#: The pose each Float64 topic is published with, one for one.
COMPANIONS = {
    topics.USER_ALPHA: topics.USER_TARGET,
    topics.AUTO_ALPHA: topics.AUTO_TARGET,
    topics.SHARED_CONFIDENCE: topics.SHARED_TARGET,
}


def record(bag_path: str, listen: list[str], connect: list[str], mode: str = "peer",
           seconds: float | None = None, domain: int = 0,
           distro: str = "jazzy") -> int:  # fmt: skip
    """Record every topic of the table seen on Zenoh to a new MCAP bag until SIGINT or
    SIGTERM (or ``seconds``); returns the number of messages written. A message is
    logged at its stamp (a String, which has none, at the wall clock). ``domain``: the
    ROS domain id the topics are under; ``distro``: the peers' ROS 2 distribution."""
    node = ZenohNode("aa_record", listen=listen, connect=connect, mode=mode, domain=domain,
                      distro=distro)  # fmt: skip
    bag = BagRecorder(bag_path)
    lock = threading.Lock()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    # A Float64 has no stamp: it is logged at the stamp of its companion pose (the k-th
    # value with the k-th pose, as the graph pairs them), else at the wall clock.
    waiting: dict[str, deque[float]] = {c: deque(maxlen=1000) for c in COMPANIONS.values()}

    def writer(name: str, kind: str) -> Any:
        def on(stamp: float | None, value: Any) -> None:
            with lock:
                if stamp is None:
                    q = waiting.get(COMPANIONS.get(name, ""))
                    stamp = q.popleft() if q else time.time()
                elif name in waiting:
                    waiting[name].append(stamp)
                t = stamp
                if kind == topics.POSE_STAMPED:
                    bag.pose(name, t, Pose(value[:3], value[3:]))
                elif kind == topics.STRING:
                    bag.text(name, t, value)
                else:
                    bag.value(name, t, value)

        return on

    for entry in topics.TOPICS:
        node.subscribe(entry.name, writer(entry.name, entry.msgtype))
    print(f"recording {len(topics.TOPICS)} topics to {bag_path}", flush=True)
    deadline = time.monotonic() + seconds if seconds else None
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            stop.wait(0.1)
    finally:
        node.close()  # (it reports the samples it dropped, per topic)
        with lock:
            bag.close()
    return bag.message_count  # the messages written: a dropped one is not counted
