"""`aa experiment`: calibrate, run the study's variants, analyse, report."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..presets import Preset, preset
from ..trials.config import StudyConfig, dump_toml
from ..trials.protocol import plan_trials
from .analysis import analyze
from .executors import Executor
from .runner import run_floors, run_trials, with_scales, write_samples, write_trials
from .stats import best_scales

Progress = Callable[[str, int, int], None]

#: What a study writes only with some options: the samples in one format or the other,
#: the calibration, the answers' figure. A study run into the folder of an earlier one
#: (``aa experiment --force``) removes them first; else the analysis would read an
#: earlier run's samples (samples.csv is read before samples.parquet) or calibration.
MAYBE_WRITTEN = ("samples.csv", "samples.parquet", "calibration.json", "likert.png")


def run_experiment(
    config: StudyConfig,
    out: str | Path,
    jobs: int = 1,
    progress: Progress | None = None,
    figures: bool = True,
    record: bool = False,
    samples_format: str = "csv",
    executor: Executor | None = None,
    recommended: Preset | None = None,
) -> dict[str, Any]:
    """Run the study into folder ``out`` and return the summary.

    Steps: (1) with ``config.calibrate``, calibration trials on their own seed choose d0
    and s0 for the best detection AUC; (2) the trials of ``config.seed`` run with the
    configured inference and the thesis's speed rules ("thesis"), with calibration again
    with the chosen scales ("calibrated"), and with ``config.recommended`` with the
    recommended preset and ``config.recommended_inference`` ("recommended"), all on
    identical trials; (3) trials.csv, samples.csv, config.toml, summary.json, figures
    and report.html. With ``record``,
    every trial of the reported variants is also recorded to a ROS 2 MCAP bag under
    ``out/bags/<variant>/``. ``executor`` (:mod:`~.executors`: a Ray cluster) runs the
    trials instead of ``jobs`` local worker processes. ``recommended`` replaces the
    whole behaviour of the "recommended" variant, its speed rules too
    (``benchmarks/tune_preset.py``).
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    for name in MAYBE_WRITTEN:  # an earlier study's, which this one may not write again
        (folder / name).unlink(missing_ok=True)
    (folder / "config.toml").write_text(dump_toml(config))

    def step(name: str) -> Callable[[int, int], None] | None:
        if progress is None:
            return None
        return lambda done, total: progress(name, done, total)

    outcomes = []
    specs = plan_trials(config)
    bags = str(folder / "bags") if record else None
    thesis = replace(preset("thesis"), inference=config.inference)
    outcomes += run_trials(specs, config, "thesis", thesis, jobs, step("thesis"), bags, executor)
    if config.calibrate:
        cal_specs = plan_trials(
            config,
            seed=config.calibration_seed,
            subjects=config.calibration_subjects,
            trials=config.calibration_trials,
        )
        cal = run_trials(
            cal_specs, config, "calibration", thesis, jobs, step("calibration"), None, executor
        )
        samples = np.concatenate([o.samples for o in cal])
        d0, s0, auc = best_scales(samples[:, 2], samples[:, 3], samples[:, 4])
        (folder / "calibration.json").write_text(
            json.dumps(
                {
                    "seed": config.calibration_seed,
                    "trials": len(cal_specs),
                    "d0": d0,
                    "s0": s0,
                    "auc": auc,
                },
                indent=2,
            )
            + "\n"
        )
        calibrated = run_trials(
            specs,
            config,
            "calibrated",
            with_scales(thesis, d0, s0),
            jobs,
            step("calibrated"),
            bags,
            executor,
        )
        outcomes += calibrated
    if config.recommended:
        if recommended is None:
            recommended = replace(preset("recommended"), inference=config.recommended_inference)
        outcomes += run_trials(
            specs, config, "recommended", recommended, jobs, step("recommended"), bags, executor
        )
    floors = run_floors(specs, config, jobs, step("floor"), executor)
    for o in outcomes:
        if o.row["variant"] != "calibration":
            o.row["floor_path_m"] = floors.get((o.row["subject"], o.row["trial"]), "")
    write_trials(folder / "trials.csv", outcomes)
    if samples_format not in ("csv", "parquet"):
        raise ConfigError(f"samples_format must be csv or parquet, got {samples_format!r}")
    write_samples(folder / f"samples.{samples_format}", outcomes)
    return analyze(folder, figures=figures)
