from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.transport import FLOAT64, POSE_STAMPED, TOPICS, topic
from adaptive_autonomy.transport.messages import (
    msg_to_pose,
    pose_to_msg,
    stamp_seconds,
    typestore,
)


def test_the_table_is_the_thesis_graph():
    names = {t.name: t for t in TOPICS}
    ours = {"/aa_user_inference/inferred_target", "/aa_shared/mode"}  # beyond the thesis
    assert set(names) - ours == {
        "/vr_rig/head_pose", "/vr_rig/interaction_proxy_pose",
        "/aa_user_inference/user_target", "/aa_user_inference/user_alpha",
        "/aa_auto_inference/auto_target", "/aa_auto_inference/auto_alpha",
        "/aa_shared/target", "/aa_shared/confidence",
        "/sim_ros_interface/GripperPose", "/sim_ros_interface/Cup1Pose",
        "/sim_ros_interface/Cup2Pose", "/sim_ros_interface/Cup3Pose",
    }  # fmt: skip
    assert names["/aa_user_inference/user_alpha"].msgtype == FLOAT64
    assert names["/vr_rig/head_pose"].msgtype == POSE_STAMPED
    assert names["/vr_rig/head_pose"].ros1_type == "geometry_msgs/PoseStamped"
    assert names["/aa_shared/target"].node == "/aa_shared"
    assert names["/aa_shared/mode"].msgtype == "std_msgs/msg/String"
    with pytest.raises(ConfigError, match="the topics are"):
        topic("/vr_rig/hand")


def test_pose_message_round_trip_reorders_the_quaternion():
    ts = typestore()
    pose = Pose((1.0, -2.0, 3.5), (0.5, 0.1, -0.2, 0.8))
    msg = pose_to_msg(ts, pose, 12.345678901)
    q = msg.pose.orientation
    assert (q.x, q.y, q.z, q.w) == (0.1, -0.2, 0.8, 0.5)  # ROS order: x, y, z, w
    t, back = msg_to_pose(msg)
    assert back == pose
    assert t == stamp_seconds(12.345678901)
    raw = ts.serialize_cdr(msg, POSE_STAMPED)
    again = ts.deserialize_cdr(raw, POSE_STAMPED)
    assert msg_to_pose(again)[1] == pose


def test_stamps_round_trip_exactly():
    for t in np.arange(0, 30, 1 / 90):
        s = stamp_seconds(float(t))
        assert stamp_seconds(s) == s


def test_the_doctor_hands_the_environments_rosversion_over_to_debians(tmp_path):
    """PyPI rospkg's rosversion script shadows Debian's on an activated venv's PATH, and
    roscore's launch file then fails; the doctor makes it run Debian's."""
    import subprocess

    from adaptive_autonomy.transport.ros1 import fix_rosversion

    debian = tmp_path / "debian-rosversion"
    debian.write_text('#!/bin/sh\necho "1.15.15 $@"\n')
    debian.chmod(0o755)
    script = tmp_path / "bin" / "rosversion"
    script.parent.mkdir()
    pip_script = "#!/venv/bin/python\nimport sys\nfrom rospkg.rosversion import main\nmain()\n"
    script.write_text(pip_script)
    script.chmod(0o755)
    assert fix_rosversion(script, fix=False, debian=debian) == "shadows Debian's"
    assert script.read_text() == pip_script
    assert fix_rosversion(script, debian=debian) == "handed over to Debian's"
    out = subprocess.run([str(script), "roslaunch"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1.15.15 roslaunch"
    assert fix_rosversion(script, debian=debian) == "ok"  # once is enough
    assert fix_rosversion(tmp_path / "none", debian=debian) == "ok"
    other = tmp_path / "bin" / "other"
    other.write_text(pip_script)
    assert fix_rosversion(other, debian=tmp_path / "no-debian") == "ok"  # no Debian ROS
