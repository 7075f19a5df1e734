"""``aa view``: a results trial run again and a bag, as Rerun recordings read back with
rerun's own reader; and the project's bags opened by Foxglove's reader library."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import require_or_skip

AA = Path(sys.executable).with_name("aa")


def _rerun():
    require_or_skip(importlib.util.find_spec("rerun") is not None,
                    "rerun-sdk is not installed ([view])")  # fmt: skip
    import rerun as rr

    return rr


def _entities(rrd: Path) -> dict[str, list]:
    """Every entity of a recording and its chunks, by rerun's own reader."""
    rr = _rerun()
    out: dict[str, list] = {}
    for c in rr.chunk.RrdReader(rrd).stream().to_chunks():
        out.setdefault(c.entity_path, []).append(c)
    return out


def _column(chunks: list, name: str) -> list:
    vals = []
    for c in chunks:
        b = c.to_record_batch()
        col = next(n for n in b.schema.names if n.endswith(name))
        vals += b.column(b.schema.names.index(col)).to_pylist()
    return vals


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "mujoco is not installed")
    from adaptive_autonomy.study import StudyConfig
    from adaptive_autonomy.study.experiment import run_experiment

    out = tmp_path_factory.mktemp("view") / "results"
    cfg = StudyConfig(seed=8, subjects=1, trials=2, calibrate=False, time_limit_s=12.0)
    run_experiment(cfg, out, jobs=1, figures=False)
    return out


def test_a_results_trial_runs_again_into_a_recording_rerun_reads(results, tmp_path):
    _rerun()
    rrd = tmp_path / "t.rrd"
    res = subprocess.run([str(AA), "view", str(results), "--trial", "1-2", "-o", str(rrd)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "as in" in res.stdout
    ents = _entities(rrd)
    for e in ("/world/head", "/world/proxy", "/world/targets/inferred", "/world/targets/rubber",
              "/plots/alpha", "/plots/speed", "/world/cell/cup"):  # fmt: skip
        assert e in ents, (e, sorted(ents))
    bodies = [e for e in ents if e.startswith("/world/cell/") and e.count("/") == 3]
    assert len(bodies) >= 8  # the arm's links, the fingers, the cup, the table
    # Alpha on the timeline is the trial's own: samples.csv's, sample for sample.
    with (results / "samples.csv").open(newline="") as fh:
        key = ("recommended", "1", "2")
        want = [float(r["alpha"]) for r in csv.DictReader(fh)
                if (r["variant"], r["subject"], r["trial"]) == key]  # fmt: skip
    got = [v[0] for v in _column(ents["/plots/alpha"], "scalars")]
    assert len(want) > 10
    assert got == want


def test_a_rerun_that_differs_from_trials_csv_is_refused(results, tmp_path):
    _rerun()
    import shutil

    other = tmp_path / "other"
    shutil.copytree(results, other)
    with (other / "trials.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        if (r["variant"], r["subject"], r["trial"]) == ("recommended", "1", "1"):
            r["completion_time_s"] = "1.234"
    with (other / "trials.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    res = subprocess.run([str(AA), "view", str(other), "--trial", "1-1", "-o",
                          str(tmp_path / "x.rrd")], capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 3 and "differs" in res.stderr and "Traceback" not in res.stderr
    bad = subprocess.run([str(AA), "view", str(results), "-o", str(tmp_path / "y.rrd")],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "--trial" in bad.stderr


def test_a_trial_of_a_recommended_variant_with_options_runs_again_with_them(tmp_path):
    """A study whose recommended variant ran with options of its own ([recommended_inference]
    or ``aa experiment --option``): aa view runs the trial again with those, from the
    folder's config.toml, and its alpha is the trial's, sample for sample (with the bare
    preset it was not: before, aa view took the preset)."""
    _rerun()
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "mujoco is not installed")
    from adaptive_autonomy.config import InferenceConfig
    from adaptive_autonomy.study import StudyConfig
    from adaptive_autonomy.study.experiment import run_experiment

    rec = InferenceConfig.from_dict(
        {**InferenceConfig.preset("recommended").to_dict(), "release_s": 0.0, "hold_s": 0.0}
    )
    cfg = StudyConfig(seed=8, subjects=1, trials=1, calibrate=False, time_limit_s=12.0,
                      distractor_probability=1.0, modes=("I",),
                      recommended_inference=rec)  # fmt: skip
    results = tmp_path / "results"
    run_experiment(cfg, results, jobs=1, figures=False)
    rrd = tmp_path / "t.rrd"
    res = subprocess.run([str(AA), "view", str(results), "--trial", "1-1", "-o", str(rrd)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    with (results / "samples.csv").open(newline="") as fh:
        want = [float(r["alpha"]) for r in csv.DictReader(fh) if r["variant"] == "recommended"]
    got = [v[0] for v in _column(_entities(rrd)["/plots/alpha"], "scalars")]
    assert len(want) > 10 and got == want


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    require_or_skip(importlib.util.find_spec("mujoco") is not None, "mujoco is not installed")
    path = tmp_path_factory.mktemp("bag") / "session"
    out = subprocess.run([str(AA), "sim", "--mode", "I", "--seconds", "3", "--record", str(path)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    return path


def test_a_bag_becomes_a_recording_rerun_reads(bag, tmp_path):
    _rerun()
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import read_messages

    alphas = [float(m.data) for t, _, m in read_messages(bag) if t == topics.USER_ALPHA]
    rrd = tmp_path / "b.rrd"
    res = subprocess.run([str(AA), "view", str(bag), "-o", str(rrd)], capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    ents = _entities(rrd)
    for e in ("/world/head", "/world/proxy", "/world/gripper", "/plots/alpha", "/plots/speed"):
        assert e in ents, (e, sorted(ents))
    assert [v[0] for v in _column(ents["/plots/alpha"], "scalars")] == alphas


def test_foxglove_s_reader_library_opens_the_bags(bag):
    """mcap-ros2-support (Foxglove's ROS 2 decoder for MCAP) reads every message of a
    project bag with the schemas the bag carries."""
    require_or_skip(importlib.util.find_spec("mcap_ros2") is not None,
                    "mcap-ros2-support is not installed (test extra)")  # fmt: skip
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import read_messages

    mcap = next(Path(bag).glob("*.mcap"))
    ours = [(t, m) for t, _, m in read_messages(bag)]
    with mcap.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        theirs = [(ch.topic, msg) for _, ch, _, msg in reader.iter_decoded_messages()]
    assert len(theirs) == len(ours) > 100
    head = [m for t, m in theirs if t == topics.HEAD]
    mine = [m for t, m in ours if t == topics.HEAD]
    assert len(head) == len(mine)
    assert [m.pose.position.x for m in head] == [m.pose.position.x for m in mine]
    alpha = [m.data for t, m in theirs if t == topics.USER_ALPHA]
    assert alpha == [m.data for t, m in ours if t == topics.USER_ALPHA]


def test_a_folder_of_recordings_says_what_it_is(tmp_path):
    """aa sim --trace --out writes no config.toml: the folder's trials cannot be run
    again from a plan, and aa view says so, naming the recording."""
    from adaptive_autonomy.errors import DataFormatError
    from adaptive_autonomy.study.view import view_trial
    from adaptive_autonomy.trials.meter import TRIAL_COLUMNS

    with (tmp_path / "trials.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TRIAL_COLUMNS)
        w.writeheader()
        w.writerow({**{c: "" for c in TRIAL_COLUMNS}, "variant": "recommended",
                    "operator": "recordings/a.csv", "subject": 1, "trial": 1})  # fmt: skip
    with pytest.raises(DataFormatError, match=r"operator is recordings/a\.csv: a folder of aa sim"):
        view_trial(tmp_path, 1, 1, "recommended", tmp_path / "out.rrd")
    with pytest.raises(DataFormatError, match=r"not a folder of aa experiment$"):
        view_trial(tmp_path, 2, 1, "recommended", tmp_path / "out.rrd")


def test_a_folder_that_is_neither_a_bag_nor_results_says_so(tmp_path, capsys):
    from adaptive_autonomy.cli import main

    (tmp_path / "notes.txt").write_text("not a bag")
    assert main(["view", str(tmp_path), "-o", str(tmp_path / "x.rrd")]) == 3
    err = capsys.readouterr().err
    assert "is neither a bag (a ROS 2 bag folder holds metadata.yaml" in err
    assert "nor a results folder (trials.csv)" in err and not (tmp_path / "x.rrd").exists()
