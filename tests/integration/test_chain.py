"""The heart of one pipeline everywhere: the same recorded session, through the
in-process Pipeline and through the node chain aa_user_inference -> aa_auto_inference ->
aa_shared, gives the same user alpha, rubber target, shared target and speed for every
sample, in modes D, I and S: over Zenoh on loopback and over ROS 1 on a real roscore."""

from __future__ import annotations

import importlib.util
import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ..conftest import require_or_skip
from .conftest import _wait_topic

AA = str(Path(sys.executable).with_name("aa"))
MODES = ("D", "I", "S")
CHAIN = ("aa_user_inference", "aa_auto_inference", "aa_shared")
#: Scales that make alpha move on this session (the thesis's 1 m keep it near 1).
PARAMS = {"distance_scale": 0.1, "sigma_scale": 0.1, "rays": True}


@pytest.fixture(scope="module")
def session_steps():
    """A distracted operator's reach in the MuJoCo cell with two cups, mode S, through
    the link's latency: every (sample, robot state) the pipeline saw."""
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed")
    from adaptive_autonomy.operators import DistractedOperator
    from adaptive_autonomy.sim import Cell, CellConfig
    from adaptive_autonomy.sim.scene import SceneConfig
    from adaptive_autonomy.trials.session import Session, SessionConfig

    steps = []
    cell = Cell(CellConfig(scene=SceneConfig(cups=2)))
    cfg = SessionConfig(mode="S", seconds=4.0, stop_on_success=False)
    Session(cell, DistractedOperator(), cfg, listeners=[lambda s, c, r: steps.append((s, r))]).run(
        7
    )
    cell.close()
    return steps


def _compare(graph, want) -> None:
    assert len(graph) == len(want) > 300
    for g, w in zip(graph, want, strict=True):
        assert g["t"] == w.t
        assert abs(g["user_alpha"] - w.user_alpha) <= 1e-9
        np.testing.assert_allclose(g["rubber"], w.rubber, atol=1e-9)
        np.testing.assert_allclose(g["target"], w.target, atol=1e-9)
        assert abs(g["speed"] - w.speed) <= 1e-9


def _want(steps):
    from adaptive_autonomy.graph import NodeOptions
    from adaptive_autonomy.graph.lockstep import in_process

    options = NodeOptions.from_params(PARAMS)
    want = {m: in_process(steps, m, options) for m in MODES}
    speeds = np.array([o.speed for o in want["S"]])
    assert speeds.min() == 0.0 and speeds.max() == 1.0  # the session makes S gate and go
    return want


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def test_the_zenoh_chain_gives_the_pipeline_numbers(session_steps, tmp_path):
    require_or_skip(importlib.util.find_spec("zenoh") is not None, "eclipse-zenoh is missing")
    from dataclasses import asdict

    from adaptive_autonomy.graph.lockstep import drive
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    ep = _endpoint()
    log = (tmp_path / "chain.log").open("w")
    flags = ["--distance-scale", "0.1", "--sigma-scale", "0.1", "--rays"]
    nodes = subprocess.Popen(
        [AA, "zenoh", "run", *CHAIN, "--listen", ep, *flags],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    bus = None
    try:
        time.sleep(3.0)
        bus = ZenohNode("chain_driver", connect=[ep])
        want = _want(session_steps)
        for mode in MODES:
            got = [asdict(o) for o in drive(bus, session_steps, mode, settle_s=1.0)]
            _compare(got, want[mode])
    finally:
        if bus is not None:
            bus.close()
        os.killpg(nodes.pid, signal.SIGTERM)
        nodes.wait(timeout=20)
        log.close()


def test_the_ros1_chain_gives_the_pipeline_numbers(ros, session_steps, tmp_path):
    env, start, _ = ros
    params = [f"_{k}:={'true' if v is True else v}" for k, v in PARAMS.items()]
    for name in CHAIN:
        start(AA, "ros1", "run", name, *params, log=f"chain_{name}.log")
    for topic in ("/aa_shared/confidence", "/aa_auto_inference/auto_alpha"):
        _wait_topic(env, topic, timeout=60)
    steps = tmp_path / "steps.pkl"
    steps.write_bytes(pickle.dumps(session_steps))
    out = tmp_path / "out.json"
    driver = Path(__file__).with_name("chain_driver.py")
    run = subprocess.run(
        [sys.executable, str(driver), str(steps), str(out), *MODES],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    got = json.loads(out.read_text())
    want = _want(session_steps)
    for mode in MODES:
        _compare(got[mode], want[mode])
    start.stop_nodes()
