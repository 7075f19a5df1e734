"""The ROS 1 nodes on a real roscore (Debian's ros-core), driven by the ROS tools."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from adaptive_autonomy import HeadHandInference, InferenceConfig, Pose
from adaptive_autonomy.transport import topics

from ..conftest import require_or_skip
from .conftest import _wait_topic

AA = str(Path(sys.executable).with_name("aa"))
STAMP = "header: {stamp: {secs: 5, nsecs: 0}, frame_id: world}"
HEAD = "{" + STAMP + ", pose: {position: {x: 0, y: 0, z: 1.6}, orientation: {w: 1}}}"
PROXY = (
    "{" + STAMP + ", pose: {position: {x: 0.4, y: -0.5, z: 1.0}, "
    "orientation: {x: 0, y: 0, z: 0.3826834, w: 0.9238795}}}"
)


def _echo(env, topic, timeout=20):
    return subprocess.Popen(
        ["rostopic", "echo", "-n", "1", topic],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def test_rostopic_pub_through_our_node_gives_the_core_values(ros):
    env, start, _ = ros
    start(AA, "ros1", "run", "aa_user_inference", log="inference.log")
    _wait_topic(env, "/aa_user_inference/user_alpha")
    alpha_echo = _echo(env, "/aa_user_inference/user_alpha")
    target_echo = _echo(env, "/aa_user_inference/user_target")
    time.sleep(1.0)
    pubs = [
        subprocess.Popen(
            ["rostopic", "pub", "-1", topic, "geometry_msgs/PoseStamped", msg],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for topic, msg in (("/vr_rig/head_pose", HEAD), ("/vr_rig/interaction_proxy_pose", PROXY))
    ]
    alpha_text, _ = alpha_echo.communicate(timeout=30)
    target_text, _ = target_echo.communicate(timeout=30)
    for p in pubs:
        p.wait(timeout=30)
    # The node's default: the recommended preset, as every driver's.
    want = HeadHandInference(InferenceConfig.preset("recommended")).update(
        5.0, Pose((0, 0, 1.6)), Pose((0.4, -0.5, 1.0), (0.9238795, 0, 0, 0.3826834))
    )
    alpha = float(alpha_text.split("data:")[1].split()[0])
    assert alpha == pytest.approx(want.alpha, abs=1e-12)
    xs = [
        float(line.split(":")[1])
        for line in target_text.splitlines()
        if line.strip().startswith(("x:", "y:", "z:"))
    ]
    np.testing.assert_allclose(xs[:3], want.rubber.position, atol=1e-9)
    assert "secs: 5" in target_text  # stamped with the input's stamp


def test_malformed_messages_are_dropped_with_a_log_line(ros):
    env, _, home = ros
    _wait_topic(env, "/aa_user_inference/user_alpha")
    echo = subprocess.Popen(
        ["rostopic", "echo", "-n", "1", "/aa_user_inference/user_alpha"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    time.sleep(1.0)
    bad = PROXY.replace("x: 0.4", "x: .nan").replace("secs: 5", "secs: 7")
    head = HEAD.replace("secs: 5", "secs: 7")
    for topic, msg in (("/vr_rig/head_pose", head), ("/vr_rig/interaction_proxy_pose", bad)):
        subprocess.run(
            ["rostopic", "pub", "-1", topic, "geometry_msgs/PoseStamped", msg],
            env=env,
            capture_output=True,
            timeout=30,
        )
    time.sleep(2.0)
    assert echo.poll() is None  # nothing was published for the NaN pair
    echo.kill()
    echo.communicate()
    log = (home / "inference.log").read_text() + "".join(
        p.read_text(errors="replace") for p in (home / "log").rglob("*.log")
    )
    assert "dropped" in log


def test_rosbag_record_of_a_running_session_replays_identically(ros, tmp_path):
    require_or_skip(
        __import__("importlib").util.find_spec("mujoco") is not None, "MuJoCo is not installed"
    )
    env, start, _ = ros
    # The thesis preset: its memory is one window, so a bag that missed the node's first
    # samples replays identically after --settle 0.5 (the recommended preset's filter
    # remembers longer: record from the start to replay it exactly).
    start(AA, "ros1", "run", "aa_user_inference", "_preset:=thesis", log="inference2.log")
    _wait_topic(env, "/aa_user_inference/user_alpha")
    bag = tmp_path / "session.bag"
    rec = subprocess.Popen(
        [
            "rosbag",
            "record",
            "-O",
            str(bag),
            "/vr_rig/head_pose",
            "/vr_rig/interaction_proxy_pose",
            "/aa_user_inference/user_alpha",
            "/aa_user_inference/user_target",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    time.sleep(3.0)  # let rosbag subscribe before the operator starts: a replay needs it all
    start(AA, "ros1", "run", "sim_ros_interface", log="sim0.log")  # vr_rig reaches its cup
    start(AA, "ros1", "run", "vr_rig", log="vr_rig.log")
    _wait_topic(env, "/vr_rig/interaction_proxy_pose")
    time.sleep(5.0)
    os.killpg(rec.pid, signal.SIGINT)
    rec.wait(timeout=30)
    # rosbag's recorder is a child process that finishes the file after its parent exits.
    deadline = time.time() + 30
    active = bag.with_name(bag.name + ".active")
    while time.time() < deadline and (not bag.exists() or active.exists()):
        time.sleep(0.2)
    assert bag.exists() and not active.exists()
    info = subprocess.run(["rosbag", "info", str(bag)], env=env, capture_output=True, text=True)
    assert "geometry_msgs/PoseStamped" in info.stdout
    # rosbag subscribes to the operator a moment after our node does, so the bag misses the
    # first samples the node's window held: compare after one window.
    out = subprocess.run(
        [AA, "replay", str(bag), "--strict", "--settle", "0.5", "--preset", "thesis"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "identical" in out.stdout
    compared = int(out.stdout.split(" compared")[0].split(", ")[-1])
    assert compared > 100 and not math.isnan(compared)


def test_the_whole_graph_moves_the_simulated_arm(ros):
    """vr_rig -> aa_user_inference -> aa_shared -> sim_ros_interface, all as ROS nodes:
    the operator reaches the cup the cell publishes."""
    require_or_skip(
        __import__("importlib").util.find_spec("mujoco") is not None, "MuJoCo is not installed"
    )
    env, start, _ = ros
    start.stop_nodes()  # a fresh graph: no operator from an earlier test
    start(AA, "ros1", "run", "aa_user_inference", log="inference3.log")
    start(AA, "ros1", "run", "aa_shared", log="shared.log")
    start(AA, "ros1", "run", "sim_ros_interface", log="sim.log")
    _wait_topic(env, "/sim_ros_interface/GripperPose", timeout=60)

    def position(topic: str = "/sim_ros_interface/GripperPose") -> np.ndarray:
        out = subprocess.run(
            ["rostopic", "echo", "-n", "1", topic],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        xs = [
            float(v.split(":")[1])
            for v in out.stdout.splitlines()
            if v.strip()[:2] in ("x:", "y:", "z:")
        ]
        return np.array(xs[:3])

    before = position()
    np.testing.assert_allclose(before, [0.5, 0.0, 0.35], atol=0.01)  # holds at home
    goal = position(topics.CUP1)  # vr_rig reaches the cup that the cell publishes
    start(AA, "ros1", "run", "vr_rig", log="vr_rig2.log")
    deadline = time.time() + 40
    dist = np.linalg.norm(before - goal)
    while time.time() < deadline and dist > 0.05:
        time.sleep(1.0)
        dist = np.linalg.norm(position() - goal)
    assert dist < 0.05, f"the arm did not reach the operator's cup: {dist:.3f} m away"


def test_the_console_is_the_vr_rig_and_feeds_the_graph(ros):
    """`aa console --publish ros1` publishes the head and proxy it feeds its own pipeline;
    our aa_user_inference node infers from them."""
    require_or_skip(
        __import__("importlib").util.find_spec("viser") is not None, "viser is not installed"
    )
    env, start, _ = ros
    start.stop_nodes()
    start(AA, "ros1", "run", "aa_user_inference", log="inference4.log")
    start(
        AA, "console", "--port", "0", "--operator", "simulated", "--publish", "ros1",
        "--seconds", "60", log="console.log",
    )  # fmt: skip
    _wait_topic(env, topics.HEAD, timeout=60)
    head = _echo(env, topics.HEAD)
    alpha = _echo(env, "/aa_user_inference/user_alpha")
    head_out, _ = head.communicate(timeout=30)
    alpha_out, _ = alpha.communicate(timeout=30)
    assert 'frame_id: "world"' in head_out or "frame_id: world" in head_out, head_out
    values = [float(v.split(":")[1]) for v in head_out.splitlines() if v.strip()[:2] == "w:"]
    assert values and all(math.isfinite(v) for v in values)
    data = float(alpha_out.split("data:")[1].split()[0])
    assert 0.0 <= data <= 1.0
    nodes = subprocess.run(["rosnode", "list"], env=env, capture_output=True, text=True)
    assert "/vr_rig" in nodes.stdout.split()
    start.stop_nodes()
