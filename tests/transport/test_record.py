from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from adaptive_autonomy.transport.record import BagRecorder, read_messages

from ..conftest import require_or_skip

AA = Path(sys.executable).with_name("aa")


@pytest.fixture(scope="module")
def session_bag(tmp_path_factory):
    require_or_skip(
        importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed ([sim])"
    )
    bag = tmp_path_factory.mktemp("bags") / "session"
    out = subprocess.run([str(AA), "sim", "--seconds", "4", "--record", str(bag)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    n = int(out.stdout.split("recorded ")[1].split(" messages")[0])
    return bag, n


def test_the_mcap_package_reads_every_message(session_bag):
    from mcap.reader import make_reader

    bag, n = session_bag
    with (bag / f"{bag.name}.mcap").open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == n
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas == {
            "geometry_msgs/msg/PoseStamped": "ros2msg",
            "std_msgs/msg/Float64": "ros2msg",
        }
        topics = Counter(c.topic for _, c, _ in reader.iter_messages())
    assert sum(topics.values()) == n
    assert topics["/vr_rig/head_pose"] == topics["/vr_rig/interaction_proxy_pose"] > 200
    assert topics["/aa_user_inference/user_alpha"] == topics["/aa_shared/target"] > 200


def test_rosbags_reads_every_message(session_bag):
    from rosbags.highlevel import AnyReader

    bag, n = session_bag
    with AnyReader([bag]) as reader:
        assert reader.message_count == n
        msgs = list(reader.messages())
        first = reader.deserialize(msgs[0][2], msgs[0][0].msgtype)
    assert len(msgs) == n and hasattr(first, "header")


def test_replay_is_identical_and_sees_a_changed_method(session_bag, tmp_path):
    bag, _ = session_bag
    same = subprocess.run([str(AA), "replay", str(bag), "--strict"], capture_output=True, text=True)
    assert same.returncode == 0, same.stdout + same.stderr
    assert "identical" in same.stdout
    other = subprocess.run([str(AA), "replay", str(bag), "--window", "0.2", "--strict"],
                           capture_output=True, text=True)  # fmt: skip
    assert other.returncode == 1 and "first difference at t =" in other.stdout


def test_the_operator_stream_carries_the_latest_gripper_pose(session_bag):
    """For ``gaze_gripper``: each sample gets the latest GripperPose the recorder got by
    its proxy message (by log time, as a node takes the latest it received), and the
    batch inference over the bag uses it."""
    from dataclasses import replace

    from adaptive_autonomy import InferenceConfig
    from adaptive_autonomy.transport.replay import infer_bag, operator_stream

    bag, _ = session_bag
    s = operator_stream(bag)
    grippers = [
        (lg, msg)
        for name, lg, msg in read_messages(bag)
        if name == "/sim_ros_interface/GripperPose"
    ]
    assert grippers and s.gripper_pos.shape == (len(s), 3)
    known = np.isfinite(s.gripper_pos).all(axis=1)
    assert known[-1] and known.mean() > 0.9
    last = grippers[-1][1].pose.position
    assert tuple(s.gripper_pos[-1]) == (last.x, last.y, last.z)
    cfg = replace(InferenceConfig.preset("recommended"), gaze_gripper=True)
    _, est = infer_bag(bag, cfg, engine="numpy")
    from adaptive_autonomy import infer_batch

    want = infer_batch(s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz, cfg, "numpy",
                       s.gripper_pos)  # fmt: skip
    np.testing.assert_array_equal(est.alpha, want.alpha)
    plain = infer_batch(s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz, cfg, "numpy")
    assert not np.array_equal(est.alpha, plain.alpha)  # (it acted, if only a little here)


def test_a_ros1_bag_gives_the_same_inference(session_bag, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    bag, _ = session_bag
    ros1 = tmp_path / "session.bag"
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    with AnyReader([bag]) as reader, Writer(ros1) as writer:
        conns = {}
        for c in reader.connections:
            conns[c.topic] = writer.add_connection(c.topic, c.msgtype, typestore=ts1)
        for c, stamp, raw in reader.messages():
            writer.write(conns[c.topic], stamp, reader.typestore.cdr_to_ros1(raw, c.msgtype))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for src, dst in ((bag, a), (ros1, b)):
        out = subprocess.run(
            [str(AA), "infer", str(src), "-o", str(dst)], capture_output=True, text=True
        )
        assert out.returncode == 0, out.stderr
    assert a.read_text() == b.read_text()


WRITER = r"""
import sys, time
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.transport.record import BagRecorder
bag = BagRecorder(sys.argv[1])
t0 = time.time()
i = 0
while True:
    t = time.time()
    bag.pose("/vr_rig/head_pose", t, Pose((0, 0, 1.5)))
    i += 1
    if i % 20 == 0:
        print(i, t, flush=True)
    time.sleep(0.005)
"""


def _killed_after(script: str, bag: Path, seconds: float) -> list[list[str]]:
    """Run a writer script on ``bag``, kill it with SIGKILL once it has written for
    ``seconds``, and return the lines it printed (count, stamp)."""
    proc = subprocess.Popen([sys.executable, "-c", script, str(bag)], stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    lines: list[list[str]] = []
    deadline = time.time() + 30
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.split())
        if float(lines[-1][1]) - float(lines[0][1]) > seconds:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    return lines


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    bag = tmp_path / "live"
    lines = _killed_after(WRITER, bag, 2.5)
    written, last_t = int(lines[-1][0]), float(lines[-1][1])
    got = list(read_messages(bag / "live.mcap"))
    assert got, "nothing readable after SIGKILL"
    newest = max(stamp for _, stamp, _ in got)
    assert newest >= last_t - 1.0  # at most the last second is lost
    assert len(got) <= written + 20
    assert all(name == "/vr_rig/head_pose" for name, _, _ in got)


def test_recorder_refuses_an_existing_folder(tmp_path):
    from adaptive_autonomy.errors import ConfigError

    with pytest.raises(ConfigError, match="exists"):
        BagRecorder(tmp_path)


PAIRS_WRITER = r"""
import sys, time
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.transport import topics
from adaptive_autonomy.transport.record import BagRecorder
bag = BagRecorder(sys.argv[1])
t0 = time.time()
i = 0
while True:
    t = time.time() - t0
    bag.pose(topics.HEAD, t, Pose((0.0, 0.0, 1.5)))
    bag.pose(topics.PROXY, t, Pose((0.4, -0.5 + 0.0001 * i, 1.0)))
    i += 1
    if i % 20 == 0:
        print(i, t, flush=True)
    time.sleep(0.005)
"""


def test_aa_replay_recovers_a_killed_recording_but_its_last_second(tmp_path):
    bag = tmp_path / "live"
    lines = _killed_after(PAIRS_WRITER, bag, 3.0)
    written, last_t = int(lines[-1][0]), float(lines[-1][1])
    assert (bag / "metadata.yaml").exists()  # the folder as the dead recorder left it
    out = subprocess.run([str(AA), "replay", str(bag)], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    assert "unfinished or damaged" in out.stderr and "recovered" in out.stderr, out.stderr
    samples = int(out.stdout.split(": ")[1].split(" samples")[0])
    rate = written / last_t  # pairs per second
    assert samples >= written - 1.2 * rate, (samples, written)  # all but the last second
    assert samples <= written + 20


def test_a_garbage_metadata_yaml_is_recovered_from_the_mcap(session_bag, tmp_path):
    import shutil

    bag, _ = session_bag
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    (copy / "metadata.yaml").write_bytes(b"\x00\x01: [[[ not yaml")
    out = subprocess.run([str(AA), "replay", str(copy)], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert out.returncode == 0 and "identical" in out.stdout, out.stderr
    assert "unfinished or damaged" in out.stderr and "Traceback" not in out.stderr


def test_a_bag_cut_anywhere_is_read_up_to_the_cut_or_refused_clearly(session_bag, tmp_path):
    from adaptive_autonomy.errors import DataFormatError
    from adaptive_autonomy.transport.record import ReadReport

    bag, _ = session_bag
    data = next(bag.glob("*.mcap")).read_bytes()
    full = len(list(read_messages(bag)))
    for k, frac in enumerate((0.1, 0.25, 0.5, 0.75, 0.9, 0.999)):
        cut = tmp_path / f"cut{k}.mcap"
        cut.write_bytes(data[: int(frac * len(data))])
        report = ReadReport()
        try:
            got = list(read_messages(cut, report))
        except DataFormatError:
            continue
        assert report.recovered and len(got) == report.messages <= full
        assert len(got) >= (frac - 0.2) * full  # the prefix, less the open chunk
    half = tmp_path / "half.mcap"
    half.write_bytes(data[: len(data) // 2])
    out = subprocess.run([str(AA), "replay", str(half)], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert out.returncode == 0 and "recovered" in out.stderr  # no longer silent


def test_a_bag_whose_poses_have_unset_stamps_is_read_at_their_log_times(tmp_path, caplog):
    """A rig that never fills in header.stamp: its recorded poses all say 0. Each is taken
    at the time the recorder got it, counted from the first (as the inference node takes
    such pairs at their arrival), said once per topic, so the bag is inferred instead of
    all but its first sample being dropped as repeated stamps. A single 0, where a clock
    starts, is left as it is."""
    import numpy as np

    from adaptive_autonomy.geometry import Pose
    from adaptive_autonomy.transport.messages import pose_to_msg, typestore
    from adaptive_autonomy.transport.replay import infer_bag, operator_stream
    from adaptive_autonomy.transport.topics import HEAD, PROXY

    ts = typestore()
    bag = tmp_path / "unset"
    logged = 50.0 + np.arange(120) / 90.0
    with BagRecorder(bag) as rec:
        for k, t in enumerate(logged):
            head = Pose((-0.3, -0.7, 0.85), (0.92, 0.0, 0.0, 0.38))
            proxy = Pose((0.5, 0.01 * k, 0.35))
            rec.write(HEAD, float(t), pose_to_msg(ts, head, 0.0, "world"))
            rec.write(PROXY, float(t) + 0.002, pose_to_msg(ts, proxy, 0.0, "world"))
    with caplog.at_level("WARNING", logger="adaptive_autonomy.transport"):
        stream = operator_stream(bag)
    np.testing.assert_allclose(stream.t, logged - 50.0 + 0.002, atol=1e-9)
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 2 and all("120 of 120 messages" in m for m in said), said
    assert "header.stamp 0 (unset)" in said[0]
    _, est = infer_bag(bag)
    assert len(est.alpha) == 120 and int((est.status & 32).astype(bool).sum()) == 0
    started = tmp_path / "started"  # a clock that starts at 0, twice: nothing changed
    with BagRecorder(started) as rec:
        for k, t in enumerate(logged):
            stamp = (k % 60) / 90.0  # (two episodes of 60 samples)
            rec.write(HEAD, float(t), pose_to_msg(ts, head, stamp, "world"))
            rec.write(PROXY, float(t), pose_to_msg(ts, Pose((0.5, 0.01 * k, 0.35)), stamp, "world"))
    caplog.clear()
    with caplog.at_level("WARNING", logger="adaptive_autonomy.transport"):
        again = operator_stream(started).t
    np.testing.assert_allclose(np.sort(again), np.sort(np.arange(120) % 60 / 90.0), atol=1e-9)
    assert not caplog.records
