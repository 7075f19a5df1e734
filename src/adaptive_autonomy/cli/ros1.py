"""``aa ros1``: the rospy shim's doctor, and the graph's nodes on ROS 1."""

from __future__ import annotations

import argparse

from ..graph.registry import node_names
from .common import MissingTool


def _doctor() -> int:
    from ..transport import ros1

    d = ros1.doctor(fix=True)

    def state(missing: tuple[str, ...]) -> str:
        return "ok" if not missing else "missing " + ", ".join(missing)

    print(
        "\n".join(
            [
                f"Debian ROS packages: {state(d.missing_debian)}",
                f"pip modules (the [ros1] extra): {state(d.missing_pip)}",
                f"commands: {state(d.missing_commands)}",
                f"shim: {d.shim or 'not installed'}",
                f"rospy importable: {'yes' if d.importable else 'no'}",
                f"the environment's rosversion: {d.rosversion}",
            ]
        )
    )
    if d.missing_debian or d.missing_commands:
        print(
            "install with: apt-get install -y ros-core python3-rospy python3-rosbag "
            "python3-geometry-msgs python3-std-msgs"
        )
    if d.missing_pip:
        print("install with: pip install 'adaptive-autonomy[ros1]'")
    return 0 if d.ok else 1


def run(args: argparse.Namespace) -> int:
    if args.ros1_command == "doctor":
        return _doctor()
    from ..graph.run import run_ros1

    try:
        run_ros1(args.node)
    except ImportError as exc:
        raise MissingTool(f"{exc}: run `aa ros1 doctor`") from None
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    r1 = sub.add_parser(
        "ros1",
        help="the thesis's nodes on ROS 1, with its names and topics",
        description=(
            "ROS 1 interoperability. 'doctor' makes Debian's rospy importable from this "
            "environment (a narrow shim) and says what is missing; 'run NODE' runs one of "
            f"the thesis's nodes ({', '.join(node_names())}) against ROS_MASTER_URI "
            "(default http://127.0.0.1:11311); node parameters are private rosparams, e.g. "
            "_window_s:=0.3 _mode:=S (docs/ros.md lists them)."
        ),
    )
    r1sub = r1.add_subparsers(dest="ros1_command", metavar="ROS1_COMMAND", required=True)
    r1sub.add_parser("doctor", help="set up the rospy shim, or say what is missing")
    rn = r1sub.add_parser("run", help="run a node")
    rn.add_argument("node", choices=node_names())
    rn.add_argument("ros_args", nargs=argparse.REMAINDER, help="ROS remappings and _param:=value")
    r1.set_defaults(func=run)
