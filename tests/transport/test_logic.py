"""The autonomy-side nodes' logic (shared by the ROS 1 and the Zenoh nodes), and the
Zenoh nodes on loopback."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from adaptive_autonomy import Pose
from adaptive_autonomy.arbitration import SpeedPolicy, blend
from adaptive_autonomy.autonomy import AutonomyInference, cup_goal
from adaptive_autonomy.transport.logic import AutoInferenceLogic, SharedLogic

CUP, GRIP, PROXY = (0.9, 0.1, 0.05), (0.5, 0.0, 0.35), (0.6, 0.0, 0.3)


def test_auto_inference_waits_for_the_scene_then_predicts_the_cup():
    logic = AutoInferenceLogic()
    assert logic.on_proxy(0.0, Pose(PROXY)) is None  # no gripper, no cups yet
    logic.gripper = Pose(GRIP)
    assert logic.on_proxy(0.0, Pose(PROXY)) is None
    logic.on_cup(0, Pose(CUP))
    logic.user_target = Pose(CUP)
    logic.on_user_alpha(1.0)
    out = logic.on_proxy(1.0, Pose(PROXY, (0.0, 0.0, 0.0, 1.0)))
    assert out is not None
    target, alpha = out
    np.testing.assert_allclose(target.position, CUP)
    np.testing.assert_allclose(target.wxyz, (0.0, 0.0, 0.0, 1.0))  # the proxy's orientation
    ref = AutonomyInference()
    ref.reset([cup_goal("cup1", Pose(CUP))], np.array(PROXY))
    want = ref.update(1.0, PROXY, GRIP, nominal=CUP, user_alpha=1.0)
    assert want is not None and alpha == pytest.approx(want.alpha)
    logic.on_user_alpha(float("nan"))
    assert logic.user_alpha == 0.0


def test_a_moved_cup_starts_a_new_episode():
    logic = AutoInferenceLogic()
    logic.gripper = Pose(GRIP)
    logic.on_cup(0, Pose(CUP))
    logic.on_proxy(0.0, Pose(PROXY))
    first = logic.inference.goals
    logic.on_cup(0, Pose((0.7, -0.3, 0.05)))  # a new trial: the cup elsewhere
    logic.on_proxy(0.1, Pose(PROXY))
    assert logic.inference.goals is not first
    np.testing.assert_allclose(logic.inference.goals[0].position, (0.7, -0.3, 0.05))


def test_shared_blends_by_the_autonomy_and_gates_by_the_user():
    logic = SharedLogic()
    user = Pose((0.2, 0.0, 0.6))
    assert logic.target(user) is user  # the autonomy has not spoken
    logic.auto_target = Pose((1.0, 0.4, 0.2))
    logic.on_auto_alpha(0.25)
    np.testing.assert_allclose(
        logic.target(user).position, blend(user, logic.auto_target, 0.25).position
    )
    logic.on_auto_alpha(7.0)
    assert logic.auto_alpha == 1.0
    assert logic.confidence(0.55) == pytest.approx(SpeedPolicy().speed(0.55))
    assert logic.confidence(float("nan")) == 0.0


def test_the_zenoh_autonomy_nodes_answer_on_loopback():
    pytest.importorskip("zenoh")
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.zenoh_link import ZenohNode
    from adaptive_autonomy.transport.zenoh_nodes import start_auto_inference, start_shared

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    nodes = ZenohNode("aa_auto_inference_aa_shared", listen=[ep])
    client = ZenohNode("test_client", connect=[ep])
    try:
        start_auto_inference(nodes)
        start_shared(nodes)
        got: dict[str, list] = {topics.AUTO_ALPHA: [], topics.SHARED_TARGET: []}
        client.subscribe(topics.AUTO_ALPHA, lambda v, t: got[topics.AUTO_ALPHA].append(v))
        client.subscribe(topics.SHARED_TARGET, lambda v, t: got[topics.SHARED_TARGET].append(v))
        time.sleep(1.0)
        for k in range(40):
            t = 1.0 + k / 90
            client.publish_pose(topics.GRIPPER, Pose(GRIP), t)
            client.publish_pose(topics.CUP1, Pose(CUP), t)
            client.publish_value(topics.USER_ALPHA, 1.0, t)
            client.publish_pose(topics.USER_TARGET, Pose((0.6, 0.0, 0.3)), t)
            client.publish_pose(topics.PROXY, Pose(PROXY), t)
            time.sleep(0.01)
        deadline = time.time() + 10
        while time.time() < deadline and not (got[topics.AUTO_ALPHA] and got[topics.SHARED_TARGET]):
            time.sleep(0.05)
        assert got[topics.AUTO_ALPHA] and all(0 <= a <= 1 for a in got[topics.AUTO_ALPHA])
        time.sleep(0.3)
        last = got[topics.SHARED_TARGET][-1][1].position
        # Once the autonomy speaks, the shared target leaves the user's toward the cup.
        assert np.linalg.norm(last - CUP) < np.linalg.norm(np.array([0.6, 0.0, 0.3]) - CUP)
    finally:
        client.close()
        nodes.close()


def test_stamp_pairs_pair_equal_stamps_whichever_comes_first():
    from adaptive_autonomy.transport.logic import StampPairs

    got: list[tuple[str, str]] = []
    pairs = StampPairs(lambda h, p: got.append((h, p)), queue=3)
    pairs.head(1, "h1")
    assert got == []
    pairs.proxy(1, "p1")  # head first
    pairs.proxy(2, "p2")
    pairs.head(2, "h2")  # proxy first: still (head, proxy)
    assert got == [("h1", "p1"), ("h2", "p2")]
    assert pairs.waiting() == (0, 0)
    pairs.head(3, "h3")
    pairs.proxy(4, "p4")  # other stamps never pair
    assert pairs.waiting() == (1, 1) and len(got) == 2
    for k in range(5, 9):  # the queue keeps the newest 3 unpaired heads
        pairs.head(k, f"h{k}")
    assert pairs.waiting() == (3, 1)
    pairs.proxy(3, "p3")  # h3 was the oldest: dropped, p3 waits
    pairs.proxy(8, "p8")
    assert got[2:] == [("h8", "p8")]
    with pytest.raises(ValueError):
        StampPairs(lambda h, p: None, queue=0)


def test_stamp_pairs_from_two_threads_pair_everything_once():
    import threading

    from adaptive_autonomy.transport.logic import StampPairs

    got: list[tuple[int, int]] = []
    pairs = StampPairs(lambda h, p: got.append((h, p)), queue=10_000)
    n = 5000
    threads = [
        threading.Thread(target=lambda: [pairs.head(k, k) for k in range(n)]),
        threading.Thread(target=lambda: [pairs.proxy(k, -k) for k in range(n)]),
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert sorted(got) == [(k, -k) for k in range(n)]
    assert pairs.waiting() == (0, 0)
