"""A small study end to end: runs, writes its files, and aa analyze reruns it."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from adaptive_autonomy.errors import DataFormatError
from adaptive_autonomy.presets import preset
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.analysis import analyze, read_trials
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
    assert len(rows) == 3 * 8  # thesis, calibrated and recommended: the same 8 trials
    keys = {
        v: [
            (r["subject"], r["trial"], r["condition"], r["seed"]) for r in rows if r["variant"] == v
        ]
        for v in ("thesis", "calibrated", "recommended")
    }
    assert keys["thesis"] == keys["calibrated"] == keys["recommended"]
    for r in rows:
        assert r["q1_ease"] == "" and r["q2_quality"] == ""  # never invented
        assert r["operator"] == "simulated"
        assert 0.0 <= float(r["mean_alpha"]) <= 1.0
        if r["distractor"] == "1":
            assert r["bell_s"] != "" and r["distracted_path_m"] != ""
    html = (out / "report.html").read_text()
    assert "completion_time.png" in html and "Average confidence" in html
    assert "<h1>The thesis&#x27;s study, in silico</h1>" in html
    assert "after the bell in" in html and "had no bell" not in html
    # The safety goals come first, a column per variant, each goal's verdict in words.
    goals_at = html.index("Safe when distracted: the goals")
    assert goals_at < html.index("Variant: thesis")
    table = html[goals_at : html.index("</table>", goals_at)]
    assert "<th>recommended</th>" in table and "gripper path while distracted, I / D" in table
    met = summary["variants"]["recommended"]["safety_goals"]["met"]
    assert f"{met} of 9" in table
    assert table.count("met") >= 9 and "**" not in table
    assert set(summary["variants"]) == {"thesis", "calibrated", "recommended"}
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
    assert bad.returncode == 3 and "trials.csv" in bad.stderr and "Traceback" not in bad.stderr


def test_trials_can_be_recorded_and_replayed(tmp_path):
    require_or_skip(importlib.util.find_spec("rosbags") is not None, "rosbags is not installed")
    cfg = StudyConfig(seed=3, subjects=1, trials=2, calibrate=False, time_limit_s=10.0)
    run_experiment(cfg, tmp_path, jobs=1, figures=False, record=True)
    for variant, flags in (("thesis", ["--preset", "thesis"]), ("recommended", [])):
        bags = sorted((tmp_path / "bags" / variant).iterdir())
        assert [b.name for b in bags] == ["s01_t01", "s01_t02"]
        out = subprocess.run(
            [str(AA), "replay", str(bags[0]), "--strict", *flags], capture_output=True, text=True
        )
        assert out.returncode == 0 and "identical" in out.stdout, out.stdout


def test_same_config_same_results(results, tmp_path):
    _out, _ = results
    cfg = StudyConfig(seed=11, subjects=1, trials=2, calibrate=False, time_limit_s=14.0)
    a = run_experiment(cfg, tmp_path / "a", jobs=1, figures=False)
    b = run_experiment(cfg, tmp_path / "b", jobs=2, figures=False)
    assert (tmp_path / "a" / "trials.csv").read_text() == (
        tmp_path / "b" / "trials.csv"
    ).read_text()
    assert a == b


def test_the_recommended_variant_can_run_another_preset(tmp_path):
    # benchmarks/tune_preset.py tries other values this way: given the thesis preset, the
    # "recommended" variant's trials are the thesis variant's, field for field.
    cfg = StudyConfig(seed=11, subjects=1, trials=2, calibrate=False, time_limit_s=14.0)
    run_experiment(cfg, tmp_path, jobs=1, figures=False, recommended=preset("thesis"))
    rows = read_trials(tmp_path / "trials.csv")
    by = {v: [{**r, "variant": ""} for r in rows if r["variant"] == v]
          for v in ("thesis", "recommended")}  # fmt: skip
    assert len(by["thesis"]) == 2 and by["thesis"] == by["recommended"]


def test_an_earlier_versions_trials_csv_is_analysed_without_its_new_columns(results, tmp_path):
    """A lab's trials.csv written before a column was added (false_alarm_share, the floor,
    mode S's columns) still reads, with those columns empty; the core ones are needed."""
    from adaptive_autonomy.study.analysis import analyze

    out, summary = results
    with (out / "trials.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    dropped = ["false_alarm_share", "floor_path_m", "mean_auto_alpha", "prediction_accuracy"]
    old = tmp_path / "old"
    old.mkdir()
    with (old / "trials.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=[c for c in rows[0] if c not in dropped])
        w.writeheader()
        w.writerows({k: v for k, v in r.items() if k not in dropped} for r in rows)
    again = analyze(old, figures=False)
    assert again["lacking_columns"] == [c for c in TRIAL_COLUMNS if c in dropped]
    for v, got in again["variants"].items():  # what the dropped columns do not feed, equal
        assert got["completion_time"] == summary["variants"][v]["completion_time"]
        assert got["safety"] == summary["variants"][v]["safety"]
        assert got["safety_goals"]["floor_over_D"] is None
    (old / "trials.csv").write_text("variant,subject,trial\nthesis,1,1\n")
    with pytest.raises(DataFormatError, match=r"lacks columns \['condition', 'distractor'"):
        analyze(old, figures=False)
    done = subprocess.run([str(AA), "analyze", str(out), "--no-figures"], capture_output=True,
                          text=True, check=False)  # fmt: skip
    assert done.returncode == 0 and "lacks" not in done.stdout  # (today's file: nothing)


def test_analyze_uses_rank_tests_for_likert_answers(tmp_path):
    """A folder as the console's experiment mode will write it for people (no samples.csv)."""
    from adaptive_autonomy.study.analysis import analyze

    rows = []
    rng = __import__("numpy").random.default_rng(0)
    for k in range(24):
        cond = ("0D", "0I", "1D", "1I")[k % 4]
        row = {c: "" for c in TRIAL_COLUMNS}
        row.update(
            variant="people",
            operator="person",
            subject=1 + k // 12,
            trial=k + 1,
            condition=cond,
            distractor=cond[0],
            mode=cond[1],
            seed=k,
            success=1,
            completion_time_s=float(5 + rng.normal() + (3 if cond[1] == "I" else 0)),
            mean_alpha=float(0.9 - 0.3 * int(cond[0])),
            q1_ease=5 if cond[1] == "D" else 2,
            q2_quality=4 if cond[1] == "D" else 3,
        )
        rows.append(row)
    with (tmp_path / "trials.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TRIAL_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    summary = analyze(tmp_path, figures=False)
    people = summary["variants"]["people"]
    q1 = {(r["a"], r["b"]): r for r in people["q1_ease"]}
    assert q1[("0D", "0I")]["U"] == 36.0  # every D answer (5) above every I answer (2)
    assert q1[("0D", "0I")]["p_holm"] is not None
    assert "auc" not in people  # no per-sample data: no ROC


def test_aa_experiment_runs_from_the_command_line(tmp_path):
    out = subprocess.run(
        [str(AA), "experiment", "--out", str(tmp_path / "r"), "--subjects", "1", "--trials",
         "2", "--no-calibration", "--jobs", "1"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert "[thesis]" in out.stdout and "[recommended]" in out.stdout
    assert (tmp_path / "r" / "trials.csv").exists()


def test_recording_into_an_earlier_studys_bags_is_refused_before_any_trial(tmp_path, capsys):
    """--force writes over a study's files but keeps its recordings: --record into a
    folder whose bags/ holds some is one clear line, before any trial runs (before, the
    first trial failed on "a bag needs a new folder")."""
    from adaptive_autonomy.cli import main

    (tmp_path / "r" / "bags" / "thesis" / "s01_t01").mkdir(parents=True)
    code = main(["experiment", "--out", str(tmp_path / "r"), "--record", "--force",
                 "--subjects", "1", "--trials", "1", "--no-calibration"])  # fmt: skip
    assert code == 2
    assert "bags holds an earlier study's bags: move or remove it" in capsys.readouterr().err
    assert not (tmp_path / "r" / "config.toml").exists()


def test_the_report_speaks_in_words_and_shows_answers_when_there_are_some(results, tmp_path):
    """A results folder with questionnaire answers (as experiment mode writes them): the
    Likert box plot and tests appear; no raw field names, no dict repr."""
    import random

    from adaptive_autonomy.study.analysis import analyze

    out, _ = results
    with (out / "trials.csv").open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["variant"] == "thesis"]
    rng = random.Random(3)
    for r in rows:
        r["q1_ease"], r["q2_quality"] = str(rng.randint(2, 5)), str(rng.randint(1, 5))
    with (tmp_path / "trials.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(TRIAL_COLUMNS))
        w.writeheader()
        w.writerows(rows)
    summary = analyze(tmp_path)
    assert (tmp_path / "likert.png").stat().st_size > 1000
    html = (tmp_path / "report.html").read_text()
    assert "Questionnaire, Q1: ease" in html and "Mann-Whitney U" in html
    assert "likert.png" in html and "thesis Figure 5.3" in html
    for raw in ("p_welch_holm", "significant_thesis", "n_a<", "{'0D'", "cohens_d"):
        assert raw not in html, raw
    assert "p (Welch, Holm-adjusted over the six pairs)" in html
    assert summary["variants"]["thesis"]["q1_ease"][0]["a"] == "0D"
    # Two subjects are too few for the mixed model: it says so instead of fitting.
    assert "skipped" in summary["variants"]["thesis"]["mixed_model"]
    assert "Mixed model: not fitted" in html


def test_samples_as_parquet_give_the_same_analysis(tmp_path):
    pytest.importorskip("pyarrow")
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "mujoco is not installed")
    import numpy as np

    from adaptive_autonomy.study.analysis import read_samples

    cfg = StudyConfig(seed=5, subjects=1, trials=2, calibrate=False, time_limit_s=10.0)
    a = run_experiment(cfg, tmp_path / "csv", jobs=1, figures=False)
    b = run_experiment(cfg, tmp_path / "pq", jobs=1, figures=False, samples_format="parquet")
    assert (tmp_path / "pq" / "samples.parquet").exists()
    assert not (tmp_path / "pq" / "samples.csv").exists()
    sa, sb = (
        read_samples(tmp_path / "csv" / "samples.csv"),
        read_samples(tmp_path / "pq" / "samples.parquet"),
    )
    assert sa.keys() == sb.keys()
    for v in sa:
        for k in ("alpha", "distracted", "t"):
            np.testing.assert_array_equal(sa[v][k], sb[v][k])
        assert sa[v]["key"].tolist() == sb[v]["key"].tolist()
    assert a["variants"]["thesis"]["auc"] == b["variants"]["thesis"]["auc"]
    with pytest.raises(Exception, match="csv or parquet"):
        run_experiment(cfg, tmp_path / "x", samples_format="xlsx", figures=False)


def test_a_study_run_over_an_earlier_one_analyses_only_its_own_files(results, tmp_path):
    """aa experiment --force into an earlier study's folder: that study's samples.csv and
    calibration.json go first. Before, a parquet run over a csv one was analysed with the
    earlier samples.csv (read before samples.parquet) and reported its calibration."""
    pytest.importorskip("pyarrow")
    import shutil

    earlier, _ = results  # calibrated, samples.csv
    assert (earlier / "calibration.json").exists() and (earlier / "samples.csv").exists()
    folder = tmp_path / "over"
    shutil.copytree(earlier, folder)
    cfg = StudyConfig(seed=5, subjects=1, trials=2, calibrate=False, time_limit_s=10.0)
    over = run_experiment(cfg, folder, jobs=1, figures=False, samples_format="parquet")
    fresh = run_experiment(cfg, tmp_path / "fresh", jobs=1, figures=False,
                           samples_format="parquet")  # fmt: skip
    assert not (folder / "samples.csv").exists() and not (folder / "calibration.json").exists()
    assert "calibration" not in over
    assert over == fresh


def test_the_study_runs_at_the_sample_rate_it_is_given():
    """A headset of another rate: the operators sample at it, the link carries it, the
    pipeline's filters (in seconds) work on it; a rate out of range is refused."""
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed")
    from adaptive_autonomy.errors import ConfigError
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.study.runner import run_trial
    from adaptive_autonomy.trials.protocol import plan_trials

    rates = {}
    for hz in (60.0, 120.0):
        cfg = StudyConfig(subjects=1, trials=2, sample_rate_hz=hz, modes=("I",))
        out = run_trial(plan_trials(cfg)[0], cfg, "recommended", preset("recommended"))
        t = out.samples[:, 0]
        rates[hz] = (len(t) - 1) / (t[-1] - t[0])
        assert out.row["success"] in (0, 1) and 0.0 <= out.row["mean_alpha"] <= 1.0
    assert rates[60.0] == pytest.approx(60.0, rel=0.05)
    assert rates[120.0] == pytest.approx(120.0, rel=0.05)
    with pytest.raises(ConfigError, match="sample_rate_hz"):
        StudyConfig(sample_rate_hz=0.0)


def test_a_phase_makes_the_cell_before_its_workers_fork(monkeypatch):
    """On Linux the workers fork from the process that runs the study: it makes the cell
    first, so that each worker of each phase inherits it instead of making its own."""
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "mujoco is not installed")
    from adaptive_autonomy.study import runner
    from adaptive_autonomy.trials import plan_trials

    monkeypatch.setattr(runner, "_CELLS", {})
    cfg = StudyConfig(seed=11, subjects=1, trials=4, calibrate=False, time_limit_s=14.0)
    out = runner.run_trials(plan_trials(cfg), cfg, "thesis", preset("thesis"), jobs=2)
    assert len(out) == 4
    assert (1 in runner._CELLS) is sys.platform.startswith("linux")


def test_the_recommended_variant_takes_options_from_the_study_file_and_the_command_line(
    tmp_path, capsys
):
    """[recommended_inference] in the study TOML and ``--option`` on the command line
    change the recommended variant's inference (over the preset): its trials are those of
    that inference, not the preset's, and OUT/config.toml keeps it for aa view."""
    from dataclasses import replace

    from adaptive_autonomy.cli import main
    from adaptive_autonomy.config import InferenceConfig
    from adaptive_autonomy.study.runner import run_trials
    from adaptive_autonomy.trials.config import load_config
    from adaptive_autonomy.trials.protocol import plan_trials

    toml = tmp_path / "study.toml"
    toml.write_text(
        "[study]\nseed = 8\nsubjects = 1\ntrials = 2\ncalibrate = false\ntime_limit_s = 12.0\n"
        'distractor_probability = 1.0\nmodes = ["I"]\n\n[recommended_inference]\nrelease_s = 0.0\n'
    )
    out = tmp_path / "r"
    argv = ["experiment", "--config", str(toml), "--out", str(out), "--jobs", "1",
            "--option", "hold_s=0.0", "--option", "surface_z=null"]  # fmt: skip
    assert main(argv) == 0
    said = "[recommended] the recommended preset with release_s=0.0, hold_s=0.0, surface_z=None"
    assert said in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recommended_options"] == {"release_s": 0.0, "hold_s": 0.0, "surface_z": None}
    assert "the recommended preset with release_s = 0.0" in (out / "report.html").read_text()
    config = load_config(out / "config.toml")
    options = {"release_s": 0.0, "hold_s": 0.0, "surface_z": None}
    want = InferenceConfig.from_dict({**InferenceConfig.preset("recommended").to_dict(), **options})
    assert config.recommended_inference == want
    assert "surface_z = -inf" in (out / "config.toml").read_text()
    with (out / "samples.csv").open(newline="") as fh:
        recorded = [float(r["alpha"]) for r in csv.DictReader(fh) if r["variant"] == "recommended"]
    specs = plan_trials(config)
    ours = run_trials(specs, config, "recommended", replace(preset("recommended"), inference=want))
    plain = run_trials(specs, config, "recommended", preset("recommended"))
    assert recorded == [float(a) for o in ours for a in o.samples[:, 1]]
    assert recorded != [float(a) for o in plain for a in o.samples[:, 1]]
    assert main([*argv, "--force", "--option", "release_s=-1"]) == 2  # a clear error


def test_a_bad_recommended_inference_table_is_named():
    from adaptive_autonomy.errors import ConfigError
    from adaptive_autonomy.trials.config import config_from_dict

    with pytest.raises(ConfigError, match=r"\[recommended_inference\] unknown inference options"):
        config_from_dict({"recommended_inference": {"nope": 1}})
    with pytest.raises(ConfigError, match=r"\[recommended_inference\] release_s must be a"):
        config_from_dict({"recommended_inference": {"release_s": "slow"}})
    with pytest.raises(ConfigError, match=r"unknown \[study\] keys \['recommended_inference'\]"):
        config_from_dict({"study": {"recommended_inference": {}}})


def test_analyze_reads_a_folder_whose_config_toml_it_does_not_know(results, tmp_path):
    """aa analyze needs trials.csv only: a config.toml of another version (a table this
    one does not know) neither stops it nor makes up options."""
    import shutil

    out, summary = results
    other = tmp_path / "other"
    shutil.copytree(out, other)
    (other / "config.toml").write_text("[later_table]\nx = 1\n")
    again = analyze(other, figures=False)
    assert "recommended_options" not in again
    assert again["variants"] == summary["variants"]


def test_analyze_without_the_samples_keeps_the_figures_read_from_them(results, tmp_path, capsys):
    """A results folder stored without samples.csv (as docs/results keeps them): aa
    analyze would write a summary without the AUC, the drop and the false alarms over
    the one that has them. It refuses (exit 3, the summary untouched) unless --force,
    and says what is left out whenever it runs without samples."""
    import shutil

    from adaptive_autonomy.cli import main

    out, _ = results
    folder = tmp_path / "stored"
    folder.mkdir()
    for name in ("trials.csv", "summary.json"):
        shutil.copy(out / name, folder / name)
    before = (folder / "summary.json").read_text()
    assert main(["analyze", str(folder), "--no-figures"]) == 3
    err = capsys.readouterr().err
    assert "has no samples.csv or samples.parquet" in err and "--force" in err
    assert (folder / "summary.json").read_text() == before
    assert main(["analyze", str(folder), "--no-figures", "--force"]) == 0
    said = capsys.readouterr().out
    assert "the figures read from per-sample alpha" in said and "are left out" in said
    after = json.loads((folder / "summary.json").read_text())
    assert after["variants"]["recommended"].get("auc") is None
    # With the samples there, nothing is refused or said.
    shutil.copy(out / "samples.csv", folder / "samples.csv")
    assert main(["analyze", str(folder), "--no-figures"]) == 0
    assert "left out" not in capsys.readouterr().out
    assert json.loads((folder / "summary.json").read_text())["variants"]["recommended"]["auc"]
