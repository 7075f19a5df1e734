"""An asyncio server on a thread of its own (the console's gate and its headset page)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Awaitable, Callable
from typing import Any


def serve_in_thread(
    loop: asyncio.AbstractEventLoop, start: Callable[[], Awaitable[Any]], name: str
) -> tuple[Any, threading.Thread]:
    """Run ``start()`` (which makes the server) on ``loop`` in a new daemon thread, then
    the loop until it is stopped; returns (the server, the thread) once it listens.

    Raises:
        Whatever ``start()`` raised (a port in use, a bad address), in the caller's thread.
    """
    ready = threading.Event()
    made: list[Any] = []
    error: list[BaseException] = []

    def run() -> None:
        asyncio.set_event_loop(loop)
        try:
            made.append(loop.run_until_complete(start()))
        except BaseException as e:  # reported to the caller below
            error.append(e)
            ready.set()
            loop.close()
            return
        ready.set()
        try:
            loop.run_forever()
        finally:
            loop.close()

    thread = threading.Thread(target=run, name=name, daemon=True)
    thread.start()
    ready.wait()
    if error:
        raise error[0]
    return made[0], thread
