"""Headset mode: the console's ``/xr`` page and its one websocket (docs/console.md,
"Headset mode").

The page (``xr_static/``: a three.js WebXR page, three.js vendored, so it works offline)
sends one binary frame per XR frame: the viewer pose (the head), the right controller's
target-ray pose (the proxy), its buttons and the frame's time, as 24 little-endian
float64 (:data:`FRAME_FORMAT`). The console takes them as it takes the desktop page's
camera and gizmo: checked, converted once (:func:`~adaptive_autonomy.frames.from_threejs`,
then the :class:`Placement`), and sampled by the console's loop at its sample rate (90 Hz:
the headset's 72-120 Hz frames resampled by holding the newest). The page gets the cell
(the MuJoCo geoms once, the body poses, the markers, alpha, the experiment's state) as
JSON at the stream rate.

The server here listens on an ephemeral loopback port only; the console's gate routes
``/xr`` to it after its token and Origin checks, with TLS when asked.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import struct
import time
from dataclasses import dataclass
from http import HTTPStatus
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import numpy.typing as npt

from ..frames import THREEJS_TO_OURS, from_threejs
from ..geometry import Pose
from ..operators.models import HEAD_POSITION
from ..quaternion import quat_multiply
from .loops import serve_in_thread

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger("adaptive_autonomy.console")

#: One XR frame from the page: version, seq, frame time [ms since the epoch, page clock],
#: flags (1: head tracked, 2: controller tracked), head position (3) and quaternion xyzw
#: (4), controller position (3) and quaternion xyzw (4), trigger, squeeze, A, B (0-1),
#: send time [ms, page clock], thumbstick y.
FRAME_VALUES = 24
FRAME_FORMAT = f"<{FRAME_VALUES}d"
FRAME_BYTES = struct.calcsize(FRAME_FORMAT)
VERSION = 1.0
HEAD_TRACKED, CONTROLLER_TRACKED = 1, 2
#: A button counts as pressed above this value.
PRESSED = 0.5
#: The files of the page (served under /xr/static/).
STATIC = {
    "three.module.min.js": "text/javascript",
    "xr.js": "text/javascript",
    "LICENSE-three.txt": "text/plain",
}
#: Where the table's work is, which the operator faces after a recenter (world, [m]).
WORK_POINT = (0.6, 0.0)
#: The world's floor (the cell's floor plane), [m].
FLOOR_Z = -0.75


@dataclass(frozen=True)
class XrFrame:
    """One decoded XR frame (poses in the page's own three.js / WebXR room frame)."""

    seq: int
    frame_ms: float
    sent_ms: float
    head: tuple[FloatArray, FloatArray] | None  # position, quaternion xyzw
    controller: tuple[FloatArray, FloatArray] | None
    trigger: float
    squeeze: float
    a: float
    b: float
    stick_y: float


def _pose(v: FloatArray, what: str) -> tuple[FloatArray, FloatArray] | str:
    p, q = v[:3].copy(), v[3:7].copy()
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        return f"{what} pose is not finite"
    if not np.any(p) or not np.any(q):  # tracking dropouts report exact zeros
        return f"{what} pose is all zeros (tracking lost)"
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-3:
        return f"{what} orientation is not a rotation (|q| = {n:.3g})"
    return p, q / n


def decode_frame(data: Any) -> XrFrame | str:
    """An :class:`XrFrame` from the page's bytes, or why they are not one. A pose that is
    not finite, all zeros or not a rotation is reported as missing (``head`` or
    ``controller`` None) with its reason in ``XrFrame``-less text only when the whole
    frame is malformed."""
    if not isinstance(data, (bytes, bytearray, memoryview)) or len(data) != FRAME_BYTES:
        return f"an XR frame has {FRAME_BYTES} bytes"
    v = np.array(struct.unpack(FRAME_FORMAT, bytes(data)), dtype=np.float64)
    if v[0] != VERSION:
        return f"unknown XR frame version {v[0]!r}"
    if not (np.isfinite(v[1]) and np.isfinite(v[2]) and np.isfinite(v[3])):
        return "an XR frame's sequence, time and flags must be finite"
    flags = int(v[3]) if 0 <= v[3] < 256 else 0
    head = _pose(v[4:11], "head") if flags & HEAD_TRACKED else None
    ctrl = _pose(v[11:18], "controller") if flags & CONTROLLER_TRACKED else None
    buttons = [float(np.clip(x, 0.0, 1.0)) if np.isfinite(x) else 0.0 for x in v[18:22]]
    stick = float(np.clip(v[23], -1.0, 1.0)) if np.isfinite(v[23]) else 0.0
    return XrFrame(
        seq=int(v[1]),
        frame_ms=float(v[2]),
        sent_ms=float(v[22]) if np.isfinite(v[22]) else math.nan,
        head=head if not isinstance(head, str) else None,
        controller=ctrl if not isinstance(ctrl, str) else None,
        trigger=buttons[0],
        squeeze=buttons[1],
        a=buttons[2],
        b=buttons[3],
        stick_y=stick,
    )


def rejected(data: Any) -> list[str]:
    """Why the poses of a frame that :func:`decode_frame` took were dropped (empty when
    both were fine or absent)."""
    if not isinstance(data, (bytes, bytearray, memoryview)) or len(data) != FRAME_BYTES:
        return []
    v = np.array(struct.unpack(FRAME_FORMAT, bytes(data)), dtype=np.float64)
    flags = int(v[3]) if np.isfinite(v[3]) and 0 <= v[3] < 256 else 0
    out = []
    for bit, sl, what in ((HEAD_TRACKED, v[4:11], "head"), (CONTROLLER_TRACKED, v[11:18],
                                                            "controller")):  # fmt: skip
        if flags & bit and isinstance(r := _pose(sl, what), str):
            out.append(r)
    return out


def _rz(yaw: float) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Placement:
    """Where the room is in the robot's world: a point of the room (WebXR ``local-floor``,
    in our axes: ``from_threejs``) maps to ``Rz(yaw) @ p + offset`` in the world.

    The default puts the room's origin (where the headset started, on the floor) at the
    operator's place beside the table (the simulated operators' ``HEAD_POSITION``, on
    the cell's floor), facing the work. :meth:`recentered` does the same for where the
    operator stands now; :meth:`raised` moves the world up or down (the table at a
    comfortable height).
    """

    yaw: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def default(cls) -> Placement:
        place = np.asarray(HEAD_POSITION[:2])
        face = np.asarray(WORK_POINT) - place
        return cls(float(math.atan2(face[1], face[0])), (float(place[0]), float(place[1]),
                                                         FLOOR_Z))  # fmt: skip

    def to_world(self, pose: Pose) -> Pose:
        """A room pose (our axes) in the world."""
        r = _rz(self.yaw)
        half = 0.5 * self.yaw
        qz = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
        return Pose(r @ pose.position + np.asarray(self.offset), quat_multiply(qz, pose.wxyz))

    def from_page(self, position: FloatArray, xyzw: FloatArray) -> Pose:
        """A pose as the page sends it (three.js room frame) in the world: the documented
        conversion, ``to_world(from_threejs(position, xyzw))``."""
        return self.to_world(from_threejs(position, xyzw))

    def to_page(self, pose: Pose) -> tuple[FloatArray, FloatArray]:
        """A world pose as the page would send it (three.js room frame: position and
        quaternion xyzw): the inverse of :meth:`from_page`."""
        from scipy.spatial.transform import Rotation

        from ..quaternion import quat_to_matrix

        r = _rz(self.yaw).T
        p = r @ (pose.position - np.asarray(self.offset))
        m = THREEJS_TO_OURS.T @ (r @ quat_to_matrix(pose.wxyz)) @ THREEJS_TO_OURS
        return THREEJS_TO_OURS.T @ p, Rotation.from_matrix(m).as_quat()

    def recentered(self, head: Pose) -> Placement:
        """The placement that puts ``head`` (a room pose, our axes) at the operator's
        place, facing the work; the height stays."""
        f = head.forward()
        head_yaw = math.atan2(float(f[1]), float(f[0]))
        place = np.asarray(HEAD_POSITION[:2])
        face = np.asarray(WORK_POINT) - place
        yaw = math.atan2(face[1], face[0]) - head_yaw
        xy = place - (_rz(yaw) @ head.position)[:2]
        return Placement(float(yaw), (float(xy[0]), float(xy[1]), self.offset[2]))

    def raised(self, dz: float) -> Placement:
        """The world ``dz`` metres lower in the room (the table comes up by ``dz``)."""
        x, y, z = self.offset
        return Placement(self.yaw, (x, y, z - dz))

    def page_matrix(self) -> list[float]:
        """The world (our axes) to the page's room frame (three.js axes), as a column-
        major 4x4 (three.js ``Matrix4.fromArray``)."""
        a = THREEJS_TO_OURS.T @ _rz(self.yaw).T
        m = np.eye(4)
        m[:3, :3] = a
        m[:3, 3] = -a @ np.asarray(self.offset)
        return [float(x) for x in m.T.reshape(-1)]

    def record(self) -> dict[str, Any]:
        """The placement as recorded with a session."""
        return {"yaw_rad": self.yaw, "offset_m": list(self.offset)}


def _page(name: str) -> bytes:
    return (resources.files("adaptive_autonomy.console") / "xr_static" / name).read_bytes()


class XrServer:
    """The /xr page and its websocket, on an ephemeral loopback port (the gate in front).

    Args:
        console: The console whose input it feeds (its ``xr_*`` methods).
        stream_hz: Rate of the state sent to each page, [Hz].
    """

    def __init__(self, console: Any, stream_hz: float = 30.0):
        self.console = console
        self.period = 1.0 / stream_hz
        self.connections = 0
        self.port: int = 0
        self._live: set[Any] = set()
        self._loop = asyncio.new_event_loop()

        async def start() -> Any:
            from websockets.asyncio.server import serve

            return await serve(self._session, "127.0.0.1", 0, process_request=self._http,
                               max_size=2**16, ping_interval=5, ping_timeout=10)  # fmt: skip

        self._server, self._thread = serve_in_thread(self._loop, start, "aa-console-xr")
        self.port = int(next(iter(self._server.sockets)).getsockname()[1])

    # -- HTTP: the page and its files --------------------------------------------------

    def _http(self, connection: Any, request: Any) -> Any:
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path = urlsplit(request.path).path
        if path == "/xr/ws":
            return None  # the websocket
        if path in ("/xr", "/xr/"):
            body, kind = _page("index.html"), "text/html; charset=utf-8"
        elif path.startswith("/xr/static/") and path[len("/xr/static/") :] in STATIC:
            name = path[len("/xr/static/") :]
            body, kind = _page(name), STATIC[name] + "; charset=utf-8"
        else:
            body, kind = b"404: no such page\n", "text/plain"
            return Response(404, "Not Found", Headers([("Content-Type", kind),
                            ("Content-Length", str(len(body)))]), body)  # fmt: skip
        headers = Headers(
            [
                ("Content-Type", kind),
                ("Content-Length", str(len(body))),
                ("Cache-Control", "no-cache"),
                ("Connection", "close"),
            ]
        )
        return Response(int(HTTPStatus.OK), "OK", headers, body)

    # -- the websocket -----------------------------------------------------------------

    async def _session(self, ws: Any) -> None:
        console = self.console
        self.connections += 1
        self._live.add(ws)
        xr_id: int | None = None
        sender: asyncio.Task[None] | None = None
        try:
            async for message in ws:
                if isinstance(message, bytes):
                    if xr_id is None:  # a client that sends frames without a hello
                        xr_id = console.xr_connect("")
                        sender = asyncio.create_task(self._send_state(ws, xr_id))
                    console.on_xr_frame(xr_id, message)
                    continue
                try:
                    msg = json.loads(message)
                except ValueError:
                    continue
                if not isinstance(msg, dict):
                    continue
                kind = msg.get("type")
                if kind == "hello" and xr_id is None:
                    session = str(msg.get("session", ""))[:64]
                    xr_id = console.xr_connect(session)
                    await ws.send(json.dumps(console.xr_hello(xr_id)))
                    sender = asyncio.create_task(self._send_state(ws, xr_id))
                elif kind == "ping":
                    await ws.send(json.dumps({"type": "pong", "id": msg.get("id"),
                                              "t": msg.get("t")}))  # fmt: skip
                elif xr_id is not None:
                    reply = console.on_xr_message(xr_id, msg)
                    if reply is not None:
                        await ws.send(json.dumps(reply))
        except Exception as exc:  # a dropped link: the page reconnects
            if not _closed(exc):
                log.warning("console: xr link: %s", exc)
        finally:
            self._live.discard(ws)
            if sender is not None:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await sender
            if xr_id is not None:
                console.xr_disconnect(xr_id)

    async def _send_state(self, ws: Any, xr_id: int) -> None:
        next_at = time.monotonic()
        while True:
            state = self.console.xr_state(xr_id)
            await ws.send(json.dumps(state, allow_nan=False, separators=(",", ":")))
            next_at += self.period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))

    def drop(self) -> None:
        """Cut every page's connection as a network would: no close frame (the pages
        reconnect; for tests and drills)."""

        def cut() -> None:
            for ws in list(self._live):
                ws.transport.abort()

        self._loop.call_soon_threadsafe(cut)

    def stop(self) -> None:
        """Close the server and its thread."""

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self._server.wait_closed(), timeout=3)
            for ws in list(self._live):  # any the close did not reach
                ws.transport.abort()
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

        if self._loop.is_running():
            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(shutdown(), self._loop).result(timeout=5)
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)


def _closed(exc: BaseException) -> bool:
    from websockets.exceptions import ConnectionClosed

    return isinstance(exc, (ConnectionClosed, ConnectionError, asyncio.CancelledError))
