"""ROS 1 nodes with the thesis's names and topics (extra ``[ros1]``; ROS 1 itself from
Debian: ros-core, python3-rospy, python3-rosbag, python3-geometry-msgs, python3-std-msgs).

rospy is not on PyPI. Debian builds it for its Python 3.11; :func:`install_shim` makes it
importable from this project's virtual environment through a narrow shim: a folder of
links to just the ROS packages below, named by a ``.pth`` file. The rest of Debian's
dist-packages stays out of the way.
"""

from __future__ import annotations

import functools
import math
import os
import shutil
import site
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import InferenceConfig
from ..errors import ConfigError
from ..geometry import Pose
from . import topics
from .cdr import PoseValues, finite_values

#: Where Debian installs the ROS 1 Python packages.
DEBIAN_DIST = Path("/usr/lib/python3/dist-packages")
#: The ROS packages the nodes need from Debian (pip provides rospkg, catkin_pkg, yaml,
#: Cryptodome and gnupg: the [ros1] extra).
ROS_PACKAGES = (
    "catkin",
    "genmsg",
    "genpy",
    "geometry_msgs",
    "message_filters",
    "rosbag",
    "roscpp",
    "rosgraph",
    "rosgraph_msgs",
    "roslib",
    "roslz4",
    "rospy",
    "std_msgs",
)
PIP_MODULES = ("rospkg", "catkin_pkg", "yaml", "Cryptodome", "gnupg")
COMMANDS = ("roscore", "rostopic", "rosbag")
NODES = ("aa_user_inference", "aa_auto_inference", "aa_shared", "sim_ros_interface", "vr_rig")


def _shim_dir() -> Path:
    return Path(sys.prefix) / "aa-ros1-shim"


@dataclass(frozen=True)
class Doctor:
    """What ``aa ros1 doctor`` found."""

    missing_debian: tuple[str, ...]
    missing_pip: tuple[str, ...]
    missing_commands: tuple[str, ...]
    shim: Path | None
    importable: bool

    @property
    def ok(self) -> bool:
        return self.importable and not self.missing_commands


def install_shim() -> Path:
    """Link the ROS packages into a folder of the environment and name it in a .pth file.

    Raises:
        ConfigError: when Debian's ROS packages are missing, naming the apt packages.
    """
    missing = [p for p in ROS_PACKAGES if not (DEBIAN_DIST / p).exists()]
    if missing:
        raise ConfigError(
            f"Debian's ROS 1 packages are missing ({missing}): apt-get install -y ros-core "
            "python3-rospy python3-rosbag python3-geometry-msgs python3-std-msgs"
        )
    shim = _shim_dir()
    shim.mkdir(exist_ok=True)
    for name in ROS_PACKAGES:
        link = shim / name
        if not link.exists():
            link.symlink_to(DEBIAN_DIST / name)
    pth = Path(site.getsitepackages()[0]) / "aa_ros1_shim.pth"
    pth.write_text(str(shim) + "\n")
    if str(shim) not in sys.path:
        sys.path.append(str(shim))
    return shim


def doctor(fix: bool = True) -> Doctor:
    """Check (and with ``fix``, set up) everything the ROS 1 nodes need."""
    import importlib.util

    missing_debian = tuple(p for p in ROS_PACKAGES if not (DEBIAN_DIST / p).exists())
    missing_pip = tuple(m for m in PIP_MODULES if importlib.util.find_spec(m) is None)
    missing_cmd = tuple(c for c in COMMANDS if shutil.which(c) is None)
    shim = None
    if fix and not missing_debian:
        shim = install_shim()
    try:
        importable = (
            not missing_pip
            and importlib.util.find_spec("rospy") is not None
            and importlib.util.find_spec("geometry_msgs") is not None
        )
    except (ImportError, ValueError):
        importable = False
    return Doctor(missing_debian, missing_pip, missing_cmd, shim, importable)


# -- message conversion (rospy messages have the same fields as the typestore's) ----------


def _values_of(msg: Any) -> PoseValues | None:
    """The pose of a rospy PoseStamped as ``(px, py, pz, w, x, y, z)``, or None if a
    field is not a finite number."""
    p, q = msg.pose.position, msg.pose.orientation
    values = (p.x, p.y, p.z, q.w, q.x, q.y, q.z)
    try:
        return values if finite_values(values) else None
    except TypeError:  # a field that is not a number
        return None


def _pose_of(msg: Any) -> tuple[float, Pose] | None:
    """(stamp, pose) of a rospy PoseStamped, or None if a field is not finite."""
    v = _values_of(msg)
    if v is None:
        return None
    st = msg.header.stamp
    return st.secs + st.nsecs * 1e-9, Pose(v[:3], v[3:])


def _fill_values(msg: Any, values: Any, stamp: Any, frame_id: str = "world") -> Any:
    """Fill a PoseStamped from ``(px, py, pz, w, x, y, z)``."""
    px, py, pz, w, x, y, z = values
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = float(px), float(py), float(pz)
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg


def _fill(msg: Any, pose: Pose, stamp: Any, frame_id: str = "world") -> Any:
    return _fill_values(msg, (*pose.position.tolist(), *pose.wxyz.tolist()), stamp, frame_id)


def _params() -> InferenceConfig:
    import rospy

    keys = ("window_s", "max_samples", "distance_scale", "sigma_scale", "rays", "forward_axis")
    values = {k: rospy.get_param("~" + k) for k in keys if rospy.has_param("~" + k)}
    return InferenceConfig.from_dict(values)


# -- the nodes ----------------------------------------------------------------------------


def run_user_inference() -> None:
    """/aa_user_inference: head and proxy in, user_target (the rubber target) and
    user_alpha out, stamped with the input's stamp. Head and proxy are paired by equal
    stamps, whichever arrives first (``~sync: exact``, :class:`~.logic.StampPairs`, as
    message_filters' TimeSynchronizer pairs them) or each proxy with the latest head
    (``~sync: latest``). Messages with non-finite fields are dropped with a warning."""
    import rospy
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64

    from ..inference import HeadHandInference
    from .logic import StampPairs

    rospy.init_node("aa_user_inference")
    inference = HeadHandInference(_params())
    pub_target = rospy.Publisher(topics.USER_TARGET, PoseStamped, queue_size=50)
    pub_alpha = rospy.Publisher(topics.USER_ALPHA, Float64, queue_size=50)

    def infer(head_msg: Any, proxy_msg: Any) -> None:
        head, proxy = _values_of(head_msg), _values_of(proxy_msg)
        if head is None or proxy is None:
            rospy.logwarn("dropped a head/proxy pair with non-finite fields")
            return
        st = proxy_msg.header.stamp
        est = inference.update_values(st.secs + st.nsecs * 1e-9, head, proxy)
        pub_target.publish(_fill_values(PoseStamped(), est.floats[6:], st))
        pub_alpha.publish(Float64(data=est.alpha))

    sync = rospy.get_param("~sync", "exact")
    if sync == "exact":
        pairs = StampPairs(infer, 200)  # rospy calls back on a thread per subscription

        def offer(side: Callable[[Any, Any], None]) -> Callable[[Any], None]:
            def on(m: Any) -> None:
                side((m.header.stamp.secs, m.header.stamp.nsecs), m)

            return on

        rospy.Subscriber(topics.HEAD, PoseStamped, offer(pairs.head))
        rospy.Subscriber(topics.PROXY, PoseStamped, offer(pairs.proxy))
    elif sync == "latest":
        latest: dict[str, Any] = {}
        rospy.Subscriber(topics.HEAD, PoseStamped, lambda m: latest.__setitem__("head", m))
        rospy.Subscriber(
            topics.PROXY,
            PoseStamped,
            lambda m: infer(latest["head"], m) if "head" in latest else None,
        )
    else:
        raise ConfigError(f"~sync must be 'exact' or 'latest', got {sync!r}")
    rospy.spin()


def _autonomy_params() -> Any:
    import rospy

    from ..autonomy import AutonomyConfig

    names = [f.name for f in __import__("dataclasses").fields(AutonomyConfig)]
    values = {k: rospy.get_param("~" + k) for k in names if rospy.has_param("~" + k)}
    return AutonomyConfig(**values)


def run_auto_inference() -> None:
    """/aa_auto_inference: the autonomy side. In: the operator's proxy, the gripper, the
    cups (/sim_ros_interface/Cup1Pose, Cup2Pose, Cup3Pose: those that are published), and
    the user side (user_target as the nominal
    target, user_alpha as its weight). Out, on each proxy message, stamped with it:
    auto_target (the most probable cup's grasp point, with the proxy's orientation: a cup
    is round) and auto_alpha. Parameters: the fields of ``AutonomyConfig``
    (``~predictor``, ``~rationality``, ...) and ``~reset_distance`` (a cup moving farther
    than this, 0.2 m, starts a new episode)."""
    import rospy
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64

    from .logic import AutoInferenceLogic

    rospy.init_node("aa_auto_inference")
    logic = AutoInferenceLogic(_autonomy_params(), float(rospy.get_param("~reset_distance", 0.2)))
    pub_target = rospy.Publisher(topics.AUTO_TARGET, PoseStamped, queue_size=50)
    pub_alpha = rospy.Publisher(topics.AUTO_ALPHA, Float64, queue_size=50)

    def pose_in(name: str, store: Callable[[Pose], None]) -> Callable[[Any], None]:
        def on(msg: Any) -> None:
            got = _pose_of(msg)
            if got is None:
                rospy.logwarn("dropped a %s with non-finite fields", name)
                return
            store(got[1])

        return on

    def on_proxy(msg: Any) -> None:
        got = _pose_of(msg)
        out = None if got is None else logic.on_proxy(*got)
        if out is None:
            return
        target, alpha = out
        pub_target.publish(_fill(PoseStamped(), target, msg.header.stamp))
        pub_alpha.publish(Float64(data=alpha))

    rospy.Subscriber(
        topics.GRIPPER, PoseStamped, pose_in("gripper pose", lambda p: setattr(logic, "gripper", p))
    )
    for i, name in enumerate(topics.CUPS):
        rospy.Subscriber(name, PoseStamped, pose_in("cup pose", functools.partial(logic.on_cup, i)))
    rospy.Subscriber(
        topics.USER_TARGET,
        PoseStamped,
        pose_in("user target", lambda p: setattr(logic, "user_target", p)),
    )
    rospy.Subscriber(topics.USER_ALPHA, Float64, lambda m: logic.on_user_alpha(m.data))
    rospy.Subscriber(topics.PROXY, PoseStamped, on_proxy)
    rospy.spin()


def run_shared() -> None:
    """/aa_shared: the arbitration. On each user target: /aa_shared/target = the blend
    ``(1 - a) user_target + a auto_target`` (slerp for the orientation) with a the latest
    auto_alpha (the user's target alone until the autonomy side speaks); on each user
    alpha: /aa_shared/confidence = the speed policy of the user's alpha alone (``~low``
    0.3, ``~high`` 0.8): the robot slows when the operator looks away, whatever the
    autonomy thinks."""
    import rospy
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64

    from ..arbitration import SpeedPolicy
    from .logic import SharedLogic

    rospy.init_node("aa_shared")
    logic = SharedLogic(
        SpeedPolicy(float(rospy.get_param("~low", 0.3)), float(rospy.get_param("~high", 0.8)))
    )
    pub_target = rospy.Publisher(topics.SHARED_TARGET, PoseStamped, queue_size=50)
    pub_conf = rospy.Publisher(topics.SHARED_CONFIDENCE, Float64, queue_size=50)

    def on_auto_target(msg: Any) -> None:
        got = _pose_of(msg)
        if got is None:
            rospy.logwarn("dropped an auto target with non-finite fields")
            return
        logic.auto_target = got[1]

    def on_target(msg: Any) -> None:
        got = _pose_of(msg)
        if got is None:
            rospy.logwarn("dropped a target with non-finite fields")
            return
        m = logic.target(got[1])
        pub_target.publish(_fill(PoseStamped(), m, msg.header.stamp, msg.header.frame_id))

    rospy.Subscriber(topics.USER_TARGET, PoseStamped, on_target)
    rospy.Subscriber(
        topics.USER_ALPHA,
        Float64,
        lambda m: pub_conf.publish(Float64(data=logic.confidence(m.data))),
    )
    rospy.Subscriber(topics.AUTO_TARGET, PoseStamped, on_auto_target)
    rospy.Subscriber(topics.AUTO_ALPHA, Float64, lambda m: logic.on_auto_alpha(m.data))
    rospy.spin()


def run_sim_interface() -> None:
    """/sim_ros_interface: the MuJoCo cell as a node. Follows /aa_shared/target at the
    speed /aa_shared/confidence sets (holding until both have arrived), steps at 500 Hz
    in real time, publishes GripperPose and Cup1Pose (and Cup2Pose, Cup3Pose with
    ``~cups`` 2 or 3) at ``~rate`` Hz (default 50)."""
    import rospy
    from geometry_msgs.msg import PoseStamped

    from ..sim import DT, Cell, CellConfig
    from ..sim.scene import SceneConfig

    rospy.init_node("sim_ros_interface")
    cell = Cell(CellConfig(scene=SceneConfig(cups=int(rospy.get_param("~cups", 1)))))
    cell.reset(int(rospy.get_param("~seed", 0)))
    state: dict[str, Any] = {"target": None, "speed": 0.0}

    def on_target(msg: Any) -> None:
        got = _pose_of(msg)
        if got is not None:
            state["target"] = got[1]

    def on_conf(msg: Any) -> None:
        state["speed"] = msg.data if math.isfinite(msg.data) else 0.0

    from std_msgs.msg import Float64

    rospy.Subscriber(topics.SHARED_TARGET, PoseStamped, on_target)
    rospy.Subscriber(topics.SHARED_CONFIDENCE, Float64, on_conf)
    pub_g = rospy.Publisher(topics.GRIPPER, PoseStamped, queue_size=10)
    pub_c = [
        rospy.Publisher(name, PoseStamped, queue_size=10)
        for name in topics.CUPS[: cell.config.scene.cups]
    ]
    every = max(1, round(1.0 / (DT * float(rospy.get_param("~rate", 50.0)))))
    rate = rospy.Rate(1.0 / DT)
    tick = 0
    while not rospy.is_shutdown():
        cell.follow(state["target"], state["speed"])
        tick += 1
        if tick % every == 0:
            now = rospy.Time.now()
            pub_g.publish(_fill(PoseStamped(), cell.tcp_pose(), now))
            for pub, cup in zip(pub_c, cell.cup_poses(), strict=True):
                pub.publish(_fill(PoseStamped(), cup, now))
        rate.sleep()


def run_vr_rig() -> None:
    """/vr_rig without a console (``aa console --publish ros1`` is the console's own
    bridge): publishes a simulated focused operator reaching
    for a cup at ``~cup`` ([x, y, z], default [0.7, 0.2, 0.06]) from ``~start``, at 90 Hz,
    head and proxy with equal stamps."""
    import numpy as np
    import rospy
    from geometry_msgs.msg import PoseStamped

    from ..operators import FocusedOperator
    from ..pipeline import RobotState

    rospy.init_node("vr_rig")
    cup = Pose(tuple(rospy.get_param("~cup", [0.7, 0.2, 0.06])))
    start = Pose(tuple(rospy.get_param("~start", [0.5, 0.0, 0.35])))
    robot = RobotState(0.0, start, (cup,))
    op = FocusedOperator()
    op.reset(robot, np.random.default_rng(int(rospy.get_param("~seed", 0))))
    pub_h = rospy.Publisher(topics.HEAD, PoseStamped, queue_size=50)
    pub_p = rospy.Publisher(topics.PROXY, PoseStamped, queue_size=50)
    rate = rospy.Rate(float(rospy.get_param("~rate", 90.0)))
    t0 = rospy.Time.now()
    while not rospy.is_shutdown():
        now = rospy.Time.now()
        s = op.sample((now - t0).to_sec(), robot)
        pub_h.publish(_fill(PoseStamped(), s.head, now))
        pub_p.publish(_fill(PoseStamped(), s.proxy, now))
        rate.sleep()


class VrRigPublisher:
    """The console as /vr_rig on ROS 1: publishes each sample's head and proxy poses,
    stamped with the sample's time. Call it as a console sample listener.

    Args:
        node_name: The ROS node name.
    """

    def __init__(self, node_name: str = "vr_rig"):
        os.environ.setdefault("ROS_MASTER_URI", "http://127.0.0.1:11311")
        os.environ.setdefault("ROS_IP", "127.0.0.1")
        try:
            import rospy
            from geometry_msgs.msg import PoseStamped
        except ImportError:
            raise ConfigError("rospy is not importable: run `aa ros1 doctor`") from None
        # The console owns the process's signals (Ctrl-C stops the console).
        rospy.init_node(node_name, disable_signals=True)
        self._rospy, self._msg = rospy, PoseStamped
        self._head = rospy.Publisher(topics.HEAD, PoseStamped, queue_size=50)
        self._proxy = rospy.Publisher(topics.PROXY, PoseStamped, queue_size=50)

    def __call__(self, sample: Any, command: Any = None) -> None:
        stamp = self._rospy.Time.from_sec(sample.t)
        self._head.publish(_fill(self._msg(), sample.head, stamp))
        self._proxy.publish(_fill(self._msg(), sample.proxy, stamp))

    def close(self) -> None:
        """Leave the ROS graph."""
        self._rospy.signal_shutdown("console stopped")


RUNNERS = {
    "aa_user_inference": run_user_inference,
    "aa_auto_inference": run_auto_inference,
    "aa_shared": run_shared,
    "sim_ros_interface": run_sim_interface,
    "vr_rig": run_vr_rig,
}


def run_node(name: str) -> None:
    """Run one node until ROS shuts it down.

    Raises:
        ConfigError: for an unknown node, or when rospy cannot be imported.
    """
    if name not in RUNNERS:
        raise ConfigError(f"unknown node {name!r}; nodes: {list(RUNNERS)}")
    os.environ.setdefault("ROS_MASTER_URI", "http://127.0.0.1:11311")
    os.environ.setdefault("ROS_IP", "127.0.0.1")
    try:
        import rospy  # noqa: F401
    except ImportError:
        raise ConfigError("rospy is not importable: run `aa ros1 doctor`") from None
    RUNNERS[name]()
