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
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.experiment import run_experiment
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.trials.protocol import plan_trials
from bench_inference import machine, write_block


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    cfg = StudyConfig()
    n = cfg.subjects * cfg.trials
    # The study's 120 trials once (the thesis preset: the variant every study runs), in
    # worker processes: the figure sweeps are made of.
    specs = plan_trials(cfg)
    t0 = time.perf_counter()
    run_trials(specs, cfg, "thesis", preset("thesis"), jobs=args.jobs)
    once = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_experiment(
            replace(cfg, calibrate=False), Path(tmp) / "a", jobs=args.jobs, figures=False
        )
        study = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_experiment(cfg, Path(tmp) / "b", jobs=args.jobs, figures=True)
        full = time.perf_counter() - t0
    rows = [
        (f"The study's {n} trials, one variant (thesis), --jobs {args.jobs}", f"{once:.1f} s",
         "≤ 15 s", "met" if once <= 15 else "NOT met"),
        ("Per trial (wall, over the workers)", f"{once / n * 1000:.0f} ms", "", ""),
        (f"aa experiment --no-calibration: {n} trials x 2 variants (thesis, recommended) + "
         "the floors", f"{study:.1f} s", "≤ 120 s", "met" if study <= 120 else "NOT met"),
        (f"aa experiment: calibration ({cfg.calibration_subjects * cfg.calibration_trials} trials)"
         f" + 3 variants x {n} + the floors + report", f"{full:.1f} s", "", ""),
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
