"""A trial's row does not depend on the CPU that runs it: the same bits whichever kernels
numpy's BLAS and numpy itself pick for the CPU (docs/sweep.md, "Reproducible on any
machine")."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

from ..conftest import require_or_skip

#: Study trials of every mode, and what makes their rows: the recommended preset, the
#: default mix of operator kinds.
RUN = """
import json, sys
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.trials.protocol import plan_trials
cfg = StudyConfig()
specs = plan_trials(cfg)[:15]
rows = [o.row for o in run_trials(specs, cfg, "recommended", preset("recommended"))]
json.dump(rows, sys.stdout, default=str, sort_keys=True)
"""


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _numpy_simd_found() -> list[str]:
    """numpy's dispatched SIMD levels that this CPU has (their names vary by version)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def _rows(env: dict[str, str]) -> list[dict]:
    out = subprocess.run(
        [sys.executable, "-c", RUN], env={**os.environ, **env}, capture_output=True,
        text=True, timeout=600, check=True,
    )  # fmt: skip
    return json.loads(out.stdout)


def test_a_trials_row_is_the_same_whatever_kernels_the_cpu_gets():
    """OpenBLAS's fastest kernel for this CPU (AVX-512's or AVX2's) against its Prescott
    one (SSE3), and numpy's SIMD loops against none: before the trial path kept out of
    BLAS, its dot products, norms and moving means, the rows differed in the last bits
    (and some trials in outcome)."""
    flags = _cpu_flags()
    fast_kernel = "SkylakeX" if "avx512f" in flags else "Haswell" if "avx2" in flags else None
    require_or_skip(
        platform.machine() in ("x86_64", "AMD64") and fast_kernel is not None,
        "picks OpenBLAS's x86-64 kernels (an x86-64 CPU with AVX2 or AVX-512)",
    )
    fast = _rows({"OPENBLAS_CORETYPE": str(fast_kernel)})
    plain = {"OPENBLAS_CORETYPE": "Prescott"}
    if found := _numpy_simd_found():
        plain["NPY_DISABLE_CPU_FEATURES"] = " ".join(found)
    slow = _rows(plain)
    assert {r["mode"] for r in fast} == {"D", "I", "S"}
    assert len(fast) == len(slow) == 15
    for a, b in zip(fast, slow, strict=True):
        assert json.dumps(a, sort_keys=True, default=str) == json.dumps(
            b, sort_keys=True, default=str
        )
