"""Fixtures of the integration tests: a real roscore."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from typing import Any

import pytest

from ..conftest import require_or_skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    from adaptive_autonomy.transport import ros1

    require_or_skip(shutil.which("roscore") is not None, "roscore is not installed (apt ros-core)")
    doc = ros1.doctor(fix=True)
    require_or_skip(doc.importable, f"rospy is not importable: {doc}")
    port = _free_port()
    home = tmp_path_factory.mktemp("roshome")
    env = dict(
        os.environ,
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(home),
        ROS_LOG_DIR=str(home / "log"),
    )
    core = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 40
    while time.time() < deadline:
        probe = subprocess.run(["rostopic", "list"], env=env, capture_output=True, timeout=20)
        if probe.returncode == 0:
            break
        time.sleep(0.5)
    else:
        os.killpg(core.pid, signal.SIGKILL)
        pytest.fail("roscore did not come up")
    procs: list[subprocess.Popen] = []
    handles = []

    def start(*args: str, log: str = "node.log") -> subprocess.Popen:
        fh = (home / log).open("w")
        handles.append(fh)
        p = subprocess.Popen(
            list(args), env=env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True
        )
        procs.append(p)
        return p

    def stop_nodes() -> None:
        """End the nodes earlier tests started (roscore stays)."""
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

    start.stop_nodes = stop_nodes  # type: ignore[attr-defined]
    yield env, start, home
    stop_nodes()
    for fh in handles:
        fh.close()
    os.killpg(core.pid, signal.SIGINT)
    try:
        core.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(core.pid, signal.SIGKILL)


def _wait_topic(env, name, timeout=20.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        out = subprocess.run(["rostopic", "list"], env=env, capture_output=True, text=True)
        if name in out.stdout.split():
            return
        time.sleep(0.3)
    pytest.fail(f"{name} did not appear")


@pytest.fixture(scope="module")
def chromium() -> Any:
    """A headless chromium for a module's browser tests."""
    from .browser import browser, require_browser

    require_browser()
    with browser() as b:
        yield b
