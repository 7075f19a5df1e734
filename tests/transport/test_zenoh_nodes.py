"""The Zenoh user-inference node on loopback: the core's very outputs for the same input,
whatever order head and proxy arrive in, and malformed input dropped."""

from __future__ import annotations

import importlib.util
import math
import socket
import threading
import time

import numpy as np
import pytest

from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.inference import HeadHandInference

from ..conftest import random_unit_quaternions, require_or_skip


@pytest.fixture(autouse=True)
def _needs_zenoh():
    require_or_skip(
        importlib.util.find_spec("zenoh") is not None, "eclipse-zenoh is not installed ([zenoh])"
    )


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


_user = None


def _start(bus, sync: str = "exact"):
    """aa_user_inference from the node registry, on ``bus``."""
    global _user
    from adaptive_autonomy.graph import NodeOptions, registry

    (_user,) = registry.start(bus, ["aa_user_inference"], NodeOptions(sync=sync))
    return _user


class _Answers:
    """What aa_user_inference answers, as a client sees it: the stamped user_target and
    the unstamped user_alpha published with it, paired one for one (as the graph pairs
    them: a Float64 has no stamp of its own)."""

    def __init__(self, client):
        from adaptive_autonomy.transport import topics

        self.targets: list[tuple[float, np.ndarray]] = []
        self.alphas: list[float] = []
        self.lock = threading.Lock()
        client.subscribe(topics.USER_TARGET, self._on_target)
        client.subscribe(topics.USER_ALPHA, self._on_alpha)

    def _on_target(self, stamp, v) -> None:
        with self.lock:
            self.targets.append((stamp, np.array(v[:3])))

    def _on_alpha(self, stamp, a) -> None:
        assert stamp is None  # the Float64 carries no stamp
        with self.lock:
            self.alphas.append(a)

    def pairs(self) -> list[tuple[float, float, np.ndarray]]:
        """(stamp, alpha, target) of each answer complete so far."""
        with self.lock:
            return [(st, a, tg) for (st, tg), a in zip(self.targets, self.alphas, strict=False)]


def _stream(n: int) -> list[tuple[float, Pose, Pose]]:
    """Samples whose every pose differs, so that a head paired with the wrong proxy
    changes the output."""
    rng = np.random.default_rng(7)
    qh, qp = random_unit_quaternions(rng, n), random_unit_quaternions(rng, n)
    return [
        (
            100.0 + k / 90,
            Pose(rng.normal((0, 0, 1.6), 0.05), qh[k]),
            Pose(rng.normal((0.4, -0.3, 1.0), 0.1), qp[k]),
        )
        for k in range(n)
    ]


@pytest.mark.parametrize("proxy_first", [False, True])
def test_user_inference_over_zenoh_equals_the_core(proxy_first):
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    ep = _endpoint()
    node = ZenohNode("aa_user_inference", listen=[ep])
    client = ZenohNode("client", connect=[ep])
    try:
        _start(node)
        samples = _stream(150)
        answers = _Answers(client)
        time.sleep(1.0)
        for t, head, proxy in samples:
            first, second = (topics.PROXY, proxy), (topics.HEAD, head)
            if not proxy_first:
                first, second = second, first
            client.publish_pose(*first, t)
            client.publish_pose(*second, t)  # at once: the node's two threads race
            time.sleep(0.002)  # between pairs: Zenoh drops what a burst overflows
        deadline = time.time() + 15
        while time.time() < deadline and len(answers.pairs()) < len(samples):
            time.sleep(0.05)
        got = {round(st, 6): (a, tg) for st, a, tg in answers.pairs()}
        assert len(got) == len(samples), f"{len(got)} of {len(samples)} answered"
        core = HeadHandInference(_user.options.inference)  # the node's own (the default preset)
        for t, head, proxy in samples:
            sent_t = round(t * 1e9) * 1e-9  # what the header carries
            est = core.update(sent_t, head, proxy)
            key = round(sent_t, 6)
            assert got[key][0] == pytest.approx(est.alpha, abs=1e-12)
            np.testing.assert_allclose(got[key][1], est.rubber.position, atol=1e-12)
        assert node.dropped == 0 and _user.dropped == 0
    finally:
        client.close()
        node.close()


def test_user_inference_over_zenoh_drops_malformed_pairs():
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.cdr import encode_pose_stamped
    from adaptive_autonomy.transport.zenoh_link import ZenohNode, key_expr

    ep = _endpoint()
    node = ZenohNode("aa_user_inference", listen=[ep])
    client = ZenohNode("client", connect=[ep])
    try:
        user = _start(node)
        answers = _Answers(client)
        time.sleep(1.0)
        head, proxy = Pose((0, 0, 1.6)), Pose((0.4, -0.5, 1.0), (0.9238795, 0, 0, 0.3826834))
        good = encode_pose_stamped(1.0, head)
        client.session.put(key_expr(topics.HEAD), b"\x00\x01\x00")  # no stamp
        client.session.put(key_expr(topics.HEAD), good[:30])  # truncated, stamp 1.0
        client.publish_pose(topics.PROXY, proxy, 1.0)
        nan = Pose((math.nan, 0, 1.0), proxy.wxyz)
        client.publish_pose(topics.HEAD, head, 2.0)
        client.publish_pose(topics.PROXY, nan, 2.0)  # a NaN field
        client.publish_pose(topics.HEAD, head, 3.0)
        client.publish_pose(topics.PROXY, proxy, 3.0)  # a good pair
        deadline = time.time() + 10
        while time.time() < deadline and not (answers.pairs() and node.dropped + user.dropped >= 3):
            time.sleep(0.05)
        time.sleep(0.3)
        alphas = answers.pairs()
        assert [round(st, 6) for st, _, _ in alphas] == [3.0]
        assert 0.0 < alphas[0][1] <= 1.0
        assert node.dropped == 2 and user.dropped == 1  # two that do not decode, one NaN
    finally:
        client.close()
        node.close()


def test_latest_sync_pairs_each_proxy_with_the_latest_head():
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    ep = _endpoint()
    node = ZenohNode("aa_user_inference", listen=[ep])
    client = ZenohNode("client", connect=[ep])
    try:
        _start(node, sync="latest")
        got: list[float] = []
        client.subscribe(topics.USER_TARGET, lambda st, v: got.append(st))
        time.sleep(1.0)
        client.publish_pose(topics.HEAD, Pose((0, 0, 1.6)), 5.0)
        time.sleep(0.2)
        for k in range(3):  # stamped apart from the head: still answered
            client.publish_pose(topics.PROXY, Pose((0.4, -0.5, 1.0)), 5.01 + k / 90)
            time.sleep(0.05)
        deadline = time.time() + 10
        while time.time() < deadline and len(got) < 3:
            time.sleep(0.05)
        assert [round(st, 4) for st in got] == [round(5.01 + k / 90, 4) for k in range(3)]
    finally:
        client.close()
        node.close()


@pytest.mark.parametrize("how", ["flag", "ROS_DOMAIN_ID", "ROS_DISTRO=humble"])
def test_aa_zenoh_run_serves_the_domain_it_is_given(how):
    """``aa zenoh run --domain 7`` (or $ROS_DOMAIN_ID=7, as ROS 2 peers set it) answers a
    raw Zenoh peer's poses under domain 7's keys, on domain 7's keys, and not on domain
    0's: a peer in another domain would otherwise hear nothing. Under $ROS_DISTRO=humble
    it answers on Humble's keys (no type hash) with rmw_zenoh 0.1's attachment."""
    import os
    import subprocess
    import sys

    import zenoh

    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.cdr import encode_pose_stamped
    from adaptive_autonomy.transport.zenoh_link import key_expr

    ep = _endpoint()
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_DOMAIN_ID", "ROS_DISTRO")}
    cmd = [sys.executable, "-m", "adaptive_autonomy", "zenoh", "run", "aa_user_inference"]
    cmd += ["--listen", ep]
    distro = "jazzy"
    if how == "flag":
        cmd += ["--domain", "7"]
    else:
        env["ROS_DOMAIN_ID"] = "7"
    if how == "ROS_DISTRO=humble":
        env["ROS_DISTRO"] = distro = "humble"
    node = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", f'["{ep}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    peer = zenoh.open(conf)
    heard: dict[int, list[tuple[str, bytes]]] = {0: [], 7: []}
    try:
        subs = [
            peer.declare_subscriber(
                key_expr(topics.USER_ALPHA, d).rsplit("/", 1)[0] + "/*",
                lambda s, d=d: heard[d].append((str(s.key_expr), s.attachment.to_bytes())),
            )
            for d in (0, 7)
        ]
        head, proxy = Pose((0, 0, 1.6)), Pose((0.4, -0.5, 1.0), (0.9238795, 0, 0, 0.3826834))
        deadline = time.time() + 20
        t = 1.0
        while time.time() < deadline and len(heard[7]) < 3:  # until the node is up and answers
            for d in (0, 7):
                peer.put(key_expr(topics.HEAD, d, distro), encode_pose_stamped(t, head))
                peer.put(key_expr(topics.PROXY, d, distro), encode_pose_stamped(t, proxy))
            t += 1 / 90
            time.sleep(0.05)
        time.sleep(0.3)
        assert len(heard[7]) >= 3, node.stderr.read() if node.poll() is not None else "no answer"
        assert heard[0] == []
        want = key_expr(topics.USER_ALPHA, 7, distro)
        assert {k for k, _ in heard[7]} == {want}
        assert {len(a) for _, a in heard[7]} == {77 if distro == "humble" else 33}
        del subs
    finally:
        peer.close()
        node.terminate()
        out, err = node.communicate(timeout=10)
    assert f"domain 7, {distro}" in out, (out, err)
    assert "Traceback" not in err, err


def test_a_bad_domain_is_one_clear_line():
    import os
    import subprocess
    import sys

    aa = [sys.executable, "-m", "adaptive_autonomy"]
    env = {**os.environ, "ROS_DOMAIN_ID": "seven"}
    bad_env = subprocess.run([*aa, "record", "-o", "x", "--seconds", "1"], env=env,
                             capture_output=True, text=True, timeout=60)  # fmt: skip
    assert bad_env.returncode == 2 and "Traceback" not in bad_env.stderr
    assert "$ROS_DOMAIN_ID: a ROS domain id is 0-232, got 'seven'" in bad_env.stderr
    for value in ("233", "-1", "x"):
        out = subprocess.run([*aa, "zenoh", "run", "aa_user_inference", "--domain", value],
                             capture_output=True, text=True, timeout=60)  # fmt: skip
        assert out.returncode == 2 and "a ROS domain id is 0-232" in out.stderr, out.stderr
