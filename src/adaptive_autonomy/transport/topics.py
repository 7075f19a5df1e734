"""The topic table of the thesis's ROS graph, defined once (SPEC.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError

#: ROS 2 names of the message types (ROS 1: geometry_msgs/PoseStamped, std_msgs/Float64).
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
FLOAT64 = "std_msgs/msg/Float64"
STRING = "std_msgs/msg/String"


#: ROS 2 distributions by name, for the Zenoh transport: Humble's rmw_zenoh (0.1.x) has no
#: type hashes and the older attachment; the later ones (Iron on) both.
DISTROS = ("humble", "iron", "jazzy", "kilted", "rolling")


@dataclass(frozen=True)
class Topic:
    """One topic: its name, message type and the node that publishes it ("protocol":
    whoever runs the experiment)."""

    name: str
    msgtype: str
    node: str

    @property
    def ros1_type(self) -> str:
        """The ROS 1 spelling of the type, e.g. geometry_msgs/PoseStamped."""
        return self.msgtype.replace("/msg/", "/")


TOPICS: tuple[Topic, ...] = (
    Topic("/vr_rig/head_pose", POSE_STAMPED, "/vr_rig"),
    Topic("/vr_rig/interaction_proxy_pose", POSE_STAMPED, "/vr_rig"),
    Topic("/aa_user_inference/user_target", POSE_STAMPED, "/aa_user_inference"),
    Topic("/aa_user_inference/user_alpha", FLOAT64, "/aa_user_inference"),
    Topic("/aa_user_inference/inferred_target", POSE_STAMPED, "/aa_user_inference"),
    Topic("/aa_auto_inference/auto_target", POSE_STAMPED, "/aa_auto_inference"),
    Topic("/aa_auto_inference/auto_alpha", FLOAT64, "/aa_auto_inference"),
    Topic("/aa_shared/target", POSE_STAMPED, "/aa_shared"),
    Topic("/aa_shared/confidence", FLOAT64, "/aa_shared"),
    Topic("/aa_shared/mode", STRING, "protocol"),
    Topic("/sim_ros_interface/GripperPose", POSE_STAMPED, "/sim_ros_interface"),
    Topic("/sim_ros_interface/Cup1Pose", POSE_STAMPED, "/sim_ros_interface"),
    Topic("/sim_ros_interface/Cup2Pose", POSE_STAMPED, "/sim_ros_interface"),
    Topic("/sim_ros_interface/Cup3Pose", POSE_STAMPED, "/sim_ros_interface"),
)

_BY_NAME = {t.name: t for t in TOPICS}

HEAD = "/vr_rig/head_pose"
PROXY = "/vr_rig/interaction_proxy_pose"
USER_TARGET = "/aa_user_inference/user_target"
USER_ALPHA = "/aa_user_inference/user_alpha"
#: The inferred target (the window's mean): the autonomy's nominal target.
INFERRED_TARGET = "/aa_user_inference/inferred_target"
AUTO_TARGET = "/aa_auto_inference/auto_target"
AUTO_ALPHA = "/aa_auto_inference/auto_alpha"
SHARED_TARGET = "/aa_shared/target"
SHARED_CONFIDENCE = "/aa_shared/confidence"
#: "D", "I" or "S": each message starts a new episode (a trial) in that mode, in every
#: node (published by whoever runs the protocol; not a topic of the thesis).
MODE = "/aa_shared/mode"
GRIPPER = "/sim_ros_interface/GripperPose"
CUP1 = "/sim_ros_interface/Cup1Pose"
#: The cups' topics, in order (a scene has 1-3 cups; the first is the operator's goal).
CUPS = (CUP1, "/sim_ros_interface/Cup2Pose", "/sim_ros_interface/Cup3Pose")


def topic(name: str) -> Topic:
    """The table's entry for a topic name.

    Raises:
        ConfigError: for a name not in the table, listing those that are.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(f"unknown topic {name!r}; the topics are {sorted(_BY_NAME)}") from None
