"""ROS 1 as a bus for the thesis's nodes (extra ``[ros1]``; ROS 1 itself from
Debian: ros-core, python3-rospy, python3-rosbag, python3-geometry-msgs, python3-std-msgs).

rospy is not on PyPI. Debian builds it for its Python 3.11; :func:`install_shim` makes it
importable from this project's virtual environment through a narrow shim: a folder of
links to just the ROS packages below, named by a ``.pth`` file. The rest of Debian's
dist-packages stays out of the way.
"""

from __future__ import annotations

import math
import os
import shutil
import site
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from . import topics
from .cdr import PoseValues, finite_values
from .messages import stamp_parts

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
#: Debian's rosversion, which roscore's launch file runs (``rosversion roslaunch``).
DEBIAN_ROSVERSION = Path("/usr/bin/rosversion")
#: What the [ros1] extra's rospkg (from PyPI) puts in the environment's bin as rosversion:
#: it does not know Debian's layout, so with the environment's bin first on PATH (an
#: activated venv) ``roscore`` fails ("Cannot load command parameter [rosversion]").
_PIP_ROSVERSION = "from rospkg.rosversion import main"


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
    rosversion: str = "ok"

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
    rosversion = fix_rosversion(Path(sys.prefix) / "bin" / "rosversion", fix)
    try:
        importable = (
            not missing_pip
            and importlib.util.find_spec("rospy") is not None
            and importlib.util.find_spec("geometry_msgs") is not None
        )
    except (ImportError, ValueError):
        importable = False
    return Doctor(missing_debian, missing_pip, missing_cmd, shim, importable, rosversion)


def fix_rosversion(script: Path, fix: bool = True, debian: Path = DEBIAN_ROSVERSION) -> str:
    """Make the environment's ``rosversion`` (PyPI rospkg's, which shadows Debian's on an
    activated venv's PATH and breaks ``roscore``) hand over to Debian's. Returns what was
    found: "ok" (nothing to do), "shadows Debian's" (not fixed) or "handed over to
    Debian's" (the script replaced by one line that runs Debian's)."""
    try:
        text = script.read_text()
    except OSError:
        return "ok"
    if _PIP_ROSVERSION not in text or not debian.exists():
        return "ok"
    if not fix:
        return "shadows Debian's"
    script.write_text(
        f'#!/bin/sh\n# aa ros1 doctor: Debian\'s rosversion knows its ROS\nexec {debian} "$@"\n'
    )
    return "handed over to Debian's"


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


def _fill_values(msg: Any, values: Any, stamp: Any, frame_id: str = "world") -> Any:
    """Fill a PoseStamped from ``(px, py, pz, w, x, y, z)``."""
    px, py, pz, w, x, y, z = values
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = float(px), float(py), float(pz)
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg


class _StampCache:
    """rospy Times of stamps [s], rounded as a header rounds them (rospy's ``from_sec``
    truncates). A node publishes several messages per sample: the last is kept, as one
    tuple so that threads never see a stamp with another's time."""

    def __init__(self, rospy: Any):
        self._rospy = rospy
        self._last: tuple[float, Any] = (math.nan, None)

    def remember(self, stamp: float, time: Any) -> None:
        """A stamp that came in, with its rospy Time: an answer stamped alike reuses it."""
        self._last = (stamp, time)

    def time(self, stamp: float) -> Any:
        last = self._last
        if last[0] == stamp:
            return last[1]
        sec, nsec = stamp_parts(stamp)
        t = self._rospy.Time(sec, nsec)
        self._last = (stamp, t)
        return t


class Ros1Publisher:
    """One topic's rospy publisher (the bus's :class:`~.bus.Publisher`)."""

    def __init__(self, rospy: Any, name: str, msgtype: str, stamps: _StampCache):
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import Float64, String

        cls = {topics.POSE_STAMPED: PoseStamped, topics.FLOAT64: Float64, topics.STRING: String}
        self._stamps = stamps
        self._cls = cls[msgtype]
        # A String (the mode) is latched: a node that connects later still gets it.
        latch = msgtype == topics.STRING
        self._pub = rospy.Publisher(name, self._cls, queue_size=200, latch=latch)

    def pose(self, values: Any, stamp: float) -> None:
        """Publish a PoseStamped of seven floats, stamped [s]."""
        self._pub.publish(_fill_values(self._cls(), values, self._stamps.time(stamp)))

    def value(self, value: float, stamp: float) -> None:
        """Publish a Float64 (it has no stamp: ``stamp`` is not sent)."""
        self._pub.publish(self._cls(data=float(value)))

    def text(self, text: str) -> None:
        """Publish a String."""
        self._pub.publish(self._cls(data=str(text)))

    def wanted(self) -> bool:
        """Whether a subscriber is connected."""
        return bool(self._pub.get_num_connections())


class Ros1Bus:
    """ROS 1 as the nodes' :class:`~.bus.Bus` (a Float64 comes without a stamp:
    ``float_stamps`` is False). Makes the process a ROS node.

    Args:
        node_name: The ROS node name.
        disable_signals: Leave the process's signals to its owner (the console).

    Raises:
        ConfigError: when rospy is not importable.
    """

    float_stamps = False

    def __init__(self, node_name: str, disable_signals: bool = False):
        os.environ.setdefault("ROS_MASTER_URI", "http://127.0.0.1:11311")
        os.environ.setdefault("ROS_IP", "127.0.0.1")
        try:
            import rospy
        except ImportError:
            raise ConfigError("rospy is not importable: run `aa ros1 doctor`") from None
        rospy.init_node(node_name, disable_signals=disable_signals)
        self.rospy = rospy
        self.dropped = 0
        self._pubs: dict[str, Ros1Publisher] = {}
        self._stamps = _StampCache(rospy)

    def publisher(self, name: str) -> Ros1Publisher:
        """The publisher of a topic of the table (made on first use)."""
        if name not in self._pubs:
            kind = topics.topic(name).msgtype
            self._pubs[name] = Ros1Publisher(self.rospy, name, kind, self._stamps)
        return self._pubs[name]

    def subscribe(self, name: str, callback: Callable[[float | None, Any], None]) -> None:
        """Call ``callback(stamp, value)`` per message (the bus interface); a pose with a
        field that is not a finite number is dropped with a warning."""
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import Float64, String

        kind = topics.topic(name).msgtype
        stamps = self._stamps
        if kind == topics.POSE_STAMPED:

            def on_pose(msg: Any) -> None:
                v = _values_of(msg)
                if v is None:
                    self.dropped += 1
                    self.rospy.logwarn_throttle(5.0, f"dropped a malformed {name}")
                    return
                st = msg.header.stamp
                stamp = st.secs + st.nsecs * 1e-9
                stamps.remember(stamp, st)
                callback(stamp, v)

            self.rospy.Subscriber(name, PoseStamped, on_pose)
        else:
            cls = Float64 if kind == topics.FLOAT64 else String
            self.rospy.Subscriber(name, cls, lambda m: callback(None, m.data))

    def now(self) -> float:
        """ROS time, [s]."""
        return float(self.rospy.Time.now().to_sec())

    def spin(self) -> None:
        """Serve callbacks until ROS shuts the node down."""
        self.rospy.spin()

    def close(self) -> None:
        """Leave the ROS graph."""
        self.rospy.signal_shutdown("done")


def private_params() -> dict[str, Any]:
    """The node's private parameters (``_name:=value`` on the command line), by name."""
    import rospy

    prefix = rospy.get_name().rstrip("/") + "/"
    return {
        n[len(prefix) :]: rospy.get_param(n)
        for n in rospy.get_param_names()
        if n.startswith(prefix) and "/" not in n[len(prefix) :]
    }
