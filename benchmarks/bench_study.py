"""Benchmark of the simulated study: wall time of the default study (6 subjects x 20
trials) with 2 worker processes, alone and as `aa experiment` runs it (with the
calibration trials and the calibrated variant). Writes docs/performance.md.

    make bench                  # or: .venv/bin/python benchmarks/bench_study.py
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.experiment import run_experiment
from bench_inference import machine, write_block


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    cfg = StudyConfig()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_experiment(
            replace(cfg, calibrate=False), Path(tmp) / "a", jobs=args.jobs, figures=False
        )
        study = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_experiment(cfg, Path(tmp) / "b", jobs=args.jobs, figures=True)
        full = time.perf_counter() - t0
    n = cfg.subjects * cfg.trials
    rows = [
        (f"Default study, {n} trials, --jobs {args.jobs}", f"{study:.1f} s", "≤ 120 s",
         "met" if study <= 120 else "NOT met"),
        ("Per trial (wall, over the workers)", f"{study / n * 1000:.0f} ms", "", ""),
        (f"aa experiment: calibration ({cfg.calibration_subjects * cfg.calibration_trials} trials)"
         f" + 2 variants x {n} + report", f"{full:.1f} s", "", ""),
    ]  # fmt: skip
    for name, value, goal, verdict in rows:
        print(f"{name:<70}  {value:>8}  {goal:>8}  {verdict}")
    if not args.no_write:
        write_block(
            "bench_study", f"Measured on {machine()}, by `python benchmarks/bench_study.py`.", rows
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
