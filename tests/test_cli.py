from __future__ import annotations

import io
import subprocess
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np

from adaptive_autonomy import infer_batch
from adaptive_autonomy.cli import main
from adaptive_autonomy.demo import run_demo
from adaptive_autonomy.samples_io import SAMPLE_COLUMNS, read_estimates, write_samples
from adaptive_autonomy.synthetic import synthetic_session

AA = Path(sys.executable).with_name("aa")


def _aa(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(AA), *args], capture_output=True, text=True, timeout=120)


def test_help_says_what_the_commands_do():
    out = _aa("--help")
    assert out.returncode == 0
    assert "infer" in out.stdout and "demo" in out.stdout
    out = _aa("infer", "--help")
    assert out.returncode == 0
    for word in ("head_qw", "--window", "--distance-scale", "--sigma-scale", "--rays", "-o"):
        assert word in out.stdout


def test_infer_round_trip(tmp_path):
    s = synthetic_session(seed=2, focused_s=1.0, distracted_s=1.0).samples
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    write_samples(src, s)
    from adaptive_autonomy import InferenceConfig

    args = (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    flags = ("--preset", "thesis", "--rays", "--distance-scale", "0.1")
    out = _aa("infer", str(src), "-o", str(dst), *flags)
    assert out.returncode == 0, out.stderr
    assert f"{len(s)} samples" in out.stdout
    back = read_estimates(dst)
    want = infer_batch(*args, InferenceConfig(rays=True, distance_scale=0.1))
    np.testing.assert_array_equal(back["alpha"], want.alpha)
    np.testing.assert_array_equal(back["target_x"], want.target[:, 0])
    # Without --preset: the recommended preset, as every driver has it.
    assert _aa("infer", str(src), "-o", str(dst)).returncode == 0
    want = infer_batch(*args, InferenceConfig.preset("recommended"))
    np.testing.assert_array_equal(read_estimates(dst)["alpha"], want.alpha)


def test_any_inference_option_by_name(tmp_path):
    """``--option NAME=VALUE`` sets an option that has no flag of its own; the named
    flags win over it; a bad name or item is one clear line and exit 2."""
    from dataclasses import replace

    from adaptive_autonomy import InferenceConfig

    s = synthetic_session(seed=5, focused_s=2.0, distracted_s=2.0).samples
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    write_samples(src, s)
    args = (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    opts = ("--option", "release_s=0.05", "--option", "gaze_lead_noise=2", "--window", "0.2")
    out = _aa("infer", str(src), "-o", str(dst), *opts, "--option", "window_s=0.9")
    assert out.returncode == 0, out.stderr
    cfg = replace(
        InferenceConfig.preset("recommended"), release_s=0.05, gaze_lead_noise=2.0, window_s=0.2
    )
    want = infer_batch(*args, cfg)
    np.testing.assert_array_equal(read_estimates(dst)["alpha"], want.alpha)
    assert not np.array_equal(
        want.alpha, infer_batch(*args, InferenceConfig.preset("recommended")).alpha
    )
    for bad, said in (
        ("nope=1", "nope"),
        ("release_s", "NAME=VALUE"),
        ("release_s=-1", "release_s"),
    ):
        out = _aa("infer", str(src), "-o", str(tmp_path / "x.csv"), "--option", bad)
        assert out.returncode == 2 and said in out.stderr and "Traceback" not in out.stderr, bad
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_malformed_csv_gives_line_and_column_and_exit_3(tmp_path):
    src = tmp_path / "bad.csv"
    good = ["0.1"] * 15
    bad = list(good)
    bad[SAMPLE_COLUMNS.index("head_qx")] = "oops"
    src.write_text("\n".join(",".join(r) for r in (SAMPLE_COLUMNS, good, bad)) + "\n")
    out = _aa("infer", str(src), "-o", str(tmp_path / "o.csv"))
    assert out.returncode == 3  # data
    assert "line 3" in out.stderr and "column 'head_qx'" in out.stderr and "'oops'" in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "o.csv").exists()


def test_a_missing_file_exits_3_and_a_bad_option_2(tmp_path):
    out = _aa("infer", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "o.csv"))
    assert out.returncode == 3 and "Traceback" not in out.stderr and "nope.csv" in out.stderr
    out = _aa("infer", str(tmp_path / "nope.csv"), "-o", "x.csv", "--window", "-1")
    assert out.returncode == 2 and "window_s must be finite and > 0" in out.stderr
    assert main([]) == 2


def test_an_error_names_the_input_once(tmp_path):
    from adaptive_autonomy.transport.record import BagRecorder

    bag = tmp_path / "empty_bag"
    BagRecorder(bag).close()  # a bag without a sample
    out = _aa("infer", str(bag), "-o", str(tmp_path / "e.csv"))
    assert out.returncode == 3, out.stderr
    assert out.stderr.count(str(bag)) == 1, out.stderr
    assert out.stderr.startswith(f"aa infer: error: {bag}: needs /vr_rig/head_pose")


def test_a_study_of_no_subjects_or_trials_is_refused_not_run_as_the_default(tmp_path):
    # (0 once read as "not given", and the default study of 120 trials ran)
    for flag, value in (("--subjects", "0"), ("--trials", "-2")):
        out = _aa("experiment", flag, value, "--out", str(tmp_path / "r"))
        assert out.returncode == 2 and f"argument {flag}: must be > 0" in out.stderr
    assert not (tmp_path / "r").exists()


def test_a_negative_seed_is_one_line_not_numpys_traceback(tmp_path):
    for argv in (["demo", "--seed", "-1"], ["sim", "--seed", "-1"]):
        out = _aa(*argv)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        assert "argument --seed: a seed is a whole number >= 0, got -1" in out.stderr
    config = tmp_path / "study.toml"
    config.write_text("[study]\nseed = -3\n")
    out = _aa("experiment", "--config", str(config), "--out", str(tmp_path / "r"))
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "seed must be an int >= 0, got -3" in out.stderr
    assert not (tmp_path / "r").exists()


def test_sim_refuses_an_image_too_large_before_it_runs_the_episode(tmp_path):
    import importlib.util

    from .conftest import require_or_skip

    require_or_skip(
        importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed ([sim])"
    )
    out = _aa("sim", "--render", str(tmp_path / "x.png"), "--width", "100000")
    assert out.returncode == 2 and "image size must be within 1280x960" in out.stderr
    assert "success after" not in out.stdout and not (tmp_path / "x.png").exists()


def test_demo_shows_the_readout_and_separates_focus_from_distraction():
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["demo", "--fast"]) == 0
    text = buf.getvalue()
    assert "alpha" in text and "sigma_n=" in text and "mean alpha" in text
    result = run_demo(speed=0.0, out=io.StringIO())
    assert result["calibrated_focused"] > 0.8 > 0.2 > result["calibrated_distracted"]
    assert result["thesis_distracted"] < result["thesis_focused"]


def test_sim_runs_a_scripted_reach_and_writes_its_png(tmp_path):
    import importlib.util

    from .conftest import require_or_skip

    require_or_skip(
        importlib.util.find_spec("mujoco") is not None, "MuJoCo is not installed ([sim])"
    )
    png = tmp_path / "out" / "sim.png"
    out = _aa(
        "sim",
        "--mode",
        "I",
        "--seconds",
        "6",
        "--seed",
        "2",
        "--render",
        str(png),
        "--width",
        "200",
        "--height",
        "150",
    )
    assert out.returncode == 0, out.stderr
    assert "success after" in out.stdout and "gripper path" in out.stdout
    from adaptive_autonomy.sim.render import decode_png

    img = decode_png(png.read_bytes())
    assert img.shape == (150, 200, 3) and img.std() > 10
    bad = _aa("sim", "--mode", "X")
    assert bad.returncode == 2 and "valid modes" in bad.stderr and "Traceback" not in bad.stderr


def test_a_missing_extra_gives_an_install_hint(monkeypatch, capsys):
    import builtins

    real_import = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ModuleNotFoundError("No module named 'rosbags'", name="rosbags")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    assert main(["replay", "nowhere.bag"]) == 4  # the environment: a missing extra
    err = capsys.readouterr().err
    assert "adaptive-autonomy[record]" in err and "Traceback" not in err


def test_progress_off_a_terminal_prints_periodic_lines_with_an_eta():
    import io

    from adaptive_autonomy.cli.common import StageProgress

    out = io.StringIO()  # not a terminal
    p = StageProgress(every_s=0.0, stream=out)
    for k in range(1, 5):
        p("thesis", k, 4)
    p("floor", 1, 1)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("thesis: 1/4 trials, ") and "ETA" in lines[0]
    assert lines[3].startswith("thesis: 4/4 trials, ") and "ETA" not in lines[3]
    assert lines[-1].startswith("floor: 1/1 trials")
    quiet = io.StringIO()
    q = StageProgress(every_s=3600.0, stream=quiet)
    for k in range(1, 101):
        q("thesis", k, 100)
    assert len(quiet.getvalue().splitlines()) == 2  # the first, and the end of the stage


def test_progress_writes_to_stderr_as_it_is_when_it_prints(monkeypatch):
    """The CLI's one progress object outlives any replacement of sys.stderr (pytest's
    capture, a notebook's): it writes to the stderr of the moment, not to the one it
    was made with, which may be closed by then ("I/O operation on closed file")."""
    import io
    import sys

    from adaptive_autonomy.cli.common import StageProgress

    first = io.StringIO()
    monkeypatch.setattr(sys, "stderr", first)
    p = StageProgress(every_s=0.0)
    first.close()
    second = io.StringIO()
    monkeypatch.setattr(sys, "stderr", second)
    p("thesis", 1, 1)
    assert second.getvalue().startswith("thesis: 1/1 trials")


def test_progress_counts_its_rate_from_the_stage_start(monkeypatch):
    """Trials that arrive in chunks (two at once) are not read as an instant: the rate
    counts from the call with done 0, which ``ordered`` makes before the first job."""
    import io

    from adaptive_autonomy.cli import common
    from adaptive_autonomy.study.executors import LocalExecutor, ordered

    clock = iter([0.0, 2.0, 2.0])  # the start, then both trials of one chunk at 2 s
    monkeypatch.setattr(common.time, "monotonic", lambda: next(clock))
    out = io.StringIO()
    p = common.StageProgress(every_s=0.0, stream=out)
    got = ordered(LocalExecutor(1, chunk=2), abs, [-1, -2], lambda d, n: p("thesis", d, n))
    assert got == [1, 2]
    lines = out.getvalue().splitlines()
    assert lines == ["thesis: 1/2 trials, 2 s, 0.50 trials/s, ETA 2 s",
                     "thesis: 2/2 trials, 2 s, 1.00 trials/s"]  # fmt: skip


def test_the_demo_line_fits_the_terminal():
    from adaptive_autonomy.demo import readout

    for columns in (60, 80, 100, 120, 200):
        line = readout(3.21, "distracted", 0.5, 0.25, 0.123, 0.045, columns)
        assert len(line) <= max(columns - 1, 57), (columns, len(line), line)
        assert "alpha 0.50" in line and "alpha* 0.25" in line
    assert "sigma_n" in readout(3.21, "focused", 1.0, 1.0, 0.1, 0.01, 120)


def test_a_reader_that_goes_away_ends_aa_quietly(tmp_path):
    """``aa ... | head``: when stdout's reader closes, aa stops with 141 and no
    traceback (its output here is well past a pipe's buffer)."""
    spec = tmp_path / "many.toml"
    seeds = ", ".join(str(s) for s in range(3000))
    spec.write_text(f"[base.study]\nsubjects = 1\ntrials = 1\n[grid]\nseed = [{seeds}]\n")
    with subprocess.Popen(
        [str(AA), "sweep", str(spec), "--out", str(tmp_path / "out"), "--dry-run"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    ) as proc:  # fmt: skip
        assert proc.stdout is not None and proc.stderr is not None
        assert proc.stdout.readline().startswith(b"aa sweep: 3000 points, 3000 trials")
        proc.stdout.close()
        err = proc.stderr.read().decode()
        assert proc.wait(timeout=120) == 141, err
    assert err == ""


def test_the_zenoh_distro_and_domain_come_from_the_flags_then_the_ros_environment(monkeypatch):
    import argparse

    import pytest

    from adaptive_autonomy.cli.common import distro_of, domain_of
    from adaptive_autonomy.errors import ConfigError

    none = argparse.Namespace(ros_distro=None, domain=None)
    for env, want in (
        ("humble", "humble"),
        ("Kilted", "kilted"),
        ("noetic", "jazzy"),
        ("", "jazzy"),
    ):
        monkeypatch.setenv("ROS_DISTRO", env)
        assert distro_of(none) == want
    assert distro_of(argparse.Namespace(ros_distro="iron")) == "iron"
    monkeypatch.delenv("ROS_DISTRO")
    assert distro_of(none) == "jazzy"
    monkeypatch.setenv("ROS_DOMAIN_ID", " 42 ")
    assert domain_of(none) == 42
    assert domain_of(argparse.Namespace(domain=3)) == 3
    monkeypatch.setenv("ROS_DOMAIN_ID", "")
    assert domain_of(none) == 0
    monkeypatch.setenv("ROS_DOMAIN_ID", "999")
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID"):
        domain_of(none)


def test_the_study_summary_names_each_kinds_goals_met(capsys):
    """aa experiment's last lines: per variant the goals, then per operator kind how many
    it meets, so that a kind the method fails shows without opening the report (the
    stored seed-2020 study of docs/study.md)."""
    import json
    from pathlib import Path

    from adaptive_autonomy.cli.experiment import print_summary

    root = Path(__file__).resolve().parents[1]
    summary = json.loads((root / "docs/results/seed-2020/summary.json").read_text())
    print_summary(summary)
    lines = [x for x in capsys.readouterr().out.splitlines() if "by operator kind" in x]
    assert len(lines) == len(summary["variants"])
    kinds = summary["variants"]["recommended"]["safety_goals_by_kind"]
    for kind, g in kinds.items():
        assert f"{kind} {g['met']}/{g['of']}" in lines[-1]


def test_a_folder_that_is_no_bag_is_named_as_such_by_every_command_that_reads_bags(tmp_path):
    """rosbags said "Expected metadata file ... does not exist" of any folder."""
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "a.txt").write_text("not a bag")
    for argv in (["infer", str(folder), "-o", str(tmp_path / "o.csv")],
                 ["replay", str(folder)], ["sim", "--trace", str(folder)]):  # fmt: skip
        out = _aa(*argv)
        assert out.returncode == 3 and "Traceback" not in out.stderr, (argv, out.stderr)
        assert f"{folder}: a folder that is no bag: a ROS 2 bag is a folder with metadata.yaml" in (
            out.stderr
        ), (argv, out.stderr)
