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


def jittered_heads(head_wxyz: np.ndarray, sd_deg: float, seed: int = 0) -> np.ndarray:
    """Head quaternions (w, x, y, z), each turned by white noise of ``sd_deg`` a sample
    on its yaw and pitch: a camera's head-pose estimate rather than a headset's."""
    from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply

    rng = np.random.default_rng(seed)
    out = np.array(head_wxyz, dtype=np.float64)
    for i in range(out.shape[0]):
        yaw = quat_from_axis_angle((0.0, 0.0, 1.0), np.radians(sd_deg) * rng.normal())
        pitch = quat_from_axis_angle((0.0, 1.0, 0.0), np.radians(sd_deg) * rng.normal())
        out[i] = quat_multiply(quat_multiply(yaw, out[i]), pitch)
    return out


def smoothed_heads(
    head_wxyz: np.ndarray, t: np.ndarray, sd_deg: float, tau_s: float = 0.1, seed: int = 0
) -> np.ndarray:
    """Head quaternions turned on their yaw and pitch by noise of ``sd_deg`` through a
    first-order low-pass of ``tau_s`` (its sd kept): a tracker that smooths a noisy
    head-pose estimate, whose samples each lie near the last."""
    from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply

    rng = np.random.default_rng(seed)
    sd = np.radians(sd_deg)
    out = np.array(head_wxyz, dtype=np.float64)
    e = rng.normal(0.0, sd, 2)
    for i in range(out.shape[0]):
        if i:
            a = np.exp(-(t[i] - t[i - 1]) / tau_s)
            e = a * e + np.sqrt(1.0 - a * a) * rng.normal(0.0, sd, 2)
        yaw = quat_from_axis_angle((0.0, 0.0, 1.0), e[0])
        pitch = quat_from_axis_angle((0.0, 1.0, 0.0), e[1])
        out[i] = quat_multiply(quat_multiply(yaw, out[i]), pitch)
    return out


def assert_same_but_libm(got, want) -> None:  # type: ignore[no-untyped-def]
    """``got`` (a plain-float form: Python's math, sums left to right) equals ``want`` (its
    numpy array form) but for the last bits that the libraries round differently.

    +, -, *, / and sqrt are correctly rounded in both, but where the CPU has them numpy
    computes exp, log, sin and cos with its own SIMD kernels (AVX-512:
    ``np.show_runtime()``), and the array form's ``np.linalg.norm`` and ``@`` are BLAS's
    dot, whose kernel OpenBLAS picks for the CPU. On the AMD machine these tests were
    written on the two forms agreed bit for bit (as they do here with
    ``OPENBLAS_CORETYPE=Haswell NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL"``); elsewhere
    to 1e-12, the predictors' recursion carrying a few units in the last place on.
    """
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
