"""ROS 2 interop over Zenoh against clients no one here wrote: zenoh-ros2-sdk (an
independent rmw_zenoh-compatible client, from PyPI) drives the graph and listens to it,
both ways, and pamoja-ros2 computes the same keys. Everything on 127.0.0.1."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from ..conftest import require_or_skip

AA = Path(sys.executable).with_name("aa")

#: The message definitions the SDK needs (it would fetch them with git otherwise).
MSGS = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "std_msgs/msg/Float64": "float64 data\n",
    "std_msgs/msg/String": "string data\n",
}


def _need(module: str, what: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        require_or_skip(False, f"{what} is not installed (pip install '.[test]')")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def sdk(tmp_path_factory: Any) -> Any:
    _need("zenoh", "eclipse-zenoh")
    folder = tmp_path_factory.mktemp("msgs")
    for name, text in MSGS.items():
        pkg, _, typ = name.split("/")
        (folder / pkg / "msg").mkdir(parents=True, exist_ok=True)
        (folder / pkg / "msg" / f"{typ}.msg").write_text(text)
    registry = _need("zenoh_ros2_sdk.message_registry", "zenoh-ros2-sdk")
    registry.get_registry(str(folder))  # before anything else asks for it
    return _need("zenoh_ros2_sdk", "zenoh-ros2-sdk")


def test_keys_and_names_are_the_ones_pamoja_ros2_computes() -> None:
    ros2 = _need("pamoja.ros2", "pamoja-ros2")
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.messages import typestore
    from adaptive_autonomy.transport.zenoh_link import key_expr

    for entry in topics.TOPICS:
        digest = typestore().hash_rihs01(entry.msgtype)
        assert ros2.type_hash_digest(digest) is not None
        assert key_expr(entry.name) == ros2.entity_key(0, entry.name, entry.msgtype, digest)
        assert entry.name.replace("/", "%") == ros2.percent_mangle(entry.name)


def test_an_independent_ros2_client_drives_the_graph_and_hears_it(sdk: Any, tmp_path: Path) -> None:
    import threading

    from adaptive_autonomy.graph import NodeOptions, registry
    from adaptive_autonomy.graph.run import owners_of
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import read_messages
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    port = _port()
    # Every node of the graph but the rig, which the SDK plays; mode S, so that the
    # autonomy's outputs are in the chain too.
    names = ["aa_user_inference", "aa_auto_inference", "aa_shared", "sim_ros_interface"]
    # The graph's session is the router (as zenohd is for rmw_zenoh): the SDK and aa record
    # connect to it, and it routes between them.
    bus = ZenohNode(names[0], listen=[f"tcp/127.0.0.1:{port}"], mode="router", nodes=names,
                    owners=owners_of(names))  # fmt: skip
    nodes = registry.start(bus, names, NodeOptions.from_params({"mode": "S"}))
    stop = threading.Event()
    loops = registry.run_loops(nodes, stop)  # the simulator in real time
    bag = tmp_path / "bag"
    rec = subprocess.Popen(
        [str(AA), "record", "-o", str(bag), "--connect", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    got: dict[str, list[Any]] = {"alpha": [], "target": [], "auto": [], "gripper": []}
    subs, pubs = [], []
    try:
        subs = [
            sdk.ROS2Subscriber(topics.USER_ALPHA, "std_msgs/msg/Float64",
                               callback=lambda m: got["alpha"].append(m.data),
                               router_port=port, node_name="sdk_listener"),
            sdk.ROS2Subscriber(topics.SHARED_TARGET, "geometry_msgs/msg/PoseStamped",
                               callback=lambda m: got["target"].append(m),
                               router_port=port, node_name="sdk_listener2"),
            sdk.ROS2Subscriber(topics.AUTO_ALPHA, "std_msgs/msg/Float64",
                               callback=lambda m: got["auto"].append(m.data),
                               router_port=port, node_name="sdk_listener3"),
            sdk.ROS2Subscriber(topics.GRIPPER, "geometry_msgs/msg/PoseStamped",
                               callback=lambda m: got["gripper"].append(m),
                               router_port=port, node_name="sdk_listener4"),
        ]  # fmt: skip
        head = sdk.ROS2Publisher(topics.HEAD, "geometry_msgs/msg/PoseStamped",
                                 router_port=port, node_name="sdk_rig")  # fmt: skip
        proxy = sdk.ROS2Publisher(topics.PROXY, "geometry_msgs/msg/PoseStamped",
                                  router_port=port, node_name="sdk_rig2")  # fmt: skip
        pubs = [head, proxy]
        # The graph's liveliness tokens, as the SDK's discovery (ros2 topic list) sees them.
        deadline = time.time() + 20
        listed: dict[str, list[str]] = {}
        while time.time() < deadline:
            listed = dict(sdk.get_topic_names_and_types(router_port=port, timeout=1.0))
            if topics.USER_ALPHA in listed and topics.SHARED_TARGET in listed:
                break
        assert listed.get(topics.USER_ALPHA) == ["std_msgs/msg/Float64"], listed
        assert topics.HEAD in listed  # our subscriber's token, or the SDK's publisher's
        time.sleep(2.0)  # aa record's subscriptions
        Header = sdk.get_message_class("std_msgs/msg/Header")
        Time = sdk.get_message_class("builtin_interfaces/msg/Time")
        Pose = sdk.get_message_class("geometry_msgs/msg/Pose")
        Point = sdk.get_message_class("geometry_msgs/msg/Point")
        Quat = sdk.get_message_class("geometry_msgs/msg/Quaternion")
        n = 60
        for k in range(n):
            h = Header(stamp=Time(sec=100, nanosec=k * 11_000_000), frame_id="world")
            head.publish(
                header=h,
                pose=Pose(
                    position=Point(x=0.0, y=0.0, z=1.6),
                    orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            )
            proxy.publish(header=h, pose=Pose(position=Point(x=0.4, y=-0.3 + 0.001 * k, z=1.0),
                                              orientation=Quat(x=0.0, y=0.0, z=0.3826834,
                                                               w=0.9238795)))  # fmt: skip
            time.sleep(0.01)
        deadline = time.time() + 15
        while time.time() < deadline and min(len(got[k]) for k in ("alpha", "target", "auto")) < n:
            time.sleep(0.05)
        # Both ways: every pair the SDK sent was answered, and the SDK decoded the answers.
        assert len(got["alpha"]) == n and len(got["target"]) == n, {
            k: len(v) for k, v in got.items()
        }
        assert all(0.0 <= a <= 1.0 for a in got["alpha"])
        stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in got["target"]]
        assert stamps == [(100, k * 11_000_000) for k in range(n)]
        assert bus.dropped == 0 and all(node.dropped == 0 for node in nodes)
        time.sleep(1.0)
    finally:
        stop.set()
        for th in loops:
            th.join(timeout=5)
        for e in (*pubs, *subs):
            e.close()
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=30)
        bus.close()
    assert rec.returncode == 0, err
    assert "dropped" not in err, err  # nothing of the SDK's was dropped
    msgs = list(read_messages(bag))
    counts = {name: sum(1 for m, _, _ in msgs if m == name) for name in
              (topics.HEAD, topics.PROXY, topics.USER_ALPHA, topics.SHARED_TARGET)}  # fmt: skip
    assert counts == dict.fromkeys(counts, n), counts
    assert f"recorded {len(msgs)} messages" in out
    assert os.path.isdir(bag)


#: A rig of zenoh-ros2-sdk in a process of its own (the SDK keeps one Zenoh session per
#: process, connected to the router of the first test that made one): it stamps each
#: proxy 3 ms after its head ("apart"), or leaves every header.stamp unset ("unset"),
#: listens to user_alpha, and prints how many answers came.
APART_RIG = """
import json, sys, time
from zenoh_ros2_sdk.message_registry import get_registry
get_registry(sys.argv[1])
import zenoh_ros2_sdk as sdk
port, n, unset = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "unset"
got = []
sub = sdk.ROS2Subscriber("/aa_user_inference/user_alpha", "std_msgs/msg/Float64",
                         callback=lambda m: got.append(m.data), router_port=port,
                         node_name="sdk_listener")
head = sdk.ROS2Publisher("/vr_rig/head_pose", "geometry_msgs/msg/PoseStamped",
                         router_port=port, node_name="sdk_rig")
proxy = sdk.ROS2Publisher("/vr_rig/interaction_proxy_pose", "geometry_msgs/msg/PoseStamped",
                          router_port=port, node_name="sdk_rig2")
deadline = time.time() + 20
while time.time() < deadline:  # the graph's tokens, as ros2 topic list sees them
    if "/aa_user_inference/user_alpha" in dict(sdk.get_topic_names_and_types(
            router_port=port, timeout=1.0)):
        break
time.sleep(1.0)
Header = sdk.get_message_class("std_msgs/msg/Header")
Time = sdk.get_message_class("builtin_interfaces/msg/Time")
Pose = sdk.get_message_class("geometry_msgs/msg/Pose")
Point = sdk.get_message_class("geometry_msgs/msg/Point")
Quat = sdk.get_message_class("geometry_msgs/msg/Quaternion")
for k in range(n):
    ns = k * 11_000_000
    stamped = (lambda d: Header(stamp=Time(sec=0, nanosec=0), frame_id="world")) if unset else (
        lambda d: Header(stamp=Time(sec=100, nanosec=ns + d), frame_id="world"))
    head.publish(header=stamped(0),
                 pose=Pose(position=Point(x=0.0, y=0.0, z=1.6),
                           orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))
    proxy.publish(header=stamped(3_000_000),
                  pose=Pose(position=Point(x=0.4, y=-0.3 + 0.001 * k, z=1.0),
                            orientation=Quat(x=0.0, y=0.0, z=0.3826834, w=0.9238795)))
    time.sleep(0.01)
last, deadline = -1, time.time() + 15
while time.time() < deadline and len(got) != last:  # until the answers stop coming
    last = len(got)
    time.sleep(1.0)
for e in (sub, head, proxy):
    e.close()
print(json.dumps({"got": len(got), "in_range": all(0.0 <= a <= 1.0 for a in got)}))
"""


@pytest.mark.parametrize("stamps", ["apart", "unset"])
def test_an_independent_ros2_rig_that_stamps_head_and_proxy_apart_is_still_heard(
    sdk: Any, tmp_path: Path, caplog: Any, stamps: str
) -> None:
    """The SDK's rig stamps each proxy 3 ms after its head (two clock readings, as a rig
    written without our vr_rig in mind may): the inference node, with its defaults, says
    so after ten of each and answers every proxy from then on. Or it leaves every
    header.stamp unset (0): head and proxy pair at 0, and the node takes each pair at its
    arrival (said once), and answers every one."""
    import json

    from adaptive_autonomy.graph import NodeOptions, registry
    from adaptive_autonomy.graph.options import UNPAIRED_LIMIT
    from adaptive_autonomy.graph.run import owners_of
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    for name, text in MSGS.items():
        pkg, _, typ = name.split("/")
        (tmp_path / pkg / "msg").mkdir(parents=True, exist_ok=True)
        (tmp_path / pkg / "msg" / f"{typ}.msg").write_text(text)
    port = _port()
    names = ["aa_user_inference"]
    bus = ZenohNode(names[0], listen=[f"tcp/127.0.0.1:{port}"], mode="router", nodes=names,
                    owners=owners_of(names))  # fmt: skip
    nodes = registry.start(bus, names, NodeOptions())
    n = UNPAIRED_LIMIT + 60
    try:
        with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
            rig = subprocess.run(
                [sys.executable, "-c", APART_RIG, str(tmp_path), str(port), str(n), stamps],
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
    finally:
        bus.close()
    assert rig.returncode == 0, rig.stderr
    out = json.loads(rig.stdout.strip().splitlines()[-1])
    user = nodes[0]
    said = [r.getMessage() for r in caplog.records if "stamps them apart" in r.getMessage()]
    unset = [r.getMessage() for r in caplog.records if "header.stamp 0 (unset)" in r.getMessage()]
    why = (said, unset, user.pairing, user._counts, out)
    if stamps == "unset":
        assert len(unset) == 1 and not said and user.pairing == "equal", why
        # Every pair answered (two completed in the same microsecond would share a stamp).
        assert n - 2 <= out["got"] <= n and user.dropped <= 2, why
        assert out["in_range"]
        return
    assert not unset
    assert len(said) == 1 and "pairing each proxy with the latest head" in said[0], why
    assert user.pairing == "latest"
    # Every proxy from the message that completed the second on was answered: that proxy
    # too if it was the one (the node's two threads decide which came last; a proxy that
    # overtook its head is paired with the head before: still answered).
    assert n - UNPAIRED_LIMIT <= out["got"] <= n - UNPAIRED_LIMIT + 1, (out, user._counts)
    assert out["in_range"]
