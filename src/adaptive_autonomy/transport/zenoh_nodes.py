"""The thesis's nodes over Zenoh (``aa zenoh run NODE [NODE ...]``): several nodes may
share one process and one session, e.g. a router that runs the inference."""

from __future__ import annotations

import functools
import math
import signal
import sys
import threading
import time
from typing import Any

import numpy as np

from ..autonomy import AutonomyConfig
from ..config import InferenceConfig
from ..errors import ConfigError
from ..geometry import Pose
from ..pipeline import RobotState
from . import topics
from .cdr import decode_pose_values, finite_pose, finite_values, stamp_key
from .logic import AutoInferenceLogic, SharedLogic, StampPairs
from .zenoh_link import ZenohNode

NODES = ("vr_rig", "aa_user_inference", "aa_auto_inference", "aa_shared", "sim_ros_interface")


def _finite_pose(value: tuple[float, Pose]) -> tuple[float, Pose] | None:
    return value if finite_pose(value[1]) else None


def start_user_inference(node: ZenohNode, config: InferenceConfig, sync: str = "exact") -> None:
    """/aa_user_inference over Zenoh: head and proxy in, user_target (the rubber target)
    and user_alpha out, stamped as the input. ``sync="exact"`` (the default) pairs head
    and proxy by equal stamps, whichever arrives first (the two subscriptions call back
    on different threads, so a proxy can come before its head); ``"latest"`` pairs each
    proxy with the latest head, for a rig that stamps them apart. Messages that do not
    decode or hold a non-finite number are dropped with a log line.

    The per-message path is lean because it is most of what the node adds to the round
    trip (docs/performance.md): a message waits undecoded until its pair comes, then
    both are decoded to plain floats and no array is built.
    """
    from ..inference import HeadHandInference

    if sync not in ("exact", "latest"):
        raise ConfigError(f"sync must be 'exact' or 'latest', got {sync!r}")
    inference = HeadHandInference(config)
    lock = threading.Lock()
    target_out = node.publisher(topics.USER_TARGET)
    alpha_out = node.publisher(topics.USER_ALPHA)

    def infer(head_data: bytes, proxy_data: bytes) -> None:
        try:
            _, head, _ = decode_pose_values(head_data)
            t, proxy, _ = decode_pose_values(proxy_data)
        except ValueError as exc:
            node.drop(f"{topics.HEAD} + {topics.PROXY}", exc)
            return
        if not finite_values(head + proxy):
            node.drop(f"{topics.HEAD} + {topics.PROXY}", "a non-finite number")
            return
        est = inference.update_values(t, head, proxy)
        target_out.pose(est.floats[6:], t)
        alpha_out.value(est.alpha, t)

    if sync == "exact":
        pairs = StampPairs(infer, 200)

        def on_head(data: bytes) -> None:
            pairs.head(stamp_key(data), data)

        def on_proxy(data: bytes) -> None:
            pairs.proxy(stamp_key(data), data)

    else:
        latest: list[bytes] = []

        def on_head(data: bytes) -> None:
            stamp_key(data)  # too short to be a pose: dropped here
            with lock:
                latest[:] = [data]

        def on_proxy(data: bytes) -> None:
            with lock:
                if latest:
                    infer(latest[0], data)

    node.subscribe_raw(topics.HEAD, on_head)
    node.subscribe_raw(topics.PROXY, on_proxy)


def start_auto_inference(node: ZenohNode, config: AutonomyConfig | None = None) -> None:
    """/aa_auto_inference over Zenoh (as the ROS 1 node: ``transport.logic``)."""
    logic = AutoInferenceLogic(config if config is not None else AutonomyConfig())

    def pose_in(store: Any) -> Any:
        def on(value: tuple[float, Pose], _: float) -> None:
            if _finite_pose(value) is None:
                node.dropped += 1
                return
            store(value[1])

        return on

    def on_proxy(value: tuple[float, Pose], _: float) -> None:
        if _finite_pose(value) is None:
            node.dropped += 1
            return
        out = logic.on_proxy(*value)
        if out is not None:
            node.publish_pose(topics.AUTO_TARGET, out[0], value[0])
            node.publish_value(topics.AUTO_ALPHA, out[1], value[0])

    node.subscribe(topics.GRIPPER, pose_in(lambda p: setattr(logic, "gripper", p)))
    for i, name in enumerate(topics.CUPS):
        node.subscribe(name, pose_in(functools.partial(logic.on_cup, i)))
    node.subscribe(topics.USER_TARGET, pose_in(lambda p: setattr(logic, "user_target", p)))
    node.subscribe(topics.USER_ALPHA, lambda a, _: logic.on_user_alpha(a))
    node.subscribe(topics.PROXY, on_proxy)


def start_shared(node: ZenohNode) -> None:
    """/aa_shared over Zenoh (as the ROS 1 node: ``transport.logic``): the blend of the
    user's and the autonomy's targets, and the speed policy of the user's alpha."""
    logic = SharedLogic()

    def on_target(value: tuple[float, Pose], stamp: float) -> None:
        if _finite_pose(value) is not None:
            node.publish_pose(topics.SHARED_TARGET, logic.target(value[1]), value[0])

    def on_auto_target(value: tuple[float, Pose], _: float) -> None:
        if _finite_pose(value) is not None:
            logic.auto_target = value[1]

    def on_alpha(a: float, stamp: float) -> None:
        node.publish_value(topics.SHARED_CONFIDENCE, logic.confidence(a), stamp)

    node.subscribe(topics.USER_TARGET, on_target)
    node.subscribe(topics.USER_ALPHA, on_alpha)
    node.subscribe(topics.AUTO_TARGET, on_auto_target)
    node.subscribe(topics.AUTO_ALPHA, lambda a, _: logic.on_auto_alpha(a))


def run_vr_rig(node: ZenohNode, cup: tuple[float, float, float], stop: threading.Event) -> None:
    """A simulated focused operator reaching for ``cup`` at 90 Hz (wall-clock stamps)."""
    from ..operators import FocusedOperator

    robot = RobotState(0.0, Pose((0.5, 0.0, 0.35)), (Pose(cup),))
    op = FocusedOperator()
    op.reset(robot, np.random.default_rng(0))
    t0 = time.time()
    while not stop.is_set():
        now = time.time()
        s = op.sample(now - t0, robot)
        node.publish_pose(topics.HEAD, s.head, now)
        node.publish_pose(topics.PROXY, s.proxy, now)
        stop.wait(1 / 90)


class VrRigZenoh:
    """The console as /vr_rig on Zenoh: publishes each sample's head and proxy poses,
    stamped with the sample's time. Call it as a console sample listener.

    Args:
        listen: Endpoints to listen on (never all interfaces).
        connect: Endpoints to connect to.
        mode: "peer", "client" or "router".
    """

    def __init__(self, listen: list[str], connect: list[str], mode: str = "peer"):
        self.node = ZenohNode("vr_rig", listen=listen, connect=connect, mode=mode)

    def __call__(self, sample: Any, command: Any = None) -> None:
        self.node.publish_pose(topics.HEAD, sample.head, sample.t)
        self.node.publish_pose(topics.PROXY, sample.proxy, sample.t)

    def close(self) -> None:
        """Close the Zenoh session."""
        self.node.close()


def run_sim(node: ZenohNode, stop: threading.Event, report_every_s: float = 0.5) -> None:
    """The MuJoCo cell following /aa_shared in real time; prints the gripper position."""
    from ..sim import DT, Cell

    cell = Cell()
    cell.reset(0)
    state: dict[str, Any] = {"target": None, "speed": 0.0}

    def on_target(value: tuple[float, Pose], _: float) -> None:
        if _finite_pose(value) is not None:
            state["target"] = value[1]

    def on_conf(v: float, _: float) -> None:
        state["speed"] = v if math.isfinite(v) else 0.0

    node.subscribe(topics.SHARED_TARGET, on_target)
    node.subscribe(topics.SHARED_CONFIDENCE, on_conf)
    start = time.monotonic()
    tick = 0
    last_report = 0.0
    while not stop.is_set():
        cell.follow(state["target"], state["speed"])
        tick += 1
        now = time.monotonic() - start
        if tick % 25 == 0:
            now_s = time.time()
            node.publish_pose(topics.GRIPPER, cell.tcp_pose(), now_s)
            for name, cup in zip(topics.CUPS, cell.cup_poses(), strict=False):
                node.publish_pose(name, cup, now_s)
        if now - last_report >= report_every_s:
            last_report = now
            x, y, z = cell.tcp_position().tolist()
            print(f"gripper {x:.4f} {y:.4f} {z:.4f}", flush=True)
        lag = tick * DT - (time.monotonic() - start)
        if lag > 0:
            time.sleep(lag)


def run_nodes(
    names: list[str],
    listen: list[str],
    connect: list[str],
    mode: str,
    config: InferenceConfig,
    cup: tuple[float, float, float],
    sync: str = "exact",
) -> None:
    """Run the named nodes on one session until SIGINT or SIGTERM (``sync``: how
    aa_user_inference pairs head and proxy, see :func:`start_user_inference`)."""
    bad = [n for n in names if n not in NODES]
    if bad or not names:
        raise ConfigError(f"unknown nodes {bad}; nodes: {list(NODES)}")
    if sync not in ("exact", "latest"):
        raise ConfigError(f"sync must be 'exact' or 'latest', got {sync!r}")
    node = ZenohNode("_".join(names), listen=listen, connect=connect, mode=mode)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    if "aa_user_inference" in names:
        start_user_inference(node, config, sync)
    if "aa_auto_inference" in names:
        start_auto_inference(node)
    if "aa_shared" in names:
        start_shared(node)
    loops = []
    if "vr_rig" in names:
        loops.append(threading.Thread(target=run_vr_rig, args=(node, cup, stop), daemon=True))
    if "sim_ros_interface" in names:
        loops.append(threading.Thread(target=run_sim, args=(node, stop), daemon=True))
    for th in loops:
        th.start()
    print(f"zenoh nodes {names} up ({mode}; listen {listen}, connect {connect})", flush=True)
    try:
        while not stop.is_set():
            stop.wait(0.2)
    finally:
        for th in loops:
            th.join(timeout=2)
        node.close()
        sys.stdout.flush()


def record(bag_path: str, listen: list[str], connect: list[str], mode: str = "peer",
           seconds: float | None = None) -> int:  # fmt: skip
    """Record every topic of the table seen on Zenoh to a new MCAP bag until SIGINT or
    SIGTERM (or ``seconds``); returns the number of messages written."""
    from .record import BagRecorder
    from .topics import TOPICS

    node = ZenohNode("aa_record", listen=listen, connect=connect, mode=mode)
    bag = BagRecorder(bag_path)
    lock = threading.Lock()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    def writer(name: str, is_pose: bool) -> Any:
        def on(value: Any, stamp: float) -> None:
            with lock:
                if is_pose:
                    bag.pose(name, value[0], value[1])
                else:
                    bag.value(name, stamp, value)

        return on

    for entry in TOPICS:
        node.subscribe(entry.name, writer(entry.name, entry.msgtype == topics.POSE_STAMPED))
    print(f"recording {len(TOPICS)} topics to {bag_path}", flush=True)
    deadline = time.monotonic() + seconds if seconds else None
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            stop.wait(0.1)
    finally:
        node.close()
        with lock:
            bag.close()
    return bag.message_count
