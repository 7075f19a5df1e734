"""Zenoh across hosts: three network namespaces made here (veth pairs), the operator in
one, the inference in another, the simulated cell in a third; the arm reaches."""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ..conftest import require_or_skip

AA = str(Path(sys.executable).with_name("aa"))


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def hosts():
    require_or_skip(
        importlib.util.find_spec("zenoh") is not None, "eclipse-zenoh is not installed ([zenoh])"
    )
    require_or_skip(
        shutil.which("ip") is not None and os.geteuid() == 0, "needs iproute2 and root for ip netns"
    )
    tag = f"{os.getpid() % 10000}"
    names = {k: f"aa{k}{tag}" for k in "abc"}
    try:
        for ns in names.values():
            _ip("netns", "add", ns)
            _ip("netns", "exec", ns, "ip", "link", "set", "lo", "up")
        # a <-> b on 10.231.1.0/24, b <-> c on 10.231.2.0/24: c cannot reach a directly.
        for left, right, net in (("a", "b", 1), ("c", "b", 2)):
            la, rb = f"v{left}{tag}", f"v{right}{net}{tag}"
            _ip("link", "add", la, "type", "veth", "peer", "name", rb)
            _ip("link", "set", la, "netns", names[left])
            _ip("link", "set", rb, "netns", names[right])
            for ns, dev, host in ((names[left], la, 1), (names[right], rb, 2)):
                _ip("netns", "exec", ns, "ip", "addr", "add", f"10.231.{net}.{host}/24", "dev", dev)
                _ip("netns", "exec", ns, "ip", "link", "set", dev, "up")
    except subprocess.CalledProcessError as exc:
        for ns in names.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        require_or_skip(False, f"cannot make network namespaces here: {exc.stderr!r}")
    yield names
    for ns in names.values():
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_parts_on_three_hosts_move_the_arm(hosts, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    procs = []

    def run(ns: str, *args: str, log: str) -> subprocess.Popen:
        fh = (tmp_path / log).open("w")
        p = subprocess.Popen(
            ["ip", "netns", "exec", ns, AA, "zenoh", "run", *args],
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        procs.append((p, fh))
        return p

    try:
        run(
            hosts["b"],
            "aa_user_inference",
            "aa_shared",
            "--mode",
            "router",
            "--listen",
            "tcp/10.231.1.2:7447",
            "--listen",
            "tcp/10.231.2.2:7447",
            log="b.log",
        )
        time.sleep(2.0)
        run(
            hosts["c"],
            "sim_ros_interface",
            "--mode",
            "client",
            "--connect",
            "tcp/10.231.2.2:7447",
            log="c.log",
        )
        time.sleep(2.0)
        run(
            hosts["a"],
            "vr_rig",
            "--mode",
            "client",
            "--connect",
            "tcp/10.231.1.2:7447",
            log="a.log",
        )
        dist = None
        deadline = time.time() + 60
        while time.time() < deadline:
            time.sleep(1.0)
            lines = [
                ln.split()
                for ln in (tmp_path / "c.log").read_text().splitlines()
                if ln.startswith("gripper")
            ]
            if lines:  # "gripper x y z cup x y z": vr_rig reaches the cup the cell publishes
                v = [float(x) for x in lines[-1][1:4] + lines[-1][5:8]]
                dist = float(np.linalg.norm(np.subtract(v[:3], v[3:])))
                if dist < 0.05:
                    break
        logs = {k: (tmp_path / f"{k}.log").read_text()[-2000:] for k in "abc"}
        assert dist is not None and dist < 0.05, f"arm {dist} m from the goal; logs: {logs}"
    finally:
        for p, _ in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p, fh in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            fh.close()


def test_namespaces_are_cleaned_up(hosts):
    names = set(hosts.values())
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert names <= {line.split()[0] for line in out.splitlines() if line}
    # (the fixture deletes them; the next check runs after its teardown)


def test_no_namespace_left_behind():
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not [ln for ln in out.splitlines() if ln.startswith(("aaa", "aab", "aac"))]
