"""A token gate in front of the viser server, for binding to an address other than
loopback.

viser itself has no authentication. When the console listens beyond 127.0.0.1, viser
listens on an ephemeral loopback port and this gate listens on the public address: it
reads each connection's first HTTP request and

- ``GET /?token=T`` with the right token: answers ``303`` with an HttpOnly cookie and a
  redirect to the same URL without the token (the token leaves the address bar);
- any request carrying the cookie (the page, and the page's websocket upgrade, which
  does not repeat the URL's query): passes the connection through to viser, byte for byte;
- anything else: ``403 Forbidden``, connection closed.

Tokens are compared in constant time.
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import threading
from urllib.parse import parse_qsl, urlencode, urlsplit

log = logging.getLogger(__name__)

COOKIE = "aa_console_token"
#: The longest request head the gate reads before refusing, [bytes].
MAX_HEAD = 16384


def _cookie_token(head: str) -> str | None:
    for line in head.split("\r\n")[1:]:
        name, _, value = line.partition(":")
        if name.strip().lower() != "cookie":
            continue
        for part in value.split(";"):
            k, _, v = part.strip().partition("=")
            if k == COOKIE:
                return v
    return None


def check_request(head: str, token: str) -> tuple[str, str | None]:
    """What the gate does with a request head: ``("pass", None)``, ``("redirect",
    location)`` or ``("refuse", None)``."""
    request_line = head.split("\r\n", 1)[0]
    parts = request_line.split(" ")
    if len(parts) != 3:
        return "refuse", None
    target = parts[1]
    cookie = _cookie_token(head)
    if cookie is not None and hmac.compare_digest(cookie.encode(), token.encode()):
        return "pass", None
    url = urlsplit(target)
    query = parse_qsl(url.query, keep_blank_values=True)
    given = [v for k, v in query if k == "token"]
    if given and hmac.compare_digest(given[0].encode(), token.encode()):
        rest = urlencode([(k, v) for k, v in query if k != "token"])
        return "redirect", (url.path or "/") + (f"?{rest}" if rest else "")
    return "refuse", None


class TokenGate:
    """Listens on ``host:port`` and forwards authorised connections to
    ``127.0.0.1:upstream_port``.

    Args:
        host: Address to listen on.
        port: Port to listen on (0: any free port; see :attr:`port`).
        upstream_port: The viser server's loopback port.
        token: The secret the URL must carry.
    """

    def __init__(self, host: str, port: int, upstream_port: int, token: str):
        self.host, self.upstream_port, self.token = host, upstream_port, token
        self.refused = 0
        self._open: set[asyncio.StreamWriter] = set()
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.base_events.Server | None = None
        ready = threading.Event()
        error: list[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._server = self._loop.run_until_complete(
                    asyncio.start_server(self._handle, host, port, reuse_address=True)
                )
            except BaseException as e:  # reported to the caller below
                error.append(e)
                ready.set()
                self._loop.close()
                return
            ready.set()
            try:
                self._loop.run_forever()
            finally:
                self._loop.close()

        self._thread = threading.Thread(target=run, name="aa-console-gate", daemon=True)
        self._thread.start()
        ready.wait()
        if error:
            raise error[0]
        assert self._server is not None
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._open.add(writer)
        try:
            await self._serve(reader, writer)
        finally:
            self._open.discard(writer)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await reader.readuntil(b"\r\n\r\n")
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError):
            writer.close()
            return
        if len(head) > MAX_HEAD:
            await self._refuse(writer)
            return
        action, location = check_request(head.decode("latin-1"), self.token)
        if action == "refuse":
            await self._refuse(writer)
            return
        if action == "redirect":
            writer.write(
                (
                    "HTTP/1.1 303 See Other\r\n"
                    f"Location: {location}\r\n"
                    f"Set-Cookie: {COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/\r\n"
                    "Content-Length: 0\r\nConnection: close\r\n\r\n"
                ).encode("latin-1")
            )
            await writer.drain()
            writer.close()
            return
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        except OSError:
            writer.close()
            return
        self._open.add(up_writer)
        up_writer.write(head)
        try:
            await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))
        finally:
            self._open.discard(up_writer)

    async def _refuse(self, writer: asyncio.StreamWriter) -> None:
        self.refused += 1
        peer = writer.get_extra_info("peername")
        log.warning("console: refused a connection from %s (missing or wrong token)", peer)
        body = b"403 Forbidden: this console needs the token printed when it started.\n"
        writer.write(
            b"HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain\r\n"
            + f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n".encode()
            + body
        )
        try:
            await writer.drain()
        finally:
            writer.close()

    def stop(self) -> None:
        """Close the listening socket and the gate's thread."""

        async def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            for w in list(self._open):
                w.close()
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
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        dst.close()
