"""Benchmarks of the transport: bag write throughput, and the round trip through our
inference node over Zenoh and over ROS 1 against a raw echo measured in the same run.
Writes docs/performance.md.

    make bench            # or: .venv/bin/python benchmarks/bench_transport.py [--no-ros1]
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.transport import topics
from adaptive_autonomy.transport.messages import pose_to_msg, typestore
from adaptive_autonomy.transport.record import BagRecorder
from bench_inference import machine, write_block

AA = str(Path(sys.executable).with_name("aa"))
HEAD, PROXY = Pose((0.0, 0.0, 1.6)), Pose((0.4, -0.5, 1.0), (0.9238795, 0, 0, 0.3826834))

ECHO = r"""
import sys, time, zenoh, json
from adaptive_autonomy.transport import topics
from adaptive_autonomy.transport.zenoh_link import key_expr
cfg = zenoh.Config()
cfg.insert_json5("mode", '"peer"')
cfg.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
cfg.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(cfg)
# The same traffic as our node's without its work: two samples in (head, proxy), and on
# the second two out (target, then alpha; the client waits for alpha), with the same
# publisher options as our nodes (express: no batching). "bare": short keys; "ours":
# our nodes' key expressions, so that the very client that talks to our node talks to it.
if sys.argv[2] == "bare":
    keys = ["bench/head", "bench/proxy", "bench/target", "bench/alpha"]
else:
    keys = [key_expr(t) for t in (topics.HEAD, topics.PROXY, topics.USER_TARGET, topics.USER_ALPHA)]
pub_t = s.declare_publisher(keys[2], express=True)
pub_a = s.declare_publisher(keys[3], express=True)
heads = s.declare_subscriber(keys[0], lambda smp: None)
def on_proxy(smp):
    data = smp.payload.to_bytes()
    pub_t.put(data)
    pub_a.put(data[:12])  # the header and stamp: a Float64 in CDR
sub = s.declare_subscriber(keys[1], on_proxy)
print("ready", flush=True)
while True:
    time.sleep(1)
"""


def interleaved(n: int, got: threading.Event, senders: tuple, pause_s: float) -> list[list[float]]:
    """Round trips [ms] of each sender, taking turns round by round, in a new random order
    each round, so that the machine's drift (other load, frequency) falls on all of them
    alike and none always follows the same other. A sender starts a round; ``got`` is set
    when its answer is back. Each sender should have a server process of its own: a
    process that answers two senders in a row answers the second warm."""
    out: list[list[float]] = [[] for _ in senders]
    order = list(range(len(senders)))
    rng = random.Random(0)
    for i in range(n):
        rng.shuffle(order)
        for k in order:
            got.clear()
            t0 = time.perf_counter()
            senders[k](i)
            if got.wait(2.0):
                out[k].append((time.perf_counter() - t0) * 1e3)
            time.sleep(pause_s)
    return out


def bench_bag(n: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        bag = BagRecorder(Path(tmp) / "b")
        t0 = time.perf_counter()
        for i in range(n):
            bag.pose(topics.HEAD, i / 90, HEAD)
        bag.close()
        return n / (time.perf_counter() - t0)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_zenoh(n: int) -> tuple[list[float], list[float], list[float]]:
    """Round trips [ms] over Zenoh on loopback, each case a network of its own (a
    client session here, one server process listening):

    - bare: a raw echo on short keys, the client sending fixed bytes and waking on the
      answer's arrival: Zenoh's own floor from Python;
    - echo: a raw echo on our key expressions, fed by the very client code that feeds our
      node (``ZenohNode.publish_pose``: CDR and attachment made per message;
      ``ZenohNode.subscribe``: the answer decoded);
    - ours: that client and our aa_user_inference node.

    "ours" against "echo" is what our node adds; against "bare", what our whole path
    (both ends' encoding and decoding, and the node) adds.
    """
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    eps = {case: f"tcp/127.0.0.1:{_port()}" for case in ("bare", "echo", "ours")}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", ECHO, eps[case], case],
            stdout=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        for case in ("bare", "echo")
    ]
    procs.append(
        subprocess.Popen(
            # The thesis preset: the figure measures the node and the transport, and so
            # compares with the earlier ones (the recommended preset's attention step adds
            # ~1.3 µs per pair in-process; benchmarks/bench_inference.py measures methods).
            [
                AA,
                "zenoh",
                "run",
                "aa_user_inference",
                "--listen",
                eps["ours"],
                "--preset",
                "thesis",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )
    )
    clients: list[ZenohNode] = []
    try:
        for p in procs:
            p.stdout.readline()  # "ready", "zenoh nodes [...] up"
        clients = [ZenohNode(f"bench_{c}", connect=[eps[c]]) for c in ("bare", "echo", "ours")]
        bare, echo, ours = clients
        got = threading.Event()
        bare.session.declare_subscriber("bench/alpha", lambda s: got.set())
        pub_h = bare.session.declare_publisher("bench/head", express=True)
        pub_p = bare.session.declare_publisher("bench/proxy", express=True)
        for c in (echo, ours):
            c.subscribe(topics.USER_ALPHA, lambda stamp, value: got.set())
        ts = typestore()
        payload = bytes(ts.serialize_cdr(pose_to_msg(ts, PROXY, 1.0), topics.POSE_STAMPED))
        time.sleep(2.0)

        def bare_send(i: int) -> None:
            pub_h.put(payload)
            pub_p.put(payload)

        def sender(client: ZenohNode):
            def send(i: int) -> None:
                t = 10.0 + i / 90
                client.publish_pose(topics.HEAD, HEAD, t)
                client.publish_pose(topics.PROXY, PROXY, t)

            return send

        bare_t, echo_t, ours_t = interleaved(
            n, got, (bare_send, sender(echo), sender(ours)), pause_s=0.002
        )
        return bare_t, echo_t, ours_t
    finally:
        for c in clients:
            c.close()
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=10)
            p.stdout.close()


ROS_ECHO = r"""
import rospy
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64
rospy.init_node("raw_echo")
pt = rospy.Publisher("/bench/target", PoseStamped, queue_size=50)
pa = rospy.Publisher("/bench/alpha", Float64, queue_size=50)
rospy.Subscriber("/bench/head", PoseStamped, lambda m: None)
def on_proxy(m):
    pt.publish(m)
    pa.publish(Float64(data=0.5))
rospy.Subscriber("/bench/proxy", PoseStamped, on_proxy)
rospy.spin()
"""


def bench_ros1(n: int) -> tuple[list[float], list[float]] | None:
    """Round trips [ms] on a roscore of its own: a raw rospy echo of the same
    traffic, and our aa_user_inference node. None when ROS 1 is not installed."""
    from adaptive_autonomy.transport import ros1

    if shutil.which("roscore") is None or not ros1.doctor(fix=True).importable:
        return None
    port = _port()
    home = tempfile.mkdtemp()
    env = dict(
        os.environ,
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=home,
        ROS_LOG_DIR=home,
    )
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME", "ROS_LOG_DIR")})
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, **quiet)
    procs = [core]
    try:
        for _ in range(80):
            if subprocess.run(["rostopic", "list"], env=env, capture_output=True).returncode == 0:
                break
            time.sleep(0.5)
        procs.append(subprocess.Popen([sys.executable, "-c", ROS_ECHO], env=env, **quiet))
        node = [AA, "ros1", "run", "aa_user_inference", "_preset:=thesis"]  # as above
        procs.append(subprocess.Popen(node, env=env, **quiet))
        import rospy
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import Float64

        from adaptive_autonomy.transport.ros1 import _fill_values

        head_v = (*HEAD.position.tolist(), *HEAD.wxyz.tolist())
        proxy_v = (*PROXY.position.tolist(), *PROXY.wxyz.tolist())

        rospy.init_node("bench_client", disable_signals=True)
        got = threading.Event()
        rospy.Subscriber("/bench/alpha", Float64, lambda m: got.set())
        rospy.Subscriber(topics.USER_ALPHA, Float64, lambda m: got.set())
        pubs = {
            k: rospy.Publisher(k, PoseStamped, queue_size=50)
            for k in ("/bench/head", "/bench/proxy", topics.HEAD, topics.PROXY)
        }
        time.sleep(3.0)

        def sender(head: str, proxy: str):
            def send(i: int) -> None:
                stamp = rospy.Time.from_sec(100.0 + i / 90)
                pubs[head].publish(_fill_values(PoseStamped(), head_v, stamp))
                pubs[proxy].publish(_fill_values(PoseStamped(), proxy_v, stamp))

            return send

        raw, ours = interleaved(
            n,
            got,
            (sender("/bench/head", "/bench/proxy"), sender(topics.HEAD, topics.PROXY)),
            pause_s=0.003,
        )
        rospy.signal_shutdown("done")
        return raw, ours
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        shutil.rmtree(home, ignore_errors=True)


def overhead(ours: list[float], base: list[float], boot: int = 2000) -> tuple[float, float, float]:
    """(ratio of medians - 1, and its 95 % bootstrap interval): how much longer our round
    trip is than the baseline's, and how sure this run is of it (it does not cover the
    spread from run to run, which on a shared machine is a few points)."""
    rng = np.random.default_rng(0)
    a, b = np.asarray(ours), np.asarray(base)
    ra = np.median(rng.choice(a, (boot, a.size)), axis=1)
    rb = np.median(rng.choice(b, (boot, b.size)), axis=1)
    lo, hi = np.percentile(ra / rb - 1, [2.5, 97.5])
    return float(np.median(a) / np.median(b) - 1), float(lo), float(hi)


def goal_row(name: str, ours: list[float], base: list[float]) -> tuple[str, str, str, str]:
    """A table row for the ≤ 20 % goal: met only if the whole interval is under it."""
    over, lo, hi = overhead(ours, base)
    verdict = "met" if hi <= 0.2 else "NOT met" if lo > 0.2 else "at the goal (interval spans 20 %)"
    return name, f"{over * 100:.0f} % (95 % CI {lo * 100:.0f}-{hi * 100:.0f} %)", "≤ 20 %", verdict


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=1000)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--no-ros1", action="store_true", help="skip the ROS 1 round trip")
    args = ap.parse_args(argv)
    rate = bench_bag(args.messages)
    bare, echo, ours = bench_zenoh(args.rounds)
    med = statistics.median
    rows = [
        ("Bag write (PoseStamped to MCAP)", f"{rate:,.0f} messages/s", "", ""),
        (
            "Zenoh round trip, bare raw echo (short keys, fixed bytes; median)",
            f"{med(bare):.3f} ms",
            "",
            "",
        ),
        (
            "Zenoh round trip, raw echo on our keys, fed by our client (median)",
            f"{med(echo):.3f} ms",
            "",
            "",
        ),
        (
            "Zenoh round trip, our client and aa_user_inference (median)",
            f"{med(ours):.3f} ms",
            "",
            "",
        ),
        goal_row("Zenoh: our node's overhead over the raw echo (same client)", ours, echo),
        (
            "Zenoh: our whole path (client + node) over the bare echo",
            f"{overhead(ours, bare)[0] * 100:.0f} %",
            "",
            "",
        ),
    ]
    ros = None if args.no_ros1 else bench_ros1(args.rounds)
    if ros is None:
        rows.append(("ROS 1 round trip", "not measured (no ROS 1 here, or --no-ros1)", "", ""))
    else:
        r_raw, r_ours = ros
        rows += [
            (
                "ROS 1 round trip, raw rospy echo of the same traffic (median)",
                f"{med(r_raw):.3f} ms",
                "",
                "",
            ),
            (
                "ROS 1 round trip through aa_user_inference (median)",
                f"{med(r_ours):.3f} ms",
                "",
                "",
            ),
            goal_row("ROS 1: our overhead over the raw echo", r_ours, r_raw),
        ]
    for name, value, goal, verdict in rows:
        print(f"{name:<55}  {value:>24}  {goal:>7}  {verdict}")
    if not args.no_write:
        write_block(
            "bench_transport",
            f"Measured on {machine()}, by `python benchmarks/bench_transport.py`.",
            rows,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
