"""The gate in front of the viser server: every connection to the console passes it.

viser has no authentication and no limits of its own, so viser listens on an ephemeral
loopback port and this gate listens on the address the console was asked for. It reads
each connection's first HTTP request head (within ``header_timeout_s``) and

- refuses a request whose ``Origin`` is not the console's own (a page of another site
  that would open the console's websocket from a browser on this machine);
- with a token (any address beyond loopback, or ``--token``):
  - ``GET /?token=T`` with the right token: answers ``303`` with an HttpOnly,
    SameSite=Strict cookie (``Secure`` under TLS) and a redirect to the same path
    without the token, on this site only;
  - any request carrying the cookie (the page, and its websocket upgrade): passes;
  - anything else: ``403 Forbidden``;
- passes the connection through to viser, byte for byte (``/xr`` and the paths under
  it go to the headset page's server, :mod:`~.xr`, instead).

Limits, each against one way of denying the console to the person who should have it:
connections still sending their request head are capped per peer address and in all
(when the cap is reached the oldest idle one is dropped, so a flood of idle sockets
cannot lock out a user with the token); a peer that sends more than ``guesses`` wrong
tokens within ``guess_window_s`` gets ``429`` until the window has passed; refusals are
logged once per peer per 10 s, not once per request; passed-through connections are
capped too, so the process never runs out of file descriptors.

With a TLS context the gate speaks HTTPS (WebXR, for a headset on the lab's network,
needs a secure context). Tokens are compared in constant time.
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import ssl
import time
from collections import OrderedDict, deque
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlencode, urlsplit

from .loops import serve_in_thread

log = logging.getLogger(__name__)

COOKIE = "aa_console_token"
#: The longest request head the gate reads before refusing, [bytes].
MAX_HEAD = 16384


@dataclass(frozen=True)
class GateLimits:
    """The gate's limits.

    Attributes:
        header_timeout_s: A connection must have sent its request head within this, [s].
        pending_per_peer: Connections one peer address may have in that state.
        pending: Connections in that state in all (the oldest is dropped beyond it).
        open: Connections passed through to viser at once.
        guesses: Wrong tokens one peer address may send within ``guess_window_s``.
        guess_window_s: The window of ``guesses``, [s].
    """

    header_timeout_s: float = 5.0
    pending_per_peer: int = 16
    pending: int = 128
    open: int = 256
    guesses: int = 10
    guess_window_s: float = 60.0


def _headers(head: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in head.split("\r\n")[1:]:
        name, sep, value = line.partition(":")
        if sep:
            out.setdefault(name.strip().lower(), value.strip())
    return out


def _cookie_token(headers: dict[str, str]) -> str | None:
    for part in headers.get("cookie", "").split(";"):
        k, _, v = part.strip().partition("=")
        if k == COOKIE:
            return v
    return None


def _same_site(origin: str, host: str) -> bool:
    """True when a request's Origin is the site its Host names (scheme aside)."""
    if origin == "null":
        return False
    parts = urlsplit(origin)
    return bool(parts.netloc) and parts.netloc.lower() == host.lower()


def _safe_path(path: str) -> str:
    """A redirect target on this site: a path that starts with one slash, with no
    backslash (browsers read ``/\\evil.example`` as ``//evil.example``, another site)."""
    if not path.startswith("/") or path.startswith("//") or "\\" in path:
        return "/"
    return path


def check_request(head: str, token: str | None) -> tuple[str, str | None]:
    """What the gate does with a request head: ``("pass", None)``, ``("redirect",
    location)``, ``("refuse", None)`` (no or a wrong token), ``("guess", None)`` (a
    wrong token given: refused, and counted against the peer) or ``("foreign", None)``
    (an Origin that is not this console's)."""
    request_line = head.split("\r\n", 1)[0]
    parts = request_line.split(" ")
    if len(parts) != 3 or not parts[2].startswith("HTTP/"):
        return "refuse", None
    headers = _headers(head)
    origin = headers.get("origin")
    if origin is not None and not _same_site(origin, headers.get("host", "")):
        return "foreign", None
    if token is None:
        return "pass", None
    target = parts[1]
    cookie = _cookie_token(headers)
    if cookie is not None and hmac.compare_digest(cookie.encode(), token.encode()):
        return "pass", None
    url = urlsplit(target)
    query = parse_qsl(url.query, keep_blank_values=True)
    given = [v for k, v in query if k == "token"]
    if given and hmac.compare_digest(given[0].encode(), token.encode()):
        rest = urlencode([(k, v) for k, v in query if k != "token"])
        return "redirect", _safe_path(url.path or "/") + (f"?{rest}" if rest else "")
    if given or cookie is not None:
        return "guess", None
    return "refuse", None


def is_xr_path(head: str) -> bool:
    """True when a request is for the headset page (``/xr``, ``/xr/...``)."""
    parts = head.split("\r\n", 1)[0].split(" ")
    path = urlsplit(parts[1]).path if len(parts) == 3 else ""
    return path == "/xr" or path.startswith("/xr/")


class _Throttle:
    """Wrong tokens per peer address in a sliding window."""

    def __init__(self, limit: int, window_s: float):
        self.limit, self.window_s = limit, window_s
        self._seen: dict[str, deque[float]] = {}

    def blocked(self, peer: str, now: float) -> bool:
        q = self._seen.get(peer)
        if q is None:
            return False
        while q and q[0] < now - self.window_s:
            q.popleft()
        if not q:
            del self._seen[peer]
            return False
        return len(q) >= self.limit

    def count(self, peer: str, now: float) -> None:
        self._seen.setdefault(peer, deque()).append(now)
        if len(self._seen) > 10_000:  # a flood of addresses: forget the oldest
            self._seen.pop(next(iter(self._seen)))


class TokenGate:
    """Listens on ``host:port`` and forwards admitted connections to
    ``127.0.0.1:upstream_port``.

    Args:
        host: Address to listen on.
        port: Port to listen on (0: any free port; see :attr:`port`).
        upstream_port: The viser server's loopback port.
        token: The secret the URL must carry, or None (loopback without a token: the
            Origin check and the limits only).
        tls: A server TLS context (HTTPS), or None.
        limits: The limits.
        xr_port: The headset page's loopback port (``/xr``), or None.
    """

    def __init__(
        self,
        host: str,
        port: int,
        upstream_port: int,
        token: str | None,
        tls: ssl.SSLContext | None = None,
        limits: GateLimits | None = None,
        xr_port: int | None = None,
    ):
        self.host, self.upstream_port, self.token, self.tls = host, upstream_port, token, tls
        self.xr_port = xr_port
        self.limits = limits if limits is not None else GateLimits()
        self.refused = 0
        self.throttled = 0
        self.timed_out = 0
        self.dropped = 0
        self._open: set[asyncio.StreamWriter] = set()
        self._passing = 0
        self._pending: OrderedDict[asyncio.StreamWriter, str] = OrderedDict()
        self._throttle = _Throttle(self.limits.guesses, self.limits.guess_window_s)
        self._logged: dict[str, float] = {}
        self._stopping = False
        self._loop = asyncio.new_event_loop()
        self._loop.set_exception_handler(self._on_loop_error)
        self._server: asyncio.base_events.Server | None = None

        async def start() -> asyncio.base_events.Server:
            return await asyncio.start_server(self._handle, host, port, reuse_address=True, ssl=tls)

        self._server, self._thread = serve_in_thread(self._loop, start, "aa-console-gate")
        assert self._server is not None
        self.port = int(self._server.sockets[0].getsockname()[1])

    # -- logging, at most once per peer per 10 s ---------------------------------------

    def _note(self, peer: str, what: str) -> None:
        now = time.monotonic()
        if now - self._logged.get(peer, -1e9) >= 10.0:
            self._logged[peer] = now
            if len(self._logged) > 10_000:
                self._logged.clear()
            log.warning("console gate: %s from %s (further ones for 10 s not logged)", what, peer)

    def _on_loop_error(self, loop: asyncio.AbstractEventLoop, context: dict) -> None:
        if self._stopping:  # the connections' tasks cancelled at stop: nothing to say
            return
        self._note("the accept loop", str(context.get("message", "error")))

    # -- connections -------------------------------------------------------------------

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer_info = writer.get_extra_info("peername")
        peer = str(peer_info[0]) if isinstance(peer_info, tuple) else str(peer_info)
        lim = self.limits
        mine = sum(1 for p in self._pending.values() if p == peer)
        if mine >= lim.pending_per_peer:
            self.dropped += 1
            self._note(peer, "too many connections still sending their request")
            writer.close()
            return
        if len(self._pending) >= lim.pending:  # drop the oldest idle connection
            oldest = next(iter(self._pending))
            self._pending.pop(oldest)
            self.dropped += 1
            oldest.close()
        self._pending[writer] = peer
        self._open.add(writer)
        try:
            await self._serve(reader, writer, peer)
        except (ConnectionError, ssl.SSLError, OSError):
            writer.close()
        finally:
            self._pending.pop(writer, None)
            self._open.discard(writer)

    async def _serve(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, peer: str
    ) -> None:
        try:
            head = await asyncio.wait_for(
                reader.readuntil(b"\r\n\r\n"), timeout=self.limits.header_timeout_s
            )
        except asyncio.TimeoutError:
            self.timed_out += 1
            writer.close()
            return
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError):
            writer.close()
            return
        self._pending.pop(writer, None)
        if len(head) > MAX_HEAD:
            await self._answer(writer, 431, "Request Header Fields Too Large", "", peer)
            return
        now = time.monotonic()
        if self._throttle.blocked(peer, now):
            self.throttled += 1
            await self._answer(
                writer, 429, "Too Many Requests",
                "429: too many wrong tokens from this address; wait a minute.\n", peer,
            )  # fmt: skip
            return
        action, location = check_request(head.decode("latin-1"), self.token)
        if action == "guess":
            self._throttle.count(peer, now)
        if action in ("refuse", "guess"):
            self.refused += 1
            await self._answer(
                writer, 403, "Forbidden",
                "403 Forbidden: this console needs the token printed when it started.\n", peer,
            )  # fmt: skip
            return
        if action == "foreign":
            self.refused += 1
            await self._answer(
                writer, 403, "Forbidden",
                "403 Forbidden: a page of another site may not connect to this console.\n",
                peer,
            )  # fmt: skip
            return
        if action == "redirect":
            secure = "; Secure" if self.tls is not None else ""
            writer.write(
                (
                    "HTTP/1.1 303 See Other\r\n"
                    f"Location: {location}\r\n"
                    f"Set-Cookie: {COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                    f"{secure}\r\n"
                    "Content-Length: 0\r\nConnection: close\r\n\r\n"
                ).encode("latin-1")
            )
            await writer.drain()
            writer.close()
            return
        if self._passing >= self.limits.open:
            await self._answer(writer, 503, "Service Unavailable", "503: too many clients.\n", peer)
            return
        port = self.upstream_port
        if self.xr_port is not None and is_xr_path(head.decode("latin-1")):
            port = self.xr_port
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", port)
        except OSError:
            writer.close()
            return
        self._passing += 1
        self._open.add(up_writer)
        up_writer.write(head)
        try:
            await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))
        finally:
            self._passing -= 1
            self._open.discard(up_writer)

    async def _answer(
        self, writer: asyncio.StreamWriter, code: int, reason: str, body: str, peer: str
    ) -> None:
        self._note(peer, f"refused a request ({code} {reason})")
        data = body.encode()
        writer.write(
            f"HTTP/1.1 {code} {reason}\r\nContent-Type: text/plain\r\n".encode()
            + f"Content-Length: {len(data)}\r\nConnection: close\r\n\r\n".encode()
            + data
        )
        try:
            await writer.drain()
        finally:
            writer.close()

    def stop(self) -> None:
        """Close the listening socket and the gate's thread."""
        self._stopping = True

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            for w in list(self._open):  # at once: a TLS close would wait for the peer
                w.transport.abort()
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            if self._server is not None:
                await asyncio.wait_for(self._server.wait_closed(), timeout=3)

        if self._loop.is_running():
            asyncio.run_coroutine_threadsafe(shutdown(), self._loop).result(timeout=5)
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)


async def _pipe(src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
    try:
        while data := await src.read(65536):
            dst.write(data)
            await dst.drain()
    except (ConnectionError, asyncio.CancelledError, ssl.SSLError, OSError):
        pass
    finally:
        dst.close()
