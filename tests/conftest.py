"""Shared test helpers."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# MuJoCo picks its GL backend once, when first imported, and some tests import it
# directly (pytest.importorskip("mujoco")) before the package could set it: without a
# display, only EGL renders offscreen.
os.environ.setdefault("MUJOCO_GL", "egl")

settings.register_profile(
    "default",
    max_examples=300,
    deadline=None,
    derandomize=True,  # CI runs the same cases every time; HYPOTHESIS_PROFILE=thorough explores
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough", max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def cell():
    """A MuJoCo work cell (skips without MuJoCo, fails in CI)."""
    import importlib.util

    require_or_skip(
        importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed ([sim])"
    )
    from adaptive_autonomy.sim import Cell

    c = Cell()
    yield c
    c.close()


def require_or_skip(condition: bool, reason: str) -> None:
    """Skip an integration test whose tool is missing, except in CI, where it fails."""
    if condition:
        return
    if os.environ.get("AA_REQUIRE_INTEGRATION"):
        pytest.fail(f"required in CI (AA_REQUIRE_INTEGRATION is set): {reason}")
    pytest.skip(reason)


def random_unit_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)
