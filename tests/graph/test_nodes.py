"""The graph's nodes on a bus inside the process: the chain aa_user_inference ->
aa_auto_inference -> aa_shared gives the in-process pipeline's numbers in every mode,
whether the bus stamps Float64 messages (Zenoh) or not (ROS 1); the mode topic starts
episodes; the options are defined once. The same over real Zenoh and a real roscore:
tests/integration/test_chain.py."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adaptive_autonomy import Pose, RobotState, Sample
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.graph import NODES, NodeOptions, node_names, registry
from adaptive_autonomy.graph.lockstep import drive, in_process
from adaptive_autonomy.synthetic import synthetic_session
from adaptive_autonomy.transport import topics
from adaptive_autonomy.transport.bus import LocalBus

CHAIN = ["aa_user_inference", "aa_auto_inference", "aa_shared"]


def steps(n: int = 400, seed: int = 3) -> list[tuple[Sample, RobotState]]:
    """A focused reach then a distraction, with a gripper that moves toward the cup and
    two cups (so that the autonomy has a choice to make)."""
    s = synthetic_session(seed=seed, focused_s=2.5, distracted_s=2.0)
    a = s.samples
    cups = (Pose(s.cup), Pose(s.cup + np.array([0.0, 0.35, 0.0])))
    out = []
    for i in range(min(n, len(a.t))):
        grip = Pose(np.array([0.5, 0.0, 0.35]) + (s.cup - [0.5, 0.0, 0.35]) * i / (1.5 * n))
        sample = Sample(
            float(a.t[i]),
            Pose(a.head_pos[i], a.head_wxyz[i]),
            Pose(a.proxy_pos[i], a.proxy_wxyz[i]),
        )
        out.append((sample, RobotState(float(a.t[i]), grip, cups)))
    return out


def _graph(float_stamps: bool, options: NodeOptions | None = None):
    node_bus = LocalBus(float_stamps)
    nodes = registry.start(node_bus, CHAIN, options or NodeOptions())
    return node_bus, nodes


@pytest.mark.parametrize("float_stamps", [True, False], ids=["zenoh-like", "ros1-like"])
@pytest.mark.parametrize("mode", ["D", "I", "S"])
def test_the_chain_gives_the_pipeline_numbers(mode, float_stamps):
    options = NodeOptions.from_params({"distance_scale": 0.1, "sigma_scale": 0.1, "rays": True})
    bus, _ = _graph(float_stamps, options)
    run = steps()
    graph = drive(bus, run, mode, settle_s=0, robot_lead_s=0)
    want = in_process(run, mode, options)
    assert len(graph) == len(want) == len(run)
    for g, w in zip(graph, want, strict=True):
        assert g.t == w.t
        assert g.user_alpha == pytest.approx(w.user_alpha, abs=1e-12)
        np.testing.assert_allclose(g.rubber, w.rubber, atol=1e-12)
        np.testing.assert_allclose(g.target, w.target, atol=1e-12)
        assert g.speed == pytest.approx(w.speed, abs=1e-12)
    speeds = np.array([w.speed for w in want])
    assert speeds.max() > 0.5 and (mode == "D" or speeds.min() < 0.5)  # the test has teeth


@pytest.mark.parametrize("float_stamps", [True, False], ids=["zenoh-like", "ros1-like"])
def test_the_user_node_takes_the_gripper_with_gaze_gripper(float_stamps):
    """With ``gaze_gripper`` the user node pairs each sample with the latest gripper
    pose, as the pipeline takes the robot state's: the chain's numbers are the
    pipeline's, and they differ from those without the option (it acted: the gripper
    here is where the head looks, 1 m along its ray, so the look away is at the arm)."""
    from adaptive_autonomy.geometry import forward_scalar
    from adaptive_autonomy.presets import preset

    params = {**preset("recommended").inference.to_dict(), "gaze_gripper": True}
    options = NodeOptions.from_params(params)
    bus, _ = _graph(float_stamps, options)
    run = []
    for sample, robot in steps():
        h = sample.head
        ray = np.array(forward_scalar(*h.wxyz.tolist(), (1.0, 0.0, 0.0)))
        run.append((sample, RobotState(robot.t, Pose(h.position + ray), robot.cups)))
    graph = drive(bus, run, "I", settle_s=0, robot_lead_s=0)
    want = in_process(run, "I", options)
    assert [g.t for g in graph] == [w.t for w in want]
    np.testing.assert_allclose([g.user_alpha for g in graph], [w.user_alpha for w in want],
                               atol=1e-12, rtol=0)  # fmt: skip
    plain = in_process(run, "I", NodeOptions.from_params({**params, "gaze_gripper": False}))
    assert max(abs(w.user_alpha - p.user_alpha) for w, p in zip(want, plain, strict=True)) > 0.01


def test_mode_s_over_the_chain_really_blends():
    bus, _ = _graph(True)
    run = steps()
    s, i = drive(bus, run, "S", settle_s=0, robot_lead_s=0), in_process(run, "I")
    pairs = zip(s, i, strict=True)
    differs = [np.linalg.norm(np.subtract(a.target[:3], b.target[:3])) for a, b in pairs]
    assert max(differs) > 0.01  # the autonomy moved the target


def test_each_mode_message_starts_a_new_episode_in_every_node():
    bus, nodes = _graph(True)
    run = steps(60)
    first = drive(bus, run, "I", settle_s=0, robot_lead_s=0)
    again = drive(bus, run, "I", settle_s=0, robot_lead_s=0)  # same stamps: accepted anew
    assert [o.user_alpha for o in first] == [o.user_alpha for o in again]
    assert all(n.episodes == 2 for n in nodes)
    shared = next(n for n in nodes if n.name == "aa_shared")
    drive(bus, run[:5], "D", settle_s=0, robot_lead_s=0)
    assert shared.mode.value == "D"
    bus.publisher(topics.MODE).text("X")  # not a mode: dropped, the mode stays
    assert shared.mode.value == "D" and shared.dropped == 1


def test_a_non_finite_message_is_dropped_counted_and_said(caplog):
    bus, nodes = _graph(True)
    user = nodes[0]
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for k in range(12):  # (a rig whose tracking is lost sends such poses on and on)
            bus.publisher(topics.HEAD).pose((float("nan"), 0, 1.6, 1, 0, 0, 0), 1.0 + k)
            bus.publisher(topics.PROXY).pose((0.4, 0, 1.0, 1, 0, 0, 0), 1.0 + k)
    assert user.dropped == 12 and bus.sent.get(topics.USER_ALPHA, 0) == 0
    said = [r.getMessage() for r in caplog.records if "not a finite number" in r.getMessage()]
    assert said == [
        "aa_user_inference: 1 message with a value that is not a finite number dropped so far"
        " (tracking lost?)",
        "aa_user_inference: 10 messages with a value that is not a finite number dropped so"
        " far (tracking lost?)",
    ]


def test_the_registry_the_cli_and_the_docs_list_the_same_nodes():
    from adaptive_autonomy.cli import build_parser

    assert node_names() == (
        "vr_rig", "aa_user_inference", "aa_auto_inference", "aa_shared", "sim_ros_interface"
    )  # fmt: skip
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    ros1_run = next(a for a in sub["ros1"]._actions if a.dest == "ros1_command").choices["run"]
    assert tuple(next(a for a in ros1_run._actions if a.dest == "node").choices) == node_names()
    zenoh_run = next(a for a in sub["zenoh"]._actions if a.dest == "zenoh_command").choices["run"]
    assert tuple(next(a for a in zenoh_run._actions if a.dest == "nodes").choices) == node_names()
    from pathlib import Path

    ros_md = (Path(__file__).parents[2] / "docs" / "ros.md").read_text()
    for name in NODES:
        assert f"`{name}`" in ros_md, f"docs/ros.md does not list {name}"


def test_node_options_are_defined_once_and_checked():
    o = NodeOptions.from_params({"window_s": 0.3, "low": 0.2, "predictor": "amnesic", "mode": "S"})
    assert o.inference.window_s == 0.3 and o.policy.low == 0.2
    assert o.autonomy.predictor == "amnesic" and o.mode.value == "S"
    with pytest.raises(ConfigError, match="valid"):
        NodeOptions.from_params({"windw_s": 0.3})
    with pytest.raises(ConfigError):
        NodeOptions(cups=4)
    with pytest.raises(ConfigError):
        NodeOptions(sync="nearest")
    with pytest.raises(ConfigError):
        registry.start(LocalBus(), ["aa_nope"], NodeOptions())


def test_the_docs_table_of_the_nodes_is_the_registrys():
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "ros.md").read_text()
    start = text.index("<!-- nodes table: generated from the registry -->\n")
    end = text.index("<!-- end of nodes table -->")
    assert text[start:end].split("\n", 1)[1] == registry.markdown_table()


@pytest.mark.parametrize("name", node_names())
def test_each_node_declares_the_topics_it_uses(name):
    pytest.importorskip("mujoco")
    bus = LocalBus()
    NODES[name](bus, NodeOptions(cups=3)).start()
    cls = NODES[name]
    assert bus.subscribed() == set(cls.subscribes)
    assert bus.publishers == set(cls.publishes)


def test_a_duplicate_late_or_far_future_stamp_publishes_nothing():
    bus, nodes = _graph(True)
    user = nodes[0]
    run = steps(30)
    drive(bus, run, "I", settle_s=0, robot_lead_s=0)
    sent, dropped = dict(bus.sent), user.dropped
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    last = run[-1][0]
    for t in (last.t, last.t - 0.05, last.t + 1e6):  # duplicate, late, far future
        head.pose((*last.head.position.tolist(), *last.head.wxyz.tolist()), t)
        proxy.pose((*last.proxy.position.tolist(), *last.proxy.wxyz.tolist()), t)
    assert user.dropped == dropped + 3
    for name in (topics.USER_ALPHA, topics.USER_TARGET, topics.SHARED_TARGET):
        assert bus.sent.get(name, 0) == sent.get(name, 0), name  # the last command stands


def test_sim_ros_interface_stops_the_arm_when_commands_stop(cell):
    import threading
    import time

    from adaptive_autonomy.graph.world import SimNode

    bus = LocalBus(True)
    node = SimNode(bus, NodeOptions(input_timeout_s=0.2, stop_s=0.6))
    node.start()
    stop = threading.Event()
    runner = threading.Thread(target=node.run, args=(stop,), daemon=True)
    runner.start()
    try:
        target, conf = bus.publisher(topics.SHARED_TARGET), bus.publisher(topics.SHARED_CONFIDENCE)
        start = node.cell.tcp_position().copy()
        goal = start + np.array([0.0, 0.6, 0.0])  # far: the arm is still moving at the end
        for _ in range(15):  # commands for 0.3 s, then nothing
            conf.value(1.0, 0.0)
            target.pose((*goal.tolist(), *node.cell.tcp_pose().wxyz.tolist()), 0.0)
            time.sleep(0.02)
        moved_while_fed = float(np.linalg.norm(node.cell.tcp_position() - start))
        time.sleep(1.2)  # past the age limit and the ramp
        with node.lock:
            a = node.cell.tcp_position().copy()
        time.sleep(0.3)
        with node.lock:
            b = node.cell.tcp_position().copy()
    finally:
        stop.set()
        runner.join(timeout=5)
    assert moved_while_fed > 0.02  # it was moving
    assert node.stops == 1 and node.watchdog.stale
    assert float(np.linalg.norm(b - a)) < 1e-3  # at rest, short of the goal
    assert float(np.linalg.norm(goal - b)) > 0.1


def test_a_source_that_restarts_its_clock_is_followed_again_and_logged(caplog):
    from dataclasses import replace

    bus, nodes = _graph(True)
    user = nodes[0]
    # The client's clock is at 100 s ...
    run = [(replace(s, t=s.t + 100.0), replace(r, t=r.t + 100.0)) for s, r in steps(40)]
    drive(bus, run, "I", settle_s=0, robot_lead_s=0)
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    sent = bus.sent.get(topics.USER_ALPHA, 0)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for k in range(6):  # ... then it restarted: its clock starts again near 0
            s = run[k][0]
            t = 0.5 + k / 90
            head.pose((*s.head.position.tolist(), *s.head.wxyz.tolist()), t)
            proxy.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), t)
    # The first two are dropped (a glitch is not a restart), the third starts anew.
    assert bus.sent.get(topics.USER_ALPHA, 0) == sent + 4
    assert user.stage.inference.stamps.resyncs == 1
    assert any("clock restarted" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("axis", ["+x", "-z"])
def test_a_rig_whose_poses_look_along_another_axis_is_logged_once(caplog, axis):
    """The first 90 pairs of a rig whose poses look along -z (WebXR's convention, not
    converted) given to a node that takes +x: one warning that names the axis, and the
    estimates go on. With forward_axis -z, or with the poses in ours, nothing."""
    from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply

    bus, _ = _graph(True, NodeOptions.from_params({"forward_axis": axis}))
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    turn = quat_from_axis_angle((0.0, 1.0, 0.0), -np.pi / 2)  # body -z to where +x was
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for converted in (False, True):
            bus.publisher(topics.MODE).text("D")  # a new episode
            for s, _ in steps(120):
                hq, pq = s.head.wxyz, s.proxy.wxyz
                if converted:
                    hq, pq = quat_multiply(hq, turn), quat_multiply(pq, turn)
                head.pose((*s.head.position.tolist(), *hq.tolist()), s.t)
                proxy.pose((*s.proxy.position.tolist(), *pq.tolist()), s.t)
    said = [r.getMessage() for r in caplog.records if "forward axis" in r.getMessage()]
    if axis == "+x":  # our poses first: the check passes on them, and is not made again
        assert said == []
    else:  # -z on our poses, the first 90: the node says +x is the one
        assert len(said) == 1
        assert said[0].startswith("aa_user_inference: over the first 90 samples")
        assert "its +x axis" in said[0] and "set the node's forward_axis to +x" in said[0]
    assert bus.sent.get(topics.USER_ALPHA, 0) == 240


@pytest.mark.parametrize(("sd", "adapt"), [(0.5, False), (5.0, False), (5.0, True)])
def test_a_rig_whose_head_jitters_past_the_gaze_lead_is_logged_once(caplog, sd, adapt):
    """A head with 5° of white noise a sample (a camera's head-pose estimate, not a
    headset's): with the lead counted whole, after its first 180 samples the node says
    so once, naming the option, and the estimates go on; 0.5° (a headset), nothing; and
    nothing with the recommended preset's ``gaze_lead_adapt``, which follows the jitter."""
    from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply

    bus, _ = _graph(True, NodeOptions.from_params({"gaze_lead_adapt": adapt}))
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    rng = np.random.default_rng(0)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for s, _ in steps(300):
            yaw = quat_from_axis_angle((0.0, 0.0, 1.0), np.radians(sd) * rng.normal())
            pitch = quat_from_axis_angle((0.0, 1.0, 0.0), np.radians(sd) * rng.normal())
            hq = quat_multiply(quat_multiply(yaw, s.head.wxyz), pitch)
            head.pose((*s.head.position.tolist(), *hq.tolist()), s.t)
            proxy.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), s.t)
    said = [r.getMessage() for r in caplog.records if "jitters" in r.getMessage()]
    if sd < 1.0 or adapt:
        assert said == []
    else:
        assert len(said) == 1, said
        assert said[0].startswith("aa_user_inference: over the first 180 samples the head's")
        assert "the inference option gaze_lead_adapt=true" in said[0]
    assert bus.sent.get(topics.USER_ALPHA, 0) == 300


@pytest.mark.parametrize("wander", [False, True])
def test_a_rig_whose_tracker_smooths_a_noisy_head_is_logged_once(caplog, wander):
    """5° of head noise through a low-pass of 0.1 s, with the recommended preset but its
    lead following the one-sample jitter alone (which reads small): after 180 samples the
    node says once that the head wanders over 45 ms, from the stamps, and names the
    option that follows it; the estimates go on. With the preset as it is
    (``gaze_lead_wander``), nothing."""
    from ..conftest import smoothed_heads

    bus, _ = _graph(True, NodeOptions.from_params({} if wander else {"gaze_lead_wander": False}))
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    samples = [s for s, _ in steps(300)]
    t = np.array([s.t for s in samples])
    hq = smoothed_heads(np.array([s.head.wxyz for s in samples]), t, 5.0)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for s, q in zip(samples, hq, strict=True):
            head.pose((*s.head.position.tolist(), *q.tolist()), s.t)
            proxy.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), s.t)
    said = [r.getMessage() for r in caplog.records if "wanders" in r.getMessage()]
    if wander:
        assert said == []
    else:
        assert len(said) == 1, said
        assert said[0].startswith("aa_user_inference: over the first 180 samples the head's")
        assert "Give the node the inference option gaze_lead_wander=true" in said[0]
    assert bus.sent.get(topics.USER_ALPHA, 0) == 300


def test_the_axis_watch_names_the_axis_a_stream_looks_along():
    from adaptive_autonomy.quaternion import parse_axis, quat_from_axis_angle, quat_multiply
    from adaptive_autonomy.samples_io import AxisWatch

    turn = quat_from_axis_angle((0.0, 1.0, 0.0), -np.pi / 2)
    for axis, converted, named in (("+x", False, None), ("+x", True, "-z"), ("-z", True, None)):
        watch = AxisWatch(parse_axis(axis), n=90)
        said = []
        for s, _ in steps(100):
            hq = quat_multiply(s.head.wxyz, turn) if converted else s.head.wxyz
            said.append(watch.add((*s.head.position, *hq), (*s.proxy.position, *s.proxy.wxyz)))
        assert said[:89] == [None] * 89 and said[90:] == [None] * 10 and watch.done
        assert (said[89] is None) == (named is None)
        if named is not None:
            assert f"its {named} axis" in said[89]


@pytest.mark.parametrize("sync", ["auto", "exact", None])
def test_a_rig_that_stamps_head_and_proxy_apart_is_told_and_auto_pairs_it_anyway(caplog, sync):
    """A rig no one here wrote may stamp its head and proxy each with its own clock
    reading: with equal stamps required nothing would ever be inferred, without a word.
    Sync auto (the default) says so after ten of each and pairs each proxy with the
    latest head from then on; exact says so and goes on waiting; equal stamps, no word."""
    from adaptive_autonomy.graph.options import UNPAIRED_LIMIT
    from adaptive_autonomy.stages import UserStage

    options = NodeOptions() if sync is None else NodeOptions(sync=sync)
    bus, nodes = _graph(True, options)
    user = nodes[0]
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    got: list[float] = []
    bus.subscribe(topics.USER_ALPHA, lambda _, v: got.append(v))
    apart = 0.0 if sync is None else 0.003  # the proxy read 3 ms after the head
    run = steps(200)
    stage = UserStage(options.inference)  # what the node should give, pairing as latest
    expected = []
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for k, (s, _) in enumerate(run):
            h = (*s.head.position.tolist(), *s.head.wxyz.tolist())
            p = (*s.proxy.position.tolist(), *s.proxy.wxyz.tolist())
            head.pose(h, s.t)
            proxy.pose(p, s.t + apart)
            if k + 1 >= UNPAIRED_LIMIT:
                est = stage.step(s.t + apart, h, p)
                expected.append(est.alpha)
    said = [r.getMessage() for r in caplog.records if "stamps them apart" in r.getMessage()]
    alphas = bus.sent.get(topics.USER_ALPHA, 0)
    if sync is None:
        assert said == [] and user.pairing == "equal" and alphas == len(run)
        return
    assert len(said) == 1, said
    assert said[0].startswith(
        f"aa_user_inference: {UNPAIRED_LIMIT} head and {UNPAIRED_LIMIT} proxy messages"
        " without one pair of equal stamps"
    )
    if sync == "exact":
        assert "nothing is inferred" in said[0] and alphas == 0
        return
    assert "pairing each proxy with the latest head from now on" in said[0]
    assert user.pairing == "latest"
    # From the proxy that completed the second on, one estimate each, as the stage gives
    # them for that head and proxy (its window starts there).
    assert alphas == len(run) - UNPAIRED_LIMIT + 1
    assert got == pytest.approx(expected, abs=1e-12)


def test_a_rig_whose_stamps_stick_is_told_once(caplog):
    """Every sample stamped 5 s (a stamp that never moves): the first is inferred and the
    rest are duplicates, dropped as the method says; after a second of them the node
    says why nothing comes, once."""
    from adaptive_autonomy.graph.options import BAD_STAMP_STREAK

    bus, nodes = _graph(True)
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for s, _ in steps(3 * BAD_STAMP_STREAK):
            head.pose((*s.head.position.tolist(), *s.head.wxyz.tolist()), 5.0)
            proxy.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), 5.0)
    said = [r.getMessage() for r in caplog.records if "dropped for their stamps" in r.getMessage()]
    assert said == [
        f"aa_user_inference: {BAD_STAMP_STREAK} samples in a row dropped for their stamps (the"
        " last 5.000000, the newest taken 5.000000): a stamp must increase from one sample"
        " to the next; does the rig fill in header.stamp?"
    ]
    assert bus.sent.get(topics.USER_ALPHA, 0) == 1 and nodes[0].dropped == 3 * BAD_STAMP_STREAK - 1


def test_a_rig_that_leaves_its_stamps_unset_is_answered_on_their_arrival(caplog):
    """Every pose stamped 0 (a header left as it was made, as a hastily written client
    sends it): the first pair is taken at 0 (a clock may start there), and once another
    comes each is taken at its arrival on the bus's clock, counted from the first, said
    once; every pair is answered with the numbers of the same poses stamped so, and none
    is dropped. A stream whose first stamp is 0 and whose next ones are not is not
    touched (the test above, and every test whose session starts at t = 0)."""
    bus, nodes = _graph(True)
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    got: list[tuple[float | None, float]] = []
    bus.subscribe(topics.USER_ALPHA, lambda st, v: got.append((st, v)))
    run = steps(200)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for s, _ in run:
            bus.clock = 1000.0 + s.t  # the bus's clock as each pair arrives
            head.pose((*s.head.position.tolist(), *s.head.wxyz.tolist()), 0.0)
            proxy.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), 0.0)
    said = [r.getMessage() for r in caplog.records]
    assert [m for m in said if "header.stamp 0" in m] == [
        "aa_user_inference: head and proxy poses keep coming with header.stamp 0 (unset):"
        " each pair is taken at its arrival on this node's clock, from the first one on (the"
        " rig should fill in header.stamp; a stamp at the poses' capture is better than"
        " their arrival)"
    ]
    assert not [m for m in said if "dropped for their stamps" in m]
    assert bus.sent.get(topics.USER_ALPHA, 0) == len(run) and nodes[0].dropped == 0
    # The same as the poses stamped with those times (the session's own) by the rig.
    ref, _ = _graph(True)
    want: list[tuple[float | None, float]] = []
    ref.subscribe(topics.USER_ALPHA, lambda st, v: want.append((st, v)))
    rh, rp = ref.publisher(topics.HEAD), ref.publisher(topics.PROXY)
    for s, _ in run:
        rh.pose((*s.head.position.tolist(), *s.head.wxyz.tolist()), (1000.0 + s.t) - 1000.0)
        rp.pose((*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), (1000.0 + s.t) - 1000.0)
    assert got == want and len(got) == len(run)
    assert len({st for st, _ in got}) == len(run)  # each answer at its own arrival


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=2 * 120, max_size=2 * 120))
def test_equal_stamps_in_any_arrival_order_never_look_apart(shifts: list[int]) -> None:
    """A rig of equal stamps whose messages the middleware delivers out of order (each
    held back by up to three places, a proxy before its head too): sync auto pairs them
    by their stamps and never takes the rig to stamp apart."""
    bus, nodes = _graph(True)
    head, proxy = bus.publisher(topics.HEAD), bus.publisher(topics.PROXY)
    messages = []
    for s, _ in steps(120):
        messages.append((head, (*s.head.position.tolist(), *s.head.wxyz.tolist()), s.t))
        messages.append((proxy, (*s.proxy.position.tolist(), *s.proxy.wxyz.tolist()), s.t))
    order = sorted(range(len(messages)), key=lambda i: i + shifts[i])
    for i in order:
        pub, values, t = messages[i]
        pub.pose(values, t)
    assert nodes[0].pairing == "equal"
    # A pair completed after a later one is late, and dropped as the method says: with
    # every fourth message held back three places, every other pair (the worst found).
    assert 120 >= bus.sent.get(topics.USER_ALPHA, 0) >= 120 // 2


def test_a_mode_message_of_no_mode_is_ignored_and_said_once(caplog):
    bus, nodes = _graph(True)
    mode = bus.publisher(topics.MODE)
    with caplog.at_level("WARNING", logger="adaptive_autonomy.graph"):
        for text in ("auto", "auto", "S"):
            mode.text(text)
    said = [r.getMessage() for r in caplog.records if "/aa_shared/mode" in r.getMessage()]
    assert len(said) == len(nodes)  # each node once, for the first "auto"
    assert all("unknown mode 'auto'" in m and "ignored, the episode goes on" in m for m in said)
    assert all(n.episodes == 1 and n.dropped == 2 for n in nodes)
