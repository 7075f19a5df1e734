"""The headset link's pieces without a browser: the frame format, the placement, the
page's files, the gate's routing, and the console's handling of frames (real console,
real cell; the page's websocket is in the integration tests)."""

from __future__ import annotations

import math
import struct
import urllib.error
import urllib.request

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from adaptive_autonomy.console.gate import is_xr_path
from adaptive_autonomy.console.xr import (
    FRAME_BYTES,
    FRAME_FORMAT,
    FRAME_VALUES,
    Placement,
    decode_frame,
    rejected,
)
from adaptive_autonomy.frames import from_threejs
from adaptive_autonomy.geometry import Pose


def frame(head=(0.1, 1.6, -0.2, 0.0, 0.0, 0.0, 1.0), ctrl=None, buttons=(0, 0, 0, 0), flags=None):
    v = [0.0] * FRAME_VALUES
    v[0], v[1], v[2] = 1.0, 7.0, 1.7e12
    f = (1 if head is not None else 0) | (2 if ctrl is not None else 0)
    v[3] = float(f if flags is None else flags)
    if head is not None:
        v[4:11] = head
    if ctrl is not None:
        v[11:18] = ctrl
    v[18:22] = buttons
    v[22] = 1.7e12 + 1.0
    return struct.pack(FRAME_FORMAT, *v)


def test_a_frame_decodes_to_its_poses_and_buttons() -> None:
    q = Rotation.from_euler("y", 30, degrees=True).as_quat()
    f = decode_frame(frame(ctrl=(0.2, 1.1, -0.4, *q), buttons=(1.0, 0.2, 0.0, 0.9)))
    assert not isinstance(f, str)
    assert f.seq == 7 and f.frame_ms == 1.7e12
    assert np.allclose(f.head[0], [0.1, 1.6, -0.2]) and np.allclose(f.controller[1], q)
    assert (f.trigger, f.squeeze, f.a, f.b) == (1.0, 0.2, 0.0, 0.9)
    assert len(frame()) == FRAME_BYTES == 192


@pytest.mark.parametrize(
    "bad",
    [
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # all zeros: a tracking dropout
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),  # the exact origin
        (0.1, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0),  # no rotation
        (math.nan, 1.6, 0.0, 0.0, 0.0, 0.0, 1.0),
        (0.1, math.inf, 0.0, 0.0, 0.0, 0.0, 1.0),
        (0.1, 1.6, 0.0, 0.0, 0.0, 0.5, 0.5),  # |q| far from 1
    ],
)
def test_zero_non_finite_and_non_rotation_poses_are_dropped(bad) -> None:
    f = decode_frame(frame(head=bad, ctrl=bad))
    assert not isinstance(f, str)
    assert f.head is None and f.controller is None
    assert len(rejected(frame(head=bad, ctrl=bad))) == 2


@pytest.mark.parametrize("data", [b"", b"x" * 191, b"x" * 193, "text", None, 5])
def test_malformed_frames_are_refused_with_a_reason(data) -> None:
    assert isinstance(decode_frame(data), str)


def test_an_unknown_version_is_refused_and_wild_buttons_are_clamped() -> None:
    v = list(struct.unpack(FRAME_FORMAT, frame()))
    v[0] = 2.0
    assert "version" in decode_frame(struct.pack(FRAME_FORMAT, *v))
    v[0], v[18], v[19] = 1.0, math.nan, 1e9
    f = decode_frame(struct.pack(FRAME_FORMAT, *v))
    assert f.trigger == 0.0 and f.squeeze == 1.0


def _random_pose(rng: np.random.Generator) -> Pose:
    q = rng.normal(size=4)
    return Pose(rng.uniform(-1, 1, 3), q / np.linalg.norm(q))


def test_the_placement_round_trips_and_matches_the_pages_matrix() -> None:
    rng = np.random.default_rng(1)
    for placement in (Placement.default(), Placement(1.2, (0.3, -0.4, -0.8))):
        m = np.asarray(placement.page_matrix()).reshape(4, 4).T  # column-major
        for _ in range(20):
            world = _random_pose(rng)
            p, q = placement.to_page(world)
            back = placement.from_page(p, q)
            assert np.allclose(back.position, world.position, atol=1e-12)
            assert (
                min(np.abs(back.wxyz - world.wxyz).max(), np.abs(back.wxyz + world.wxyz).max())
                < 1e-12
            )
            # The page draws the world with page_matrix: the same point lands there.
            assert np.allclose(m @ np.append(world.position, 1.0), np.append(p, 1.0), atol=1e-12)


def test_the_default_placement_puts_the_room_origin_at_the_operators_place() -> None:
    from adaptive_autonomy.operators.models import HEAD_POSITION

    pl = Placement.default()
    standing = pl.from_page(np.array([0.0, 1.6, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert np.allclose(standing.position[:2], HEAD_POSITION[:2])
    assert math.isclose(standing.position[2], HEAD_POSITION[2], abs_tol=1e-9)  # 1.6 m eyes
    f = standing.forward()
    assert f[0] > 0.5 and f[1] > 0.3  # facing the work, across the table


def test_recentering_puts_the_head_where_the_operator_stands_facing_the_work() -> None:
    from adaptive_autonomy.operators.models import HEAD_POSITION

    pl = Placement.default()
    head_room = from_threejs([2.0, 1.7, 3.0], Rotation.from_euler("y", 70, degrees=True).as_quat())
    re = pl.recentered(head_room)
    w = re.to_world(head_room)
    assert np.allclose(w.position[:2], HEAD_POSITION[:2], atol=1e-12)
    assert re.offset[2] == pl.offset[2]  # the height stays
    want = np.arctan2(0.0 - HEAD_POSITION[1], 0.6 - HEAD_POSITION[0])
    f = w.forward()
    assert math.isclose(math.atan2(f[1], f[0]), want, abs_tol=1e-9)
    up = re.raised(0.05)
    assert math.isclose(up.to_world(head_room).position[2], w.position[2] - 0.05)


def test_the_gate_routes_xr_paths_only() -> None:
    paths = {"/xr": True, "/xr/ws": True, "/xr/static/xr.js": True, "/xr?token=a": True,
             "/": False, "/xray": False, "/a/xr": False}  # fmt: skip
    for path, xr in paths.items():
        assert is_xr_path(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n") is xr, path
    assert not is_xr_path("garbage")


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=10) as r:
        return bytes(r.read())


def test_the_console_serves_the_page_offline_and_takes_frames() -> None:
    pytest.importorskip("mujoco")
    pytest.importorskip("viser")
    from adaptive_autonomy.console import Console, ConsoleConfig

    with Console(ConsoleConfig(port=0, seed=2)) as console:
        base = f"http://127.0.0.1:{console.port}"
        page = _get(base + "/xr").decode()
        assert "/xr/static/xr.js" in page
        js = _get(base + "/xr/static/three.module.min.js")
        assert b"Three.js Authors" in js[:200]  # vendored, no CDN
        own = _get(base + "/xr/static/xr.js") + page.encode()
        assert b"http://" not in own and b"https://" not in own  # nothing from elsewhere
        for bad in ("/xr/static/../app.py", "/xr/static/nothing.js"):
            with pytest.raises(urllib.error.HTTPError) as e:
                _get(base + bad)
            assert e.value.code == 404
            e.value.close()
        xr_id = console.xr_connect("s1")
        assert console.controller_id == xr_id < 0
        assert console.xr_connect("s1") == xr_id  # a reconnect keeps the id
        head = (0.0, 1.6, 0.0, 0.0, 0.0, 0.0, 1.0)
        ctrl = (0.2, 1.0, -0.5, 0.0, 0.0, 0.0, 1.0)
        assert console.on_xr_frame(xr_id, frame(head=head, ctrl=ctrl, buttons=(1, 1, 0, 0)))
        want = console.placement.from_page(np.array(head[:3]), np.array(head[3:]))
        assert np.allclose(console.input.head.position, want.position)
        assert console.input.tracking and console.input.gripper_closed
        # No head (tracking lost): nothing fresh, the input's age grows.
        at = console.input.last_at
        assert not console.on_xr_frame(xr_id, frame(head=None, ctrl=ctrl))
        assert console.input.last_at == at
        # The B button recenters once per press, and the placement is recorded.
        n = len(console.placement_log)
        console.on_xr_frame(xr_id, frame(head=head, ctrl=ctrl, buttons=(0, 0, 0, 1)))
        console.on_xr_frame(xr_id, frame(head=head, ctrl=ctrl, buttons=(0, 0, 0, 1)))
        assert len(console.placement_log) == n + 1
        state = console.xr_state(xr_id)
        assert len(state["xpos"]) == 3 * len(console.xr_hello(xr_id)["bodies"])
        assert all(math.isfinite(x) for x in state["xpos"] + state["placement"])
        # The page's round trip reaches the desktop console's read-out.
        from adaptive_autonomy.console.views import headset_link

        assert "round trip …" in headset_link(console)
        console.on_xr_message(xr_id, {"type": "rtt", "ms": 12.4})
        assert "headset in control, link round trip 12 ms" in headset_link(console)
        console.on_xr_message(xr_id, {"type": "rtt", "ms": "fast"})  # ignored
        assert console.xr_clients[xr_id].rtt_ms == 12.4
        console.xr_disconnect(xr_id)
        assert console.controller_id != xr_id and not console.input.tracking
        assert headset_link(console) == ""


def test_a_client_of_its_own_speaks_the_documented_wire_format() -> None:
    """A client written from docs/console.md alone (no page, no hello): binary frames in,
    JSON state out."""
    pytest.importorskip("mujoco")
    pytest.importorskip("viser")
    import json
    import time

    from websockets.sync.client import connect

    from adaptive_autonomy.console import Console, ConsoleConfig

    with Console(ConsoleConfig(port=0, seed=2)) as console:
        head = (0.3, 1.55, -0.1, *Rotation.from_euler("y", 20, degrees=True).as_quat())
        with connect(f"ws://127.0.0.1:{console.port}/xr/ws") as ws:
            for _ in range(3):
                ws.send(frame(head=head))
            state = json.loads(ws.recv(timeout=10))
            assert state["type"] == "state" and state["control"] is True
            want = console.placement.from_page(np.array(head[:3]), np.array(head[3:]))
            end = time.monotonic() + 10
            while console.sample is None or not np.allclose(
                console.sample.head.position, want.position, atol=1e-9
            ):
                assert time.monotonic() < end, "the frame did not reach the pipeline"
                ws.send(frame(head=head))
                time.sleep(0.05)
            ws.send(json.dumps({"type": "ping", "id": 1, "t": 5.0}))
            while (msg := json.loads(ws.recv(timeout=10)))["type"] != "pong":
                pass
            assert msg == {"type": "pong", "id": 1, "t": 5.0}


def test_a_client_whose_frames_are_refused_is_told_why_in_its_state() -> None:
    """A client of its own that gets the format wrong (a short frame, a pose of zeros)
    hears why in the state it receives, not only in the console's log."""
    pytest.importorskip("mujoco")
    pytest.importorskip("viser")
    import json
    import time

    from websockets.sync.client import connect

    from adaptive_autonomy.console import Console, ConsoleConfig
    from adaptive_autonomy.console.xr import FRAME_BYTES

    with Console(ConsoleConfig(port=0, seed=2)) as console:
        with connect(f"ws://127.0.0.1:{console.port}/xr/ws") as ws:
            ws.send(frame()[: FRAME_BYTES - 8])  # 23 values, not 24

            def next_state() -> dict:
                while (msg := json.loads(ws.recv(timeout=10)))["type"] != "state":
                    pass
                return msg

            end = time.monotonic() + 10
            while "rejected" not in (state := next_state()):
                assert time.monotonic() < end, "no word of the refused frame"
            assert state["rejected"] == {"count": 1, "why": f"an XR frame has {FRAME_BYTES} bytes"}
            ws.send(frame(ctrl=(0.0,) * 7))  # a head, and a controller pose of zeros
            while (state := next_state())["rejected"]["count"] < 2:
                assert time.monotonic() < end, "no word of the refused pose"
            assert state["rejected"]["count"] == 2
            assert "controller" in state["rejected"]["why"], state["rejected"]
        # A client that sends good frames hears nothing of the kind.
        with connect(f"ws://127.0.0.1:{console.port}/xr/ws") as ws:
            ws.send(frame())
            while (msg := json.loads(ws.recv(timeout=10)))["type"] != "state":
                pass
            assert "rejected" not in msg
