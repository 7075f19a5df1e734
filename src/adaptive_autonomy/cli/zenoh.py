"""``aa zenoh run`` and ``aa record``: the graph's nodes over Zenoh, and recording it."""

from __future__ import annotations

import argparse

from ..graph.options import SYNCS
from ..graph.registry import node_names
from .common import (
    MissingTool,
    add_distro_option,
    add_inference_options,
    distro_of,
    domain_id,
    domain_of,
    inference_values,
    parse_params,
    positive_float,
    seed_number,
)


def run(args: argparse.Namespace) -> int:
    from ..graph.options import NodeOptions

    try:
        from ..graph.run import run_zenoh
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[zenoh]'") from None
    params = {"preset": args.preset, **parse_params(args.param), **inference_values(args)}
    for name in ("sync", "cups", "seed", "input_timeout_s"):
        if getattr(args, name) is not None:
            params[name] = getattr(args, name)
    if args.shared_mode is not None:
        params["mode"] = args.shared_mode
    options = NodeOptions.from_params(params)
    try:
        run_zenoh(
            args.nodes,
            args.listen or [],
            args.connect or [],
            args.mode,
            options,
            domain_of(args),
            distro_of(args),
        )
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[zenoh]'") from None
    return 0


def run_record(args: argparse.Namespace) -> int:
    try:
        from ..transport.zenoh_record import record
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[zenoh,record]'") from None
    n = record(
        args.output,
        args.listen or [],
        args.connect or [],
        args.mode,
        args.seconds,
        domain_of(args),
        distro_of(args),
    )
    print(f"recorded {n} messages to {args.output}")
    return 0


def _endpoints(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--listen", action="append", help="endpoint to listen on, e.g. tcp/10.0.0.2:7447"
    )
    p.add_argument("--connect", action="append", help="endpoint to connect to")
    p.add_argument(
        "--mode",
        default="peer",
        choices=("peer", "client", "router"),
        help="Zenoh session mode: peer (default; talks to the endpoints it is given), client "
        "(through a router) or router (routes for the others)",
    )
    p.add_argument(
        "--domain",
        type=domain_id,
        metavar="ID",
        help="ROS domain id the topics are under, 0-232 (default: $ROS_DOMAIN_ID, else 0), "
        "as ROS 2 peers on rmw_zenoh use it",
    )
    add_distro_option(p)


def add(sub: argparse._SubParsersAction) -> None:
    zn = sub.add_parser(
        "zenoh",
        help="run nodes over Zenoh, to spread the parts over machines without ROS",
        description=(
            f"Run one or more of the thesis's nodes ({', '.join(node_names())}) in one "
            "process over one Zenoh session, with the topics laid out as rmw_zenoh does "
            "(docs/deploy.md). Endpoints are explicit: nothing listens on every interface, "
            "and multicast scouting is off."
        ),
    )
    znsub = zn.add_subparsers(dest="zenoh_command", metavar="ZENOH_COMMAND", required=True)
    zr = znsub.add_parser("run", help="run nodes")
    zr.add_argument(
        "nodes",
        nargs="+",
        choices=node_names(),
        metavar="NODE",
        help=f"one or more of: {', '.join(node_names())}",
    )
    _endpoints(zr)
    zr.add_argument(
        "--shared-mode",
        choices=("D", "I", "S"),
        help="aa_shared: D, I or S until /aa_shared/mode says otherwise (default I)",
    )
    zr.add_argument(
        "--sync",
        choices=SYNCS,
        help="aa_user_inference: pair head and proxy by equal stamps (exact), each proxy "
        "with the latest head (latest), or by equal stamps until 10 of each have come "
        "without one pair, then as latest, with a warning (auto, the default); poses "
        "that keep coming stamped 0 (header.stamp unset) are taken at their arrival",
    )
    zr.add_argument("--cups", type=int, help="sim_ros_interface: cups in the scene, 1-3")
    zr.add_argument(
        "--seed", type=seed_number, help="sim_ros_interface, vr_rig: first episode's seed"
    )
    zr.add_argument(
        "--input-timeout",
        dest="input_timeout_s",
        type=float,
        metavar="SECONDS",
        help="sim_ros_interface: stop the arm (a controlled stop) when no command has come "
        "for this long (default 0.2)",
    )
    zr.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="any node option (docs/ros.md), e.g. low=0.2 predictor=amnesic",
    )
    add_inference_options(zr)
    zn.set_defaults(func=run)

    rc = sub.add_parser(
        "record",
        help="record the thesis's topics from Zenoh to a ROS 2 MCAP bag",
        description=(
            "Subscribe to every topic of the thesis's graph on Zenoh and write them to a new "
            "ROS 2 MCAP bag (crash-safe: at most the last second is lost) until Ctrl-C or "
            "--seconds. ROS 1 graphs record with rosbag record; aa replay reads both."
        ),
    )
    rc.add_argument("-o", "--output", required=True, help="new bag folder")
    _endpoints(rc)
    rc.add_argument("--seconds", type=positive_float, help="stop after this long")
    rc.set_defaults(func=run_record)
