"""Benchmarks of the transport: bag write throughput, and the round trip through our
inference node over Zenoh and over ROS 1 against a raw echo measured in the same run.
Writes docs/performance.md.

    make bench            # or: .venv/bin/python benchmarks/bench_transport.py [--no-ros1]
"""

from __future__ import annotations

import argparse
import os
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.transport import topics
from adaptive_autonomy.transport.cdr import encode_pose_stamped
from adaptive_autonomy.transport.messages import pose_to_msg, typestore
from adaptive_autonomy.transport.record import BagRecorder
from adaptive_autonomy.transport.zenoh_link import encode_attachment
from bench_inference import machine, write_block

AA = str(Path(sys.executable).with_name("aa"))
HEAD, PROXY = Pose((0.0, 0.0, 1.6)), Pose((0.4, -0.5, 1.0), (0.9238795, 0, 0, 0.3826834))

ECHO = r"""
import sys, time, zenoh, json
cfg = zenoh.Config()
cfg.insert_json5("mode", '"peer"')
cfg.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
cfg.insert_json5("listen/endpoints", "[]")
cfg.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(cfg)
# The same traffic as our node's without its work: two samples in (head, proxy), and on
# the second two out (target, then alpha; the client waits for alpha), with the same
# publisher options as our nodes (express: no batching).
pub_t = s.declare_publisher("bench/echo/target", express=True)
pub_a = s.declare_publisher("bench/echo/alpha", express=True)
heads = s.declare_subscriber("bench/echo/head", lambda smp: None)
def on_proxy(smp):
    data = smp.payload.to_bytes()
    pub_t.put(data)
    pub_a.put(data[:12])
sub = s.declare_subscriber("bench/echo/proxy", on_proxy)
print("ready", flush=True)
while True:
    time.sleep(1)
"""


def interleaved(n: int, got: threading.Event, senders: tuple, pause_s: float) -> list[list[float]]:
    """Round trips [ms] of each sender, taking turns round by round so that the machine's
    drift (other load, frequency) falls on all of them alike. A sender starts a round;
    ``got`` is set when its answer is back."""
    out: list[list[float]] = [[] for _ in senders]
    for i in range(n):
        for send, times in zip(senders, out, strict=True):
            got.clear()
            t0 = time.perf_counter()
            send(i)
            if got.wait(2.0):
                times.append((time.perf_counter() - t0) * 1e3)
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


def bench_zenoh(n: int) -> tuple[float, float, float]:
    """Median round trip [ms]: raw echo; raw echo fed the bytes our nodes send (CDR made
    per message, rmw_zenoh attachment); and through our inference node."""
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    port = _port()
    here = ZenohNode("bench", listen=[f"tcp/127.0.0.1:{port}"])
    ep = f"tcp/127.0.0.1:{port}"
    echo = subprocess.Popen(
        [sys.executable, "-c", ECHO, ep], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    node = subprocess.Popen(
        [AA, "zenoh", "run", "aa_user_inference", "--connect", ep],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )
    try:
        echo.stdout.readline()
        node.stdout.readline()  # "zenoh nodes [...] up"
        got = threading.Event()
        here.session.declare_subscriber("bench/echo/alpha", lambda s: got.set())
        pub_h = here.session.declare_publisher("bench/echo/head", express=True)
        pub_p = here.session.declare_publisher("bench/echo/proxy", express=True)
        here.subscribe(topics.USER_ALPHA, lambda m, t: got.set())
        ts = typestore()
        payload = bytes(ts.serialize_cdr(pose_to_msg(ts, PROXY, 1.0), topics.POSE_STAMPED))
        time.sleep(2.0)
        gid = bytes(16)

        def raw_send(i: int) -> None:
            pub_h.put(payload)
            pub_p.put(payload)

        def raw_wire(i: int) -> None:
            t = 10.0 + i / 90
            pub_h.put(encode_pose_stamped(t, HEAD), attachment=encode_attachment(i, 1, gid))
            pub_p.put(encode_pose_stamped(t, PROXY), attachment=encode_attachment(i, 1, gid))

        def ours(i: int) -> None:
            t = 10.0 + i / 90
            here.publish_pose(topics.HEAD, HEAD, t)
            here.publish_pose(topics.PROXY, PROXY, t)

        raw, wire, node_rt = interleaved(n, got, (raw_send, raw_wire, ours), pause_s=0.002)
        return statistics.median(raw), statistics.median(wire), statistics.median(node_rt)
    finally:
        for p in (echo, node):
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=10)
        echo.stdout.close()
        node.stdout.close()
        here.close()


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


def bench_ros1(n: int) -> tuple[float, float] | None:
    """Median round trip [ms] on a roscore of its own: a raw rospy echo of the same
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
        procs.append(subprocess.Popen([AA, "ros1", "run", "aa_user_inference"], env=env, **quiet))
        import rospy
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import Float64

        from adaptive_autonomy.transport.ros1 import _fill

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
                pubs[head].publish(_fill(PoseStamped(), HEAD, stamp))
                pubs[proxy].publish(_fill(PoseStamped(), PROXY, stamp))

            return send

        raw, ours = interleaved(
            n,
            got,
            (sender("/bench/head", "/bench/proxy"), sender(topics.HEAD, topics.PROXY)),
            pause_s=0.003,
        )
        rospy.signal_shutdown("done")
        return statistics.median(raw), statistics.median(ours)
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=300)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--no-ros1", action="store_true", help="skip the ROS 1 round trip")
    args = ap.parse_args(argv)
    rate = bench_bag(args.messages)
    raw, wire, ours = bench_zenoh(args.rounds)
    overhead = (ours - raw) / raw
    rows = [
        ("Bag write (PoseStamped to MCAP)", f"{rate:,.0f} messages/s", "", ""),
        ("Zenoh round trip, raw echo of the same traffic (median)", f"{raw:.3f} ms", "", ""),
        (
            "Zenoh round trip, raw echo fed our wire format (CDR + attachment; median)",
            f"{wire:.3f} ms",
            "",
            "",
        ),
        ("Zenoh round trip through aa_user_inference (median)", f"{ours:.3f} ms", "", ""),
        (
            "Zenoh: our overhead over the raw echo",
            f"{overhead * 100:.0f} %",
            "≤ 20 %",
            "met" if overhead <= 0.2 else "NOT met",
        ),
        (
            "Zenoh: our node's overhead over the raw echo of our wire format",
            f"{(ours - wire) / wire * 100:.0f} %",
            "",
            "",
        ),
    ]
    ros = None if args.no_ros1 else bench_ros1(args.rounds)
    if ros is None:
        rows.append(("ROS 1 round trip", "not measured (no ROS 1 here, or --no-ros1)", "", ""))
    else:
        r_raw, r_ours = ros
        r_over = (r_ours - r_raw) / r_raw
        rows += [
            (
                "ROS 1 round trip, raw rospy echo of the same traffic (median)",
                f"{r_raw:.3f} ms",
                "",
                "",
            ),
            ("ROS 1 round trip through aa_user_inference (median)", f"{r_ours:.3f} ms", "", ""),
            (
                "ROS 1: our overhead over the raw echo",
                f"{r_over * 100:.0f} %",
                "≤ 20 %",
                "met" if r_over <= 0.2 else "NOT met",
            ),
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
