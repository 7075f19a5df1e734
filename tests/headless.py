"""The console in a headless chromium, for screenshots, benchmarks and tests.

Uses the system's chromium (Debian: ``apt-get install -y chromium``) through pip's
playwright; it never downloads a browser (no ``playwright install``).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

#: The chromium to drive (``AA_CHROMIUM`` overrides).
CHROMIUM = os.environ.get("AA_CHROMIUM", "/usr/bin/chromium")
#: Flags for a headless chromium that talks to nobody but the console.
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_path() -> str | None:
    """The chromium executable, or None when there is none."""
    if os.path.exists(CHROMIUM):
        return CHROMIUM
    return shutil.which("chromium")


@contextmanager
def headless_chromium(extra_args: Sequence[str] = ()) -> Iterator[Any]:
    """A playwright ``Browser`` on the system's chromium.

    Raises:
        FileNotFoundError: when there is no chromium.
    """
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise FileNotFoundError(f"no chromium at {CHROMIUM} (apt-get install -y chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=[*CHROMIUM_ARGS, *extra_args])
        try:
            yield browser
        finally:
            browser.close()
