"""The headset's input and state: mixed into :class:`~.app.Console` beside
:class:`~.inputs.ClientInput` (the desktop page's). The headset that connects last is the
one in control (the subject wears it; desktop pages watch); when it leaves, control goes
back to another headset or to a desktop page. Its frames are checked like the desktop
page's input, converted by the :class:`~.xr.Placement`, and stored for the loop."""

from __future__ import annotations

import json
import logging
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..frames import from_threejs
from ..geometry import Pose, closest_scalar
from ..sim.geoms import scene_geoms
from .config import check_pose
from .scene import RAY_LENGTH
from .xr import PRESSED, Placement, XrFrame, decode_frame, rejected

log = logging.getLogger("adaptive_autonomy.console")
#: The thumbstick past this raises or lowers the world by RAISE_STEP_M.
STICK = 0.7
RAISE_STEP_M = 0.05


@dataclass
class XrClient:
    """One headset page (kept across its reconnects by the page's session id)."""

    id: int
    session: str
    connected: bool = True
    rtt_ms: float | None = None
    frames: int = 0
    rejected: int = 0
    rejected_why: str = ""  # why the last refused frame or pose was refused
    head_room: Pose | None = None  # the latest head, in the room (our axes)
    b: bool = False
    stick: int = 0
    received: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=100_000))


def _r(x: Any) -> list[float]:
    return [round(float(v), 6) for v in np.asarray(x).reshape(-1)]


class XrInput:
    """The headset's handlers (the console's state is the :class:`~.app.Console`'s)."""

    lock: Any
    input: Any
    config: Any
    cell: Any
    experiment: Any
    controller_id: int | None
    sample: Any
    command: Any
    rollout: Any
    latency: Any
    _views: dict[int, Any]

    def post(self, fn: Any) -> None: ...

    def _init_xr(self) -> None:
        self.xr_clients: dict[int, XrClient] = {}
        self.placement = Placement.default()
        self.placement_log: list[dict[str, Any]] = []
        self.distractor_state: tuple[Any, Any] | None = None
        self._xr_sessions: dict[str, int] = {}
        model = self.cell.model
        self._xr_geoms = scene_geoms(model)
        self._xr_bodies = sorted({g["body"] for g in self._xr_geoms})
        self._set_placement(self.placement, "start")

    # -- placement ---------------------------------------------------------------------

    def placement_file(self) -> Path | None:
        """Where the placements are recorded: beside experiment mode's results, or
        beside the bag (``--record``)."""
        if self.config.experiment:
            return Path(self.config.results) / "placement.jsonl"
        if self.config.record is not None:
            return Path(str(self.config.record) + ".placement.jsonl")
        return None

    def _set_placement(self, placement: Placement, why: str) -> None:
        self.placement = placement
        entry = {"wall_time_s": time.time(), "why": why, **placement.record()}
        self.placement_log.append(entry)
        path = self.placement_file()
        if path is not None and why != "start":
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("a") as fh:
                fh.write(json.dumps(entry) + "\n")
        if why != "start":
            log.info("console: headset placement (%s): %s", why, placement.record())

    # -- connections -------------------------------------------------------------------

    def xr_connect(self, session: str) -> int:
        """A headset page said hello: its id (the same again after a reconnect); it
        takes control."""
        with self.lock:
            xr_id = self._xr_sessions.get(session) if session else None
            if xr_id is None:
                xr_id = -1 - len(self.xr_clients)
                self.xr_clients[xr_id] = XrClient(xr_id, session)
                if session:
                    self._xr_sessions[session] = xr_id
                if len(self.xr_clients) == 1:
                    self._set_placement(self.placement, "first headset")
            client = self.xr_clients[xr_id]
            client.connected = True
            previous = self.controller_id
            if previous != xr_id:
                self.controller_id = xr_id
                self.input.tracking = False
                self.input.head = None
                view = self._views.get(previous) if previous is not None else None
                if view is not None:
                    self.post(lambda: view.watch("a headset controls the arm"))
            log.info("console: a headset connected (%s)", xr_id)
            return xr_id

    def xr_disconnect(self, xr_id: int) -> None:
        """A headset page's websocket closed (it may reconnect)."""
        with self.lock:
            client = self.xr_clients.get(xr_id)
            if client is not None:
                client.connected = False
            if self.controller_id != xr_id:
                return
            self.controller_id = None
            self.input.tracking = False
            self.input.head = None
            others = [c.id for c in self.xr_clients.values() if c.connected]
            if others:
                self.controller_id = others[-1]
            elif self._views:
                successor = min(self._views)
                self.controller_id = successor
                view = self._views[successor]
                self.post(view.take_control)
            log.warning("console: the headset's link closed; the arm holds until it is back")

    def xr_hello(self, xr_id: int) -> dict[str, Any]:
        """What a page gets first: the cell's geoms and the session's set-up."""
        exp = self.experiment
        return {
            "type": "hello",
            "id": xr_id,
            "geoms": self._xr_geoms,
            "bodies": self._xr_bodies,
            "experiment": exp is not None,
            "subject": exp.subject if exp is not None else "",
            "ray_length": RAY_LENGTH,
        }

    # -- input -------------------------------------------------------------------------

    def on_xr_frame(self, xr_id: int, data: bytes) -> bool:
        """One XR frame from a page. Returns True when its input was taken."""
        received = time.time()
        frame = decode_frame(data)
        client = self.xr_clients.get(xr_id)
        if client is None:
            return False
        if isinstance(frame, str):
            self._xr_ignored(frame, client)
            return False
        client.frames += 1
        client.received.append((frame.frame_ms / 1000.0, received))
        for why in rejected(data):
            self._xr_ignored(why, client)
        if xr_id != self.controller_id or self.config.operator != "human":
            return False
        if frame.head is None:  # tracking lost: no fresh input, the watchdog holds the arm
            return False
        head_room = from_threejs(*frame.head)
        head = self.placement.to_world(head_room)
        checked = check_pose("camera", head.position, head.wxyz)
        if isinstance(checked, str):
            self._xr_ignored(checked, client)
            return False
        proxy = None
        if frame.controller is not None:
            p = self.placement.from_page(*frame.controller)
            ok = check_pose("proxy", p.position, p.wxyz)
            proxy = Pose(*ok) if not isinstance(ok, str) else None
            if isinstance(ok, str):
                self._xr_ignored(ok, client)
        with self.lock:
            client.head_room = head_room
            self._xr_buttons(client, frame)
            self.input.head = Pose(*checked)
            if proxy is not None:
                self.input.proxy = proxy
            tracking = frame.squeeze > PRESSED or frame.a > PRESSED
            self.input.tracking = tracking and proxy is not None
            self.input.gripper_closed = frame.trigger > PRESSED
            self.input.pending.append(("xr", frame.frame_ms / 1000.0))
            self.input.last_at = time.monotonic()
            self.input.xr_frame = True
        return True

    def _xr_buttons(self, client: XrClient, frame: XrFrame) -> None:
        b = frame.b > PRESSED
        if b and not client.b and client.head_room is not None:
            self._set_placement(self.placement.recentered(client.head_room), "recenter (B)")
        client.b = b
        stick = 1 if frame.stick_y < -STICK else -1 if frame.stick_y > STICK else 0
        if stick != 0 and stick != client.stick:  # up (negative y on a gamepad) raises
            self._set_placement(self.placement.raised(stick * RAISE_STEP_M), "table height")
        client.stick = stick

    def _xr_ignored(self, why: str, client: XrClient | None = None) -> None:
        if client is not None:  # the page is told too (its state's "rejected")
            client.rejected += 1
            client.rejected_why = why
        self.ignored_inputs = getattr(self, "ignored_inputs", 0) + 1
        now = time.monotonic()
        if now - getattr(self, "_xr_logged_at", -1e9) >= 2.0:
            self._xr_logged_at = now
            log.warning("console: headset input ignored: %s", why)

    def on_xr_message(self, xr_id: int, msg: dict[str, Any]) -> dict[str, Any] | None:
        """A page's control message (JSON); returns a reply for the page or None."""
        client = self.xr_clients.get(xr_id)
        if client is None:
            return None
        kind = msg.get("type")
        if kind == "rtt":
            ms = msg.get("ms")
            if isinstance(ms, (int, float)) and 0 <= ms < 1e6:
                client.rtt_ms = float(ms)
            return None
        if kind == "recenter" and client.head_room is not None:
            with self.lock:
                self._set_placement(self.placement.recentered(client.head_room), "recenter")
            return None
        if kind == "raise" and msg.get("dz") in (RAISE_STEP_M, -RAISE_STEP_M):
            with self.lock:
                self._set_placement(self.placement.raised(float(msg["dz"])), "table height")
            return None
        if kind == "exp" and self.experiment is not None and xr_id == self.controller_id:
            return self._xr_experiment(msg)
        return None

    def _xr_experiment(self, msg: dict[str, Any]) -> dict[str, Any] | None:
        exp = self.experiment
        action = msg.get("action")
        try:
            if action == "start":
                exp.start(
                    str(msg.get("subject", "")),
                    str(msg.get("handedness", "unspecified")),
                    str(msg.get("age_range", "unspecified")),
                )
            elif action == "begin":
                exp.begin()
            elif action == "colour":
                exp.answer_colour(str(msg.get("value", "")))
            elif action == "submit":
                q1, q2 = msg.get("q1"), msg.get("q2")
                if not (isinstance(q1, int) and isinstance(q2, int)):
                    raise ConfigError("answer both questions (1-5) first")
                exp.submit(q1, q2)
        except ConfigError as e:
            return {"type": "notice", "text": str(e)}
        return None

    # -- state for the page ------------------------------------------------------------

    def xr_state(self, xr_id: int) -> dict[str, Any]:
        """The page's frame: body poses, markers, alpha, the experiment's state."""
        with self.lock:
            d = self.cell.data
            ids = self._xr_bodies
            out: dict[str, Any] = {
                "type": "state",
                "t": time.time() * 1000.0,
                "xpos": _r(d.xpos[ids]),
                "xquat": _r(d.xquat[ids]),
                "placement": self.placement.page_matrix(),
                "control": self.controller_id == xr_id,
                "stale": bool(self.rollout.watchdog.stale),
                "tracking": bool(self.input.tracking),
                "gripper": bool(self.input.gripper_closed),
            }
            client = self.xr_clients.get(xr_id)
            out["rtt_ms"] = client.rtt_ms if client is not None else None
            if client is not None and client.rejected:  # a client of its own learns why
                out["rejected"] = {"count": client.rejected, "why": client.rejected_why}
            sample, command = self.sample, self.command
            if self.distractor_state is not None:
                pos, rgb = self.distractor_state
                out["distractor"] = {"pos": _r(pos), "rgb": [int(c) for c in rgb]}
            exp = self.experiment
            if exp is not None:
                out["exp"] = _experiment_state(exp)
            elif sample is not None and command is not None:
                out["alpha"] = round(float(command.user.alpha), 4)
                out["speed"] = round(float(command.speed), 4)
                out["mode"] = command.mode.value
                markers = _markers(sample.head, sample.proxy, command)
                if markers is not None:
                    out["markers"] = markers
        return out

    def xr_latencies(self) -> dict[str, np.ndarray]:
        """Per XR frame, [s]: frame time (the page's clock) to receipt and to the
        pipeline's command (``latency`` records of kind "xr"), and receipt to command
        (the server's share, on its own clock)."""
        with self.lock:
            got = {f: r for c in self.xr_clients.values() for f, r in c.received}
            xr = [rec for rec in self.latency if rec.kind == "xr"]
        return {
            "receipt": np.asarray([r - f for f, r in got.items()]),
            "command": np.asarray([rec.applied - rec.received for rec in xr]),
            "command_received": np.asarray(
                [rec.applied - got[rec.received] for rec in xr if rec.received in got]
            ),
        }


def _markers(head: Pose, proxy: Pose, command: Any) -> dict[str, Any] | None:
    if not (head.is_valid() and proxy.is_valid()):
        return None
    u = command.user
    hf, pf = head.forward(), proxy.forward()
    _, _, on_head, on_proxy, _, _ = closest_scalar(
        tuple(head.position.tolist()), tuple(hf.tolist()),
        tuple(proxy.position.tolist()), tuple(pf.tolist()),
    )  # fmt: skip
    seg = np.array([on_head, on_proxy], dtype=np.float64)
    out: dict[str, Any] = {
        "head": _r(head.position) + _r(hf),
        "proxy": _r(proxy.position) + _r(pf),
    }
    if np.all(np.isfinite(seg)):
        out["segment"] = _r(seg)
    if np.all(np.isfinite(u.target)):
        out["target"] = _r(u.target)
    if u.rubber.is_valid():
        out["rubber"] = _r(u.rubber.position)
    return out


def _experiment_state(exp: Any) -> dict[str, Any]:
    from ..trials.protocol import COLOURS
    from .experiment import Q1, Q2
    from .experiment_ui import outcome

    label, k, n = exp.numbering()
    return {
        "state": exp.state,
        "label": label,
        "trial": k,
        "trials": n,
        "subject": exp.subject,
        "rung": exp.rung_at is not None,
        "answered": exp.answered_at is not None,
        "ring": exp._ring,
        "colours": list(COLOURS),
        "q1": Q1,
        "q2": Q2,
        "results": str(exp.folder),
        "outcome": outcome(exp),
        "time_used": min(1.0, exp.console.episode_time / exp.study.time_limit_s)
        if exp.state == "running"
        else None,
    }
