"""The console's viser server: made quiet, behind the token gate when one is needed,
and written to from its own event loop only."""

from __future__ import annotations

import contextlib
import errno
import io
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .config import CAMERA_START, ConsoleConfig

log = logging.getLogger("adaptive_autonomy.console")


def make_server(
    cfg: ConsoleConfig,
    token: str | None,
    look_at: tuple[float, float, float],
    xr_port: int | None = None,
) -> tuple[Any, Any, str | None]:
    """The viser server, the gate in front of it (:mod:`~.gate`: every connection passes
    it, on loopback too; it routes ``/xr`` to ``xr_port``, the headset page's server)
    and, under TLS, the certificate's fingerprint.

    Raises:
        ConfigError: when the port is taken, the address cannot be listened on, or the
            TLS files cannot be used.
    """
    import viser

    from .gate import TokenGate

    # viser prints its own banner with its own URL; ours (the gate's port, the token)
    # is the one to open. viser itself listens on an ephemeral loopback port.
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    _no_share_tunnel(server)
    tls, print_fp = None, None
    try:
        if cfg.tls:
            from .tls import fingerprint, forget, self_signed, server_context

            if cfg.tls_self_signed:
                wildcard = cfg.host in ("0.0.0.0", "::", "")
                if wildcard:
                    from .app import machine_addresses

                    addresses = machine_addresses(ipv6=cfg.host == "::")
                else:
                    addresses = []
                cert, key = self_signed(cfg.host, addresses)
                try:
                    tls = server_context(cert, key)
                    print_fp = fingerprint(Path(cert).read_bytes())
                finally:
                    forget(cert)  # the key lives in the context only
            else:
                assert cfg.tls_cert is not None and cfg.tls_key is not None
                cert, key = Path(cfg.tls_cert), Path(cfg.tls_key)
                tls = server_context(cert, key)
                print_fp = fingerprint(Path(cert).read_bytes())
        gate = TokenGate(cfg.host, cfg.port, server.get_port(), token, tls=tls, xr_port=xr_port)
    except OSError as e:
        server.stop()
        what = "is in use; choose another with --port" if e.errno == errno.EADDRINUSE else str(e)
        raise ConfigError(f"port {cfg.port} on {cfg.host} {what}") from None
    except BaseException:
        server.stop()
        raise
    server.gui.configure_theme(show_share_button=False, control_width="medium")
    server.scene.configure_default_lights(cast_shadow=cfg.shadows)
    server.gui.set_panel_label("adaptive-autonomy console")
    server.initial_camera.position = CAMERA_START
    server.initial_camera.look_at = look_at
    server.initial_camera.up = (0.0, 0.0, 1.0)
    return server, gate, print_fp


def _no_share_tunnel(server: Any) -> None:
    """Refuse viser's share tunnel on the server: hiding the button is not enough, since
    any client can still send the request, and the tunnel would open the un-gated
    loopback port to the internet."""

    def refuse(*_: Any, **__: Any) -> None:
        log.warning("console: a client asked for a public share URL: refused")
        return None

    server.request_share_url = refuse
    server.disconnect_share_url = lambda *_, **__: None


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
