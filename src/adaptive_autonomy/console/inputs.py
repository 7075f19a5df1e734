"""The console's clients and their input: who controls, who watches, and every input
checked before it is stored (never trusted). Mixed into :class:`~.app.Console`, whose
state (``lock``, ``input``, ``controller_id``, the views) it reads and writes."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from ..frames import from_opencv_camera
from ..geometry import Pose
from .config import LIVE_MODES, check_pose

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger("adaptive_autonomy.console")


#: The page's heartbeat: every 50 ms while the page runs and is shown, it sends its
#: camera again (viser's own message, which the console takes as the head and as a sign
#: of life). A frozen, hidden or closed page stops it, and the input watchdog stops the
#: arm (docs/console.md, "The deadman").
HEARTBEAT_JS = """
(() => {
  if (window.__aaHeartbeat) return;
  window.__aaHeartbeat = setInterval(() => {
    const m = window.__viserMutable;
    if (m && m.sendCamera && document.visibilityState === "visible") m.sendCamera();
  }, 50);
})();
"""


def start_heartbeat(client: Any) -> None:
    """Start the page's heartbeat in a client (viser's message for running JavaScript;
    without it the arm still stops 0.2 s after the last real input)."""
    try:
        from viser import _messages

        client._websock_connection.queue_message(_messages.RunJavascriptMessage(HEARTBEAT_JS))
    except (ImportError, AttributeError) as exc:  # another viser: no heartbeat
        log.warning("console: cannot start the page's heartbeat (%s)", exc)


class ClientInput:
    """Connection and input handlers of the console (viser's callbacks call them)."""

    # Provided by the Console.
    lock: Any
    input: Any
    config: Any
    pipeline: Any
    experiment: Any
    controller_id: int | None
    ignored_inputs: int
    _views: dict[int, Any]
    _notice_at: dict[int, float]
    _cup_seed: int

    def post(self, fn: Any) -> None: ...

    def reset(self, seed: int | None = None, mode: str | None = None) -> None: ...

    def keep_above_table(self, client: Any) -> bool:
        raise NotImplementedError  # the Console's

    def _on_connect(self, client: Any) -> None:
        from .views import ClientView

        with self.lock:
            controls = self.controller_id is None
            if controls:
                self.controller_id = client.client_id
            view = ClientView(self, client, controls)
            self._views[client.client_id] = view
        start_heartbeat(client)

        @client.camera.on_update
        def _(camera: Any) -> None:
            if not self.keep_above_table(client):
                self.on_camera(client.client_id, camera.position, camera.wxyz)

    def _on_disconnect(self, client: Any) -> None:
        with self.lock:
            view = self._views.pop(client.client_id, None)
            if view is not None:
                view.closed = True
            if self.controller_id != client.client_id:
                return
            self.controller_id = None
            self.input.tracking = False  # nobody holds the button any more
            self.input.head = None
            successor = min(self._views) if self._views else None
            if successor is not None:
                self.controller_id = successor
                self._views[successor].take_control()

    def clients(self) -> dict[int, Any]:
        """The connected clients' views (controller first)."""
        with self.lock:
            return dict(self._views)

    # -- input (from viser's callbacks; checked, never trusted) ------------------------

    def notice(self, client_id: int, title: str, body: str) -> None:
        """Tell a client (at most every 2 s) and log why its input was ignored."""
        log.warning("console: %s: %s", title, body)
        now = time.monotonic()
        if now - self._notice_at.get(client_id, -1e9) < 2.0:
            return
        self._notice_at[client_id] = now
        view = self._views.get(client_id)
        if view is not None:
            self.post(lambda: view.notify(title, body))

    def _ignore(self, client_id: int, what: str) -> None:
        self.ignored_inputs += 1
        self.notice(client_id, "Input ignored", what)

    def _checked_pose(
        self, client_id: int, what: str, position: Any, wxyz: Any
    ) -> tuple[FloatArray, FloatArray] | None:
        """(position, unit quaternion) of a client's pose, or None (with a notice)."""
        checked = check_pose(what, position, wxyz)
        if isinstance(checked, str):
            self._ignore(client_id, checked)
            return None
        return checked

    def on_camera(self, client_id: int, position: Any, wxyz: Any) -> bool:
        """The controlling client's camera moved: it is the operator's head. Returns
        True when the input was taken."""
        if client_id != self.controller_id or self.config.operator != "human":
            return False
        pose = self._checked_pose(client_id, "camera", position, wxyz)
        if pose is None:
            return False
        head = from_opencv_camera(*pose)
        with self.lock:
            self.input.head = head
            self.input.pending.append(("head", time.time()))
            self.input.last_at = time.monotonic()  # also the page's heartbeat
        return True

    def on_proxy(self, client_id: int, position: Any, wxyz: Any) -> bool:
        """The controlling client dragged the proxy. Returns True when taken."""
        if client_id != self.controller_id or self.config.operator != "human":
            return False
        pose = self._checked_pose(client_id, "proxy", position, wxyz)
        if pose is None:
            return False
        with self.lock:
            self.input.proxy = Pose(*pose)
            self.input.pending.append(("proxy", time.time()))
            self.input.last_at = time.monotonic()
        return True

    def on_button(self, client_id: int, name: str, value: Any = None) -> bool:
        """A control of the thesis's proxy: "tracking" (bool), "gripper" (bool),
        "mode" ("D"/"I"), "reset". Returns True when taken."""
        if client_id != self.controller_id:
            self.notice(client_id, "Watching only", "another client controls the arm")
            return False
        with self.lock:
            if name == "tracking" and isinstance(value, bool):
                self.input.tracking = value
            elif name == "gripper" and isinstance(value, bool):
                self.input.gripper_closed = value
            elif name == "mode" and value in LIVE_MODES and self.experiment is None:
                self.pipeline.mode = value
            elif name == "reset" and self.experiment is None:
                self._cup_seed += 1
                self.reset()
            else:
                self._ignore(client_id, f"control {name!r} with value {value!r}")
                return False
            self.input.last_at = time.monotonic()
        return True
