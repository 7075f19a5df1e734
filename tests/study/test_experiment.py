"""A small study end to end: runs, writes its files, and aa analyze reruns it."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.experiment import run_experiment
from adaptive_autonomy.study.runner import TRIAL_COLUMNS

from ..conftest import require_or_skip

AA = Path(sys.executable).with_name("aa")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    for mod, extra in (("mujoco", "[sim]"), ("matplotlib", "[study]")):
        require_or_skip(
            importlib.util.find_spec(mod) is not None, f"{mod} is not installed ({extra})"
        )
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig(seed=11, subjects=2, trials=4, calibration_subjects=1, calibration_trials=4,
                      time_limit_s=14.0)  # fmt: skip
    summary = run_experiment(cfg, out, jobs=2)
    return out, summary


def test_files_and_schema(results):
    out, summary = results
    for name in ("trials.csv", "samples.csv", "summary.json", "report.html", "config.toml",
                 "calibration.json", "completion_time.png", "confidence.png",
                 "alpha_traces.png", "roc.png"):  # fmt: skip
        assert (out / name).exists(), name
    with (out / "trials.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(TRIAL_COLUMNS)
    assert len(rows) == 2 * 8  # thesis and calibrated variants, same 8 trials
    thesis = [r for r in rows if r["variant"] == "thesis"]
    calibrated = [r for r in rows if r["variant"] == "calibrated"]
    assert [(r["subject"], r["trial"], r["condition"], r["seed"]) for r in thesis] == [
        (r["subject"], r["trial"], r["condition"], r["seed"]) for r in calibrated
    ]
    for r in rows:
        assert r["q1_ease"] == "" and r["q2_quality"] == ""  # never invented
        assert r["operator"] == "simulated"
        assert 0.0 <= float(r["mean_alpha"]) <= 1.0
        if r["distractor"] == "1":
            assert r["bell_s"] != "" and r["distracted_path_m"] != ""
    html = (out / "report.html").read_text()
    assert "completion_time.png" in html and "Average confidence" in html
    assert set(summary["variants"]) == {"thesis", "calibrated"}
    assert summary["calibration"]["seed"] == 7


def test_analyze_reruns_the_statistics(results):
    out, summary = results
    (out / "summary.json").unlink()
    res = subprocess.run(
        [str(AA), "analyze", str(out), "--no-figures"], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    again = json.loads((out / "summary.json").read_text())
    assert (
        again["variants"]["thesis"]["mean_alpha"]
        == json.loads(json.dumps(summary))["variants"]["thesis"]["mean_alpha"]
    )
    bad = subprocess.run([str(AA), "analyze", str(out / "nowhere")], capture_output=True, text=True)
    assert bad.returncode == 2 and "trials.csv" in bad.stderr and "Traceback" not in bad.stderr


def test_same_config_same_results(results, tmp_path):
    _out, _ = results
    cfg = StudyConfig(seed=11, subjects=1, trials=2, calibrate=False, time_limit_s=14.0)
    a = run_experiment(cfg, tmp_path / "a", jobs=1, figures=False)
    b = run_experiment(cfg, tmp_path / "b", jobs=2, figures=False)
    assert (tmp_path / "a" / "trials.csv").read_text() == (
        tmp_path / "b" / "trials.csv"
    ).read_text()
    assert a == b
