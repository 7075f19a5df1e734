from __future__ import annotations

import importlib.util

import pytest

from ..conftest import require_or_skip


@pytest.fixture(autouse=True)
def _needs_record_extra():
    for mod in ("rosbags", "mcap"):
        require_or_skip(
            importlib.util.find_spec(mod) is not None, f"{mod} is not installed ([record])"
        )
