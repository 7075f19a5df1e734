from __future__ import annotations

import importlib.util
import time

import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose

from ..conftest import require_or_skip


@pytest.fixture(autouse=True)
def _needs_zenoh():
    require_or_skip(
        importlib.util.find_spec("zenoh") is not None, "eclipse-zenoh is not installed ([zenoh])"
    )


def test_hand_written_cdr_equals_rosbags():
    from adaptive_autonomy.transport.cdr import (
        decode_float64,
        decode_pose_stamped,
        decode_string,
        encode_float64,
        encode_pose_stamped,
        encode_string,
    )
    from adaptive_autonomy.transport.messages import float_to_msg, pose_to_msg, typestore

    ts = typestore()
    pose = Pose((1.5, -2.0, 3.0), (0.5, 0.1, -0.2, 0.8))
    for frame in ("", "w", "world", "abcdefgh", "robot_base_link"):
        ours = encode_pose_stamped(12.5, pose, frame)
        theirs = bytes(
            ts.serialize_cdr(pose_to_msg(ts, pose, 12.5, frame), "geometry_msgs/msg/PoseStamped")
        )
        assert ours == theirs
        assert decode_pose_stamped(theirs) == (12.5, pose, frame)
    assert encode_float64(0.3) == bytes(
        ts.serialize_cdr(float_to_msg(ts, 0.3), "std_msgs/msg/Float64")
    )
    assert decode_float64(encode_float64(0.3)) == 0.3
    for bad in (ours[:-1], ours[:10], b"\x01\x00" + ours[2:], b""):
        with pytest.raises(ValueError):
            decode_pose_stamped(bad)
    for text in ("", "S", "a longer text, not aligned"):
        theirs = bytes(
            ts.serialize_cdr(ts.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")
        )
        assert encode_string(text) == theirs and decode_string(theirs) == text
    for bad in (encode_string("D")[:-1], b"\x00\x01\x00\x00\x09\x00\x00\x00D\x00", b""):
        with pytest.raises(ValueError):
            decode_string(bad)


def test_big_endian_cdr_is_read_and_other_encodings_are_named():
    """A peer may send CDR_BE (the header says so): rosbags' big-endian bytes decode to
    the same values; an encapsulation that is neither is refused with what it was."""
    from adaptive_autonomy.transport.cdr import decode_float64, decode_pose_stamped, decode_string
    from adaptive_autonomy.transport.messages import float_to_msg, pose_to_msg, typestore

    ts = typestore()

    def be(msg: object, typename: str) -> bytes:
        return bytes(ts.serialize_cdr(msg, typename, little_endian=False))

    pose = Pose((1.5, -2.0, 3.0), (0.5, 0.1, -0.2, 0.8))
    for frame in ("", "w", "world", "robot_base_link"):
        msg = pose_to_msg(ts, pose, 12.5, frame)
        big = be(msg, "geometry_msgs/msg/PoseStamped")
        assert big[:2] == b"\x00\x00"
        assert decode_pose_stamped(big) == (12.5, pose, frame)
    big = be(float_to_msg(ts, -0.3), "std_msgs/msg/Float64")
    assert decode_float64(big) == -0.3
    for text in ("", "a longer text, not aligned"):
        msg = ts.types["std_msgs/msg/String"](data=text)
        assert decode_string(be(msg, "std_msgs/msg/String")) == text
    xcdr2 = b"\x00\x07" + big[2:]
    for decode in (decode_pose_stamped, decode_float64, decode_string):
        with pytest.raises(ValueError, match="encapsulation 0x0007"):
            decode(xcdr2 + bytes(64))


def test_key_expressions_follow_rmw_zenoh():
    from adaptive_autonomy.transport.zenoh_link import key_expr

    ke = key_expr("/vr_rig/head_pose", domain=3)
    assert ke.startswith("3/vr_rig/head_pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_")
    assert len(ke.rsplit("RIHS01_", 1)[1]) == 64
    assert (
        key_expr("/aa_user_inference/user_alpha").split("/")[3] == "std_msgs::msg::dds_::Float64_"
    )


def test_the_attachment_is_rmw_zenohs_current_33_bytes_and_the_old_one_is_read():
    import struct

    from zenoh.ext import Int64, z_deserialize, z_serialize

    from adaptive_autonomy.transport.zenoh_link import decode_attachment, encode_attachment

    gid = bytes(range(16))
    raw = encode_attachment(42, 1_700_000_000_123_456_789, gid)
    # int64 sequence number, int64 source timestamp [ns], uint8 16, the 16-byte gid
    assert len(raw) == 33 and raw[16] == 16 and raw[17:] == gid
    assert struct.unpack_from("<qq", raw) == (42, 1_700_000_000_123_456_789)
    assert raw == z_serialize((Int64(42), Int64(1_700_000_000_123_456_789), gid)).to_bytes()
    from zenoh import ZBytes

    back = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(raw))
    assert back == (42, 1_700_000_000_123_456_789, gid)
    assert decode_attachment(raw) == (42, 1_700_000_000_123_456_789, gid)

    # The older format, with key strings (77 bytes), as older rmw_zenoh and aa wrote it.
    def text(k: str) -> bytes:
        return bytes([len(k)]) + k.encode()

    old = (text("sequence_number") + struct.pack("<q", 7) + text("source_timestamp")
           + struct.pack("<q", 99) + text("source_gid") + bytes([16]) + gid)  # fmt: skip
    assert len(old) == 77 and decode_attachment(old) == (7, 99, gid)
    from adaptive_autonomy.transport.zenoh_link import encode_old_attachment

    assert encode_old_attachment(7, 99, gid) == old  # what a Humble node writes
    for bad in (raw[:-3], old.replace(b"source_gid", b"source_gix"), b"", b"x" * 33):
        with pytest.raises(ValueError):
            decode_attachment(bad)


def test_never_listens_on_every_interface():
    from adaptive_autonomy.transport.zenoh_link import session_config

    with pytest.raises(ConfigError, match="every interface"):
        session_config(["tcp/0.0.0.0:7447"], [])
    with pytest.raises(ConfigError, match="every interface"):
        session_config(["tcp/[::]:7447"], [])
    cfg = session_config(["tcp/127.0.0.1:17449"], [])
    assert cfg.get_json("scouting/multicast/enabled") == "false"


def test_a_session_that_cannot_open_is_one_clear_error(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    with pytest.raises(ConfigError, match=r"cannot open the Zenoh session .*tcp/127.0.0.1:abc"):
        ZenohNode("aa_user_inference", listen=["tcp/127.0.0.1:abc"])
    first = ZenohNode("vr_rig", listen=["tcp/127.0.0.1:17471"])
    try:  # (the port is taken)
        with pytest.raises(ConfigError, match="cannot open the Zenoh session"):
            ZenohNode("aa_shared", listen=["tcp/127.0.0.1:17471"])
    finally:
        first.close()
    aa = str(Path(sys.executable).with_name("aa"))
    for args in (["zenoh", "run", "aa_user_inference", "--listen", "tcp/127.0.0.1:abc"],
                 ["record", "-o", str(tmp_path / "b"), "--seconds", "0"]):  # fmt: skip
        out = subprocess.run([aa, *args], capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert not (tmp_path / "b").exists()  # (--seconds 0 once recorded until stopped)


def test_pub_sub_on_loopback_drops_malformed_samples():
    from adaptive_autonomy.transport.messages import pose_to_msg, typestore
    from adaptive_autonomy.transport.zenoh_link import ZenohNode, key_expr

    a = ZenohNode("a", listen=["tcp/127.0.0.1:17448"])
    b = ZenohNode("b", connect=["tcp/127.0.0.1:17448"])
    try:
        got = []
        b.subscribe("/vr_rig/head_pose", lambda st, v: got.append((v[2], st)))
        time.sleep(1.0)
        ts = typestore()
        msg = pose_to_msg(ts, Pose((0, 0, 1.0)), 5.0)  # rosbags' serialiser
        a.publisher("/vr_rig/head_pose").put(
            bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped")), 5.0
        )
        for i in range(1, 3):
            a.publish_pose("/vr_rig/head_pose", Pose((0, 0, 1.0 + i)), 5.0 + i)  # fast path
        a.session.put(key_expr("/vr_rig/head_pose"), b"\x00\x01\x00\x00\x7f")  # truncated CDR
        deadline = time.time() + 5
        while time.time() < deadline and (len(got) < 3 or b.dropped < 1):
            time.sleep(0.05)
        assert got == [(1.0, 5.0), (2.0, 6.0), (3.0, 7.0)]
        assert b.dropped == 1
    finally:
        a.close()
        b.close()


def test_a_peer_under_another_type_hash_is_heard(caplog):
    """A ROS 2 Humble peer on rmw_zenoh writes ``TypeHashNotSupported`` where the type hash
    goes, and another peer may compute it otherwise: a raw Zenoh session (not ours)
    publishes PoseStamped that rosbags serialised, little and big endian, under such keys,
    and our subscriber takes them, logging the other hash once."""
    import logging

    import zenoh

    from adaptive_autonomy.transport.messages import pose_to_msg, typestore
    from adaptive_autonomy.transport.zenoh_link import ZenohNode, key_expr

    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:17457"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    peer = zenoh.open(conf)
    b = ZenohNode("b", connect=["tcp/127.0.0.1:17457"])
    try:
        got = []
        with caplog.at_level(logging.INFO, logger="adaptive_autonomy.zenoh"):
            b.subscribe("/vr_rig/head_pose", lambda st, v: got.append((v[2], st)))
            time.sleep(1.0)
            ts = typestore()
            base = key_expr("/vr_rig/head_pose").rsplit("/", 1)[0]
            humble = f"{base}/TypeHashNotSupported"
            other = f"{base}/RIHS01_{'0' * 64}"
            for i, (ke, little) in enumerate(((humble, True), (humble, False), (other, True))):
                msg = pose_to_msg(ts, Pose((0, 0, 1.0 + i)), 5.0 + i)
                data = ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped", little_endian=little)
                peer.put(ke, bytes(data))
            deadline = time.time() + 5
            while time.time() < deadline and len(got) < 3:
                time.sleep(0.05)
        assert got == [(1.0, 5.0), (2.0, 6.0), (3.0, 7.0)]
        assert b.dropped == 0
        notes = [r.getMessage() for r in caplog.records if "type hash" in r.getMessage()]
        assert len(notes) == 2 and "TypeHashNotSupported" in notes[0], notes
    finally:
        b.close()
        peer.close()


def test_a_humble_node_talks_as_humbles_rmw_zenoh():
    """With ``distro="humble"`` a node publishes under ``TypeHashNotSupported`` with the
    older 77-byte attachment and declares its tokens so, as rmw_zenoh 0.1 (ROS 2 Humble)
    does: a raw Zenoh subscriber on Humble's exact key hears it, and one on the Jazzy key
    does not; the default node is the other way round."""
    import zenoh

    from adaptive_autonomy.transport.cdr import decode_pose_values
    from adaptive_autonomy.transport.zenoh_link import (
        ZenohNode,
        decode_attachment,
        key_expr,
    )

    with pytest.raises(ConfigError, match="unknown ROS 2 distribution 'foxy'"):
        key_expr("/vr_rig/head_pose", distro="foxy")
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:17458"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    peer = zenoh.open(conf)
    humble = ZenohNode("h", connect=["tcp/127.0.0.1:17458"], distro="humble")
    jazzy = ZenohNode("j", connect=["tcp/127.0.0.1:17458"])
    name = "/vr_rig/head_pose"
    try:
        got: dict[str, list] = {"humble": [], "jazzy": []}
        subs = [
            peer.declare_subscriber(
                key_expr(name, distro=d),
                lambda s, d=d: got[d].append((s.payload.to_bytes(), s.attachment.to_bytes())),
            )
            for d in ("humble", "jazzy")
        ]
        time.sleep(1.0)
        humble.publish_pose(name, Pose((0, 0, 1.0)), 5.0)
        jazzy.publish_pose(name, Pose((0, 0, 2.0)), 6.0)
        deadline = time.time() + 5
        while time.time() < deadline and not (got["humble"] and got["jazzy"]):
            time.sleep(0.05)
        time.sleep(0.2)
        assert len(got["humble"]) == 1 and len(got["jazzy"]) == 1
        (hp, ha), (jp, ja) = got["humble"][0], got["jazzy"][0]
        assert decode_pose_values(hp)[1][2] == 1.0 and decode_pose_values(jp)[1][2] == 2.0
        assert len(ha) == 77 and decode_attachment(ha)[0] == 1  # the older format
        assert len(ja) == 33 and decode_attachment(ja)[0] == 1  # the current one
        tokens = [str(r.ok.key_expr) for r in peer.liveliness().get("@ros2_lv/**", timeout=2.0)]
        mine = [k for k in tokens if "/MP/" in k]
        assert any("/h/" in k and "/TypeHashNotSupported/" in k for k in mine), tokens
        assert any("/j/" in k and "/RIHS01_" in k for k in mine), tokens
        assert not any("/h/" in k and "RIHS01_" in k for k in mine), tokens
        del subs
    finally:
        humble.close()
        jazzy.close()
        peer.close()


def test_aa_record_writes_what_zenoh_carries(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from adaptive_autonomy.transport.record import read_messages
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    aa = str(Path(sys.executable).with_name("aa"))
    bag = tmp_path / "live"
    rec = subprocess.Popen([aa, "record", "-o", str(bag), "--listen", "tcp/127.0.0.1:17461",
                            "--seconds", "4"], stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert "recording" in rec.stdout.readline()
    pub = ZenohNode("pub", connect=["tcp/127.0.0.1:17461"])
    try:
        time.sleep(1.0)
        for i in range(10):
            pub.publish_pose("/vr_rig/head_pose", Pose((0, 0, 1.0 + i)), 20.0 + i / 90)
            pub.publish_value("/aa_user_inference/user_alpha", 0.5, 20.0 + i / 90)
            time.sleep(0.01)
    finally:
        pub.close()
    out, _ = rec.communicate(timeout=30)
    rec.stdout.close()
    assert "recorded 20 messages" in out
    msgs = list(read_messages(bag))
    heads = [m for name, _, m in msgs if name == "/vr_rig/head_pose"]
    assert [h.pose.position.z for h in heads] == [1.0 + i for i in range(10)]


def test_odd_stamps_publish_or_fail_clearly():
    from adaptive_autonomy.transport.cdr import decode_pose_stamped, encode_pose_stamped
    from adaptive_autonomy.transport.zenoh_link import ZenohNode, decode_attachment

    a = ZenohNode("a", listen=["tcp/127.0.0.1:17449"])
    b = ZenohNode("b", connect=["tcp/127.0.0.1:17449"])
    try:
        got = []
        b.session.declare_subscriber(
            "0/aa_user_inference/user_alpha/**",
            lambda s: got.append(decode_attachment(s.attachment.to_bytes())[1]),
        )
        time.sleep(1.0)
        for stamp in (float("nan"), float("inf"), 1e300, 5.5):
            a.publish_value("/aa_user_inference/user_alpha", 0.5, stamp)
        deadline = time.time() + 5
        while time.time() < deadline and len(got) < 4:
            time.sleep(0.05)
        # The source timestamp is the publication time (as rmw_zenoh sets it), whatever
        # the stamp: nothing odd reaches the attachment.
        now = time.time_ns()
        assert len(got) == 4 and all(abs(ns - now) < 10e9 for ns in got)
    finally:
        a.close()
        b.close()
    assert decode_pose_stamped(encode_pose_stamped(float("nan"), Pose((1, 2, 3))))[0] == 0.0
    with pytest.raises(ValueError, match="int32"):
        encode_pose_stamped(1e300, Pose((1, 2, 3)))
