"""The console's viser server: made quiet, behind the token gate when one is needed,
and written to from its own event loop only."""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Callable
from typing import Any

from ..errors import ConfigError
from .config import CAMERA_START, ConsoleConfig

log = logging.getLogger("adaptive_autonomy.console")


def make_server(
    cfg: ConsoleConfig, token: str | None, look_at: tuple[float, float, float]
) -> tuple[Any, Any]:
    """The viser server (and the token gate in front of it, or None).

    Raises:
        ConfigError: when the port is taken or the address cannot be listened on.
    """
    import viser

    def quiet_server(host: str, port: int) -> Any:
        # viser prints its own banner with its own URL; ours (with the gate's port
        # and the token) is the one to open.
        with contextlib.redirect_stdout(io.StringIO()):
            return viser.ViserServer(host=host, port=port, verbose=False)

    gate = None
    if token is None:
        server = quiet_server(cfg.host, cfg.port)
        if cfg.port and server.get_port() != cfg.port:
            server.stop()
            raise ConfigError(f"port {cfg.port} is in use; choose another with --port")
    else:
        from .gate import TokenGate

        server = quiet_server("127.0.0.1", 0)
        try:
            gate = TokenGate(cfg.host, cfg.port, server.get_port(), token)
        except OSError as e:
            server.stop()
            raise ConfigError(f"cannot listen on {cfg.host}:{cfg.port}: {e}") from e
    server.gui.configure_theme(show_share_button=False, control_width="medium")
    server.scene.configure_default_lights(cast_shadow=cfg.shadows)
    server.gui.set_panel_label("adaptive-autonomy console")
    server.initial_camera.position = CAMERA_START
    server.initial_camera.look_at = look_at
    server.initial_camera.up = (0.0, 0.0, 1.0)
    return server, gate


def post(server: Any, fn: Callable[[], None]) -> None:
    """Run ``fn`` (something that writes to viser) on the server's event loop.

    viser's message buffer wakes its consumers with an ``asyncio.Event`` set from the
    calling thread, which races with the event loop ("deque mutated during
    iteration"); writing only from the loop's own thread avoids it.
    """
    loop = getattr(server, "_event_loop", None)
    if loop is None or loop.is_closed():
        return

    def run() -> None:
        try:
            fn()
        except Exception:  # a closed client, a removed handle: log, keep serving
            log.exception("console: a view update failed")

    try:
        loop.call_soon_threadsafe(run)
    except RuntimeError:  # the loop stopped (the console is stopping)
        pass
