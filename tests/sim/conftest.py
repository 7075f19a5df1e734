from __future__ import annotations

import importlib.util

import pytest

from ..conftest import require_or_skip


@pytest.fixture(autouse=True)
def _needs_mujoco():
    require_or_skip(
        importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed ([sim])"
    )
