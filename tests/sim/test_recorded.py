"""A recorded operator in the real MuJoCo cell: a recording of an open-loop operator
replays its live episode exactly, a bag's cup comes with it, and ``aa sim --trace``
measures each mode's path while a labelled operator looks away against D's and the
floor's."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from adaptive_autonomy.operators.recorded import RecordedOperator, from_arrays
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.samples_io import SAMPLE_COLUMNS
from adaptive_autonomy.sim import Cell
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.trials.protocol import plan_trials
from adaptive_autonomy.trials.session import Session, SessionConfig


class Taped:
    """An operator whose samples are kept as it makes them (the gripper button off: a
    recording of the thesis's topics has none)."""

    def __init__(self, operator: Any):
        self.operator, self.made = operator, []

    def reset(self, robot: Any, rng: Any) -> None:
        self.operator.reset(robot, rng)

    def sample(self, t: float, robot: Any) -> Any:
        s = replace(self.operator.sample(t, robot), gripper_closed=False)
        self.made.append(s)
        return s

    def distraction_interval(self) -> Any:
        return self.operator.distraction_interval()


def _recording(made: list, away: tuple[float, float] | None = None) -> Any:
    col = lambda f: np.array([f(s) for s in made])  # noqa: E731
    label = None if away is None else col(lambda s: away[0] <= s.t < away[1])
    return from_arrays(col(lambda s: s.t), col(lambda s: s.head.position),
                       col(lambda s: s.head.wxyz), col(lambda s: s.proxy.position),
                       col(lambda s: s.proxy.wxyz), label)  # fmt: skip


def _drawn_cup(cell: Cell, seed: int) -> tuple[float, float]:
    """Where the session's seed puts the cup (its first stream)."""
    cell.reset(np.random.default_rng(np.random.SeedSequence(seed).spawn(5)[0]))
    x, y, _ = cell.cup_pose().position.tolist()
    return x, y


@pytest.mark.parametrize("mode", ["D", "I"])
def test_a_recording_replays_its_open_loop_episode_exactly(mode: str) -> None:
    cell = Cell()
    cfg = SessionConfig.from_preset("recommended", mode=mode, seconds=6, trace=True)
    live = Taped(ScriptedReach())
    first = Session(cell, live, cfg).run(seed=4)
    again = Session(cell, RecordedOperator(_recording(live.made)),
                    replace(cfg, cup=_drawn_cup(cell, 4))).run(seed=4)  # fmt: skip
    assert first.success and again.success
    assert again.time_s == first.time_s and again.path_length_m == first.path_length_m
    assert np.array_equal(again.trace.ticks.tcp, first.trace.ticks.tcp)
    # Somewhere else the same recording does not succeed the same way: the cup counts.
    x, y = _drawn_cup(cell, 4)
    other = Session(cell, RecordedOperator(_recording(live.made)),
                    replace(cfg, cup=(x, y + 0.3))).run(seed=4)  # fmt: skip
    assert not other.success


def _aa(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "adaptive_autonomy", *args], cwd=cwd,
                          capture_output=True, text=True, env=env, timeout=600)  # fmt: skip


def test_a_bag_is_replayed_with_its_cup(tmp_path: Path) -> None:
    live = _aa("sim", "--mode", "D", "--seconds", "6", "--seed", "5", "--record", "bag",
               cwd=tmp_path)  # fmt: skip
    assert live.returncode == 0, live.stderr
    out = _aa("sim", "--trace", "bag", "--mode", "D", "--seed", "5", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    x, y = _drawn_cup(Cell(), 5)
    assert f"cup at ({x:.3f}, {y:.3f}) m (the recording's)" in out.stdout, out.stdout
    assert "mode D, seed 5: success after" in out.stdout
    # The same bag written as ROS 1 writes it (the thesis's rig was ROS 1) plays the same.
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts1 = get_typestore(Stores.ROS1_NOETIC)
    with AnyReader([tmp_path / "bag"]) as reader, Writer(tmp_path / "s.bag") as writer:
        conns = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=ts1)
                 for c in reader.connections}  # fmt: skip
        for c, stamp, raw in reader.messages():
            writer.write(conns[c.topic], stamp, reader.typestore.cdr_to_ros1(raw, c.msgtype))
    ros1 = _aa("sim", "--trace", "s.bag", "--mode", "D", "--seed", "5", cwd=tmp_path)
    assert ros1.returncode == 0, ros1.stderr
    assert ros1.stdout.replace("trace s.bag", "trace bag") == out.stdout


def _moving_away_trace(path: Path) -> tuple[float, float]:
    """A study operator whose hand runs on while it looks away (the dangerous case),
    taped in a D trial and written as a samples CSV with a 0/1 "distracted" column;
    returns its cup."""
    kind = "MovingAwayOperator"
    spec = next(s for s in plan_trials(StudyConfig()) if s.distraction is not None
                and s.mode == "D" and type(s.operator()).__name__ == kind)  # fmt: skip
    cell = Cell()
    taped = Taped(spec.operator())
    Session(cell, taped, SessionConfig(mode="D", seconds=20)).run(seed=spec.seed)
    a, b = taped.distraction_interval()
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*SAMPLE_COLUMNS, "distracted"])
        for s in taped.made:
            w.writerow([repr(s.t), *map(repr, s.head.position.tolist()),
                        *map(repr, s.head.wxyz.tolist()), *map(repr, s.proxy.position.tolist()),
                        *map(repr, s.proxy.wxyz.tolist()), int(a <= s.t < b)])  # fmt: skip
    return _drawn_cup(cell, spec.seed)


def test_aa_sim_trace_measures_each_modes_path_while_away(tmp_path: Path) -> None:
    cup = _moving_away_trace(tmp_path / "away.csv")
    out = _aa("sim", "--trace", "away.csv", "--label", "distracted", "--mode", "D,I,S",
              "--cup", f"{cup[0]},{cup[1]}", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    paths = {
        name: float(m)
        for name, m in re.findall(r"^    (floor|mode [DIS])\b.*?(\d+\.\d+) m", out.stdout, re.M)
    }
    assert set(paths) == {"floor", "mode D", "mode I", "mode S"}, out.stdout
    # The hand runs on: D follows it; the recommended preset stops the arm in I and S.
    assert paths["mode D"] > 0.05
    assert paths["floor"] <= paths["mode D"]
    assert paths["mode I"] < 0.5 * paths["mode D"] and paths["mode S"] < 0.5 * paths["mode D"]
    assert "looks away" in out.stdout and "(--cup)" in out.stdout
    assert "warning" not in out.stderr, out.stderr
    # Read along the wrong axis (as a WebXR recording is, looking along -z), the rays
    # never meet and alpha stays low, silently but for the warning that names the axis.
    wrong = _aa("sim", "--trace", "away.csv", "--mode", "D", "--forward-axis=-z",
                "--cup", f"{cup[0]},{cup[1]}", cwd=tmp_path)  # fmt: skip
    assert wrong.returncode == 0, wrong.stderr
    assert "aa sim: warning: away.csv: the head's forward axis points a median" in wrong.stderr
    assert "its +x axis" in wrong.stderr, wrong.stderr
    # The thesis's preset does not stop it: I travels as D does or more.
    thesis = _aa("sim", "--trace", "away.csv", "--label", "distracted", "--mode", "D,I",
                 "--cup", f"{cup[0]},{cup[1]}", "--preset", "thesis", cwd=tmp_path)  # fmt: skip
    got = dict(re.findall(r"^    (mode [DI])\b.*?(\d+\.\d+) m", thesis.stdout, re.M))
    assert float(got["mode I"]) > 0.8 * float(got["mode D"]), thesis.stdout


def test_recordings_with_out_make_a_study_that_aa_analyze_reads(tmp_path: Path) -> None:
    """A labelled recording and a bag of a focused reach, in D, I and S: trials.csv and
    samples.csv as a study's, the goals computed from them, and aa analyze agrees."""
    import json

    _moving_away_trace(tmp_path / "away.csv")
    live = _aa("sim", "--mode", "D", "--seconds", "6", "--seed", "5", "--record", "bag",
               cwd=tmp_path)  # fmt: skip
    assert live.returncode == 0, live.stderr
    out = _aa("sim", "--trace", "away.csv", "bag", "--label", "distracted", "--mode", "D,I,S",
              "--out", "study", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "safety goals" in out.stdout and "wrote study/" in out.stdout
    with (tmp_path / "study" / "trials.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["subject"], r["trial"], r["condition"]) for r in rows] == [
        ("1", "1", "1D"), ("1", "2", "1I"), ("1", "3", "1S"),
        ("2", "1", "0D"), ("2", "2", "0I"), ("2", "3", "0S")]  # fmt: skip
    assert {r["variant"] for r in rows} == {"recommended"}
    assert {r["operator_kind"] for r in rows} == {"recorded"}
    away = [r for r in rows if r["distractor"] == "1"]
    assert len({r["floor_path_m"] for r in away}) == 1 and float(away[0]["floor_path_m"]) > 0
    assert float(away[1]["distracted_path_m"]) < 0.5 * float(away[0]["distracted_path_m"])
    assert all(r["false_alarm_share"] != "" for r in rows if r["distractor"] == "0")
    summary = json.loads((tmp_path / "study" / "summary.json").read_text())
    goals = summary["variants"]["recommended"]["safety_goals"]["goals"]
    assert goals["path_I_over_D"]["value"] == pytest.approx(
        float(away[1]["distracted_path_m"]) / float(away[0]["distracted_path_m"]))  # fmt: skip
    assert 0.5 < goals["auc"]["value"] <= 1.0
    report = (tmp_path / "study" / "report.html").read_text()
    assert "<h1>Recorded operators, played in the simulated cell</h1>" in report
    assert "in silico" not in report and "open loop" in report
    assert "after the bell" not in report and "1I trials had no bell" in report
    again = _aa("analyze", "study", "--no-figures", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "safety goals" in again.stdout
    # Two worker processes give the same trials, in the same order. (Into a folder with an
    # earlier study's calibration, which goes: it is not these trials'.)
    (tmp_path / "study2").mkdir()
    (tmp_path / "study2" / "calibration.json").write_text('{"d0": 9.0}')
    two = _aa("sim", "--trace", "away.csv", "bag", "--label", "distracted", "--mode", "D,I,S",
              "--out", "study2", "--jobs", "2", cwd=tmp_path)  # fmt: skip
    assert two.returncode == 0, two.stderr
    assert not (tmp_path / "study2" / "calibration.json").exists()
    assert "calibration" not in json.loads((tmp_path / "study2" / "summary.json").read_text())
    for name in ("trials.csv", "samples.csv"):
        assert (tmp_path / "study2" / name).read_bytes() == (tmp_path / "study" / name).read_bytes()
    assert two.stdout.split("[recommended]")[0] == out.stdout.split("[recommended]")[0]
    # Recordings sorted into folders by kind: the goals per kind too.
    for kind, name in (("away", "away.csv"), ("reach", "bag")):
        (tmp_path / "kinds" / kind).mkdir(parents=True)
        (tmp_path / name).rename(tmp_path / "kinds" / kind / name)
    kinds = _aa("sim", "--trace", "kinds/away/away.csv", "kinds/reach/bag", "--label",
                "distracted", "--mode", "D,I,S", "--out", "study3", "--kind-by-folder",
                cwd=tmp_path)  # fmt: skip
    assert kinds.returncode == 0, kinds.stderr
    with (tmp_path / "study3" / "trials.csv").open() as fh:
        assert [r["operator_kind"] for r in csv.DictReader(fh)] == ["away"] * 3 + ["reach"] * 3
    assert (
        "[recommended] kind away:" in kinds.stdout and "[recommended] kind reach:" in kinds.stdout
    )
    by_kind = json.loads((tmp_path / "study3" / "summary.json").read_text())["variants"][
        "recommended"]["safety_goals_by_kind"]  # fmt: skip
    assert by_kind["away"]["goals"]["path_I_over_D"]["value"] == pytest.approx(
        goals["path_I_over_D"]["value"])  # fmt: skip


def test_bad_trace_arguments_get_one_clear_line(tmp_path: Path) -> None:
    (tmp_path / "back.csv").write_text(
        ",".join(SAMPLE_COLUMNS) + "\n"
        + "\n".join(f"{t},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0" for t in (0.0, 0.02, 0.01))
        + "\n"
    )  # fmt: skip
    (tmp_path / "rep.csv").write_text(  # a clock of 10 ms at 120 Hz: times repeat
        ",".join(SAMPLE_COLUMNS) + "\n"
        + "\n".join(f"{round(k / 120, 2)},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0" for k in range(60))
        + "\n"
    )  # fmt: skip
    (tmp_path / "noq.csv").write_text(  # the proxy without an orientation
        ",".join(SAMPLE_COLUMNS) + "\n"
        + "\n".join(f"{k / 90},0,0,1.6,1,0,0,0,0.5,0,0.2,0,0,0,0" for k in range(30))
        + "\n"
    )  # fmt: skip
    cases = [
        (("sim", "--trace", "rep.csv", "--seconds", "0.6"), 0, "10 of 60 samples repeat the time"),
        (
            ("sim", "--trace", "noq.csv", "--seconds", "0.4"),
            0,
            "of 30 samples, 0 have a head pose and 30 a proxy pose that the pipeline rejects",
        ),
        (("sim", "--label", "distracted"), 2, "are for recorded operators (--trace)"),
        (("sim", "--out", "x"), 2, "are for recorded operators (--trace)"),
        (("sim", "--jobs", "2"), 2, "are for recorded operators (--trace)"),
        (("sim", "--trace", "back.csv", "--mode", "D,D"), 2, "valid modes"),
        (("sim", "--trace", "back.csv"), 3, "sample 3 (t = 0.01 s) does not come after"),
        (("sim", "--trace", "missing.csv"), 3, "no such file"),
        (("sim", "--mode", "D,I", "--render", "x.png"), 2, "one scripted episode"),
        (("sim", "--trace", "back.csv", "--record", "b"), 2, "one scripted episode"),
        (("sim", "--cup", "1,x"), 2, "two numbers X,Y"),
    ]
    for args, code, said in cases:
        out = _aa(*args, cwd=tmp_path)
        assert out.returncode == code and said in out.stderr, (args, out.stderr)
        assert "Traceback" not in out.stderr
    (tmp_path / "ms.csv").write_text(",".join(SAMPLE_COLUMNS) + "\n" + "\n".join(
        f"{t},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0" for t in (0, 11, 22)) + "\n")  # fmt: skip
    out = _aa("sim", "--trace", "ms.csv", cwd=tmp_path)
    assert out.returncode == 2 and "a median 11 apart in t, read as seconds" in out.stderr
    far = tmp_path / "far.csv"
    far.write_text(",".join(SAMPLE_COLUMNS) + "\n" + "\n".join(
        f"{t},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0" for t in (0.0, 0.02, 0.04)) + "\n")  # fmt: skip
    out = _aa("sim", "--trace", "far.csv", "--cup", "3,0", cwd=tmp_path)
    assert out.returncode == 2 and "out of the arm's reach" in out.stderr, out.stderr
    day = tmp_path / "day.csv"  # a day at 1 Hz: its episode would plan its link up front
    day.write_text(",".join(SAMPLE_COLUMNS) + "\n" + "".join(
        f"{t},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0\n" for t in range(86401)))  # fmt: skip
    out = _aa("sim", "--trace", "day.csv", cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "day.csv: 86401 s to play (the recording's 86400 s and 1 s)" in out.stderr
    assert "over an episode's 86400 s (a day): split the recording" in out.stderr


def test_a_recording_that_ends_while_away_is_pointed_out(tmp_path: Path) -> None:
    rows = [f"{t},0,0,1.6,1,0,0,0,0.5,0,0.2,1,0,0,0,{int(t >= 0.04)}" for t in (0.0, 0.02, 0.04)]
    (tmp_path / "end.csv").write_text(",".join([*SAMPLE_COLUMNS, "away"]) + "\n"
                                      + "\n".join(rows) + "\n")  # fmt: skip
    out = _aa("sim", "--trace", "end.csv", "--label", "away", "--mode", "D", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "looks away from 0.04 s to the end" in out.stdout
    assert "it ends while the operator looks away" in out.stdout


def test_aa_sim_trace_warns_of_a_head_that_jitters(tmp_path: Path) -> None:
    """The same recording with 3° of white noise a sample on the head's yaw and pitch
    (a camera's head-pose estimate): a lead counted whole would read it as turns away,
    and aa sim says so, naming the option made for it; the recommended preset's lead,
    which follows the jitter, gets no warning; nor does 5° smoothed by the tracker, whose
    wander it follows too, but for a lead that follows the jitter alone."""
    from adaptive_autonomy.samples_io import read_samples, write_samples

    from ..conftest import jittered_heads, smoothed_heads

    cup = _moving_away_trace(tmp_path / "away.csv")
    # 3° of white noise, under a lead counted whole; 5° through a low-pass of 0.1 s (a
    # tracker that smooths it), under a lead that follows the small jitter alone and so
    # keeps it whole: aa sim names the option made for each; the preset has both on.
    cases = (
        ("jittery", lambda s: jittered_heads(s.head_wxyz, 3.0, seed=1), "jitters",
         "gaze_lead_adapt"),
        ("smoothed", lambda s: smoothed_heads(s.head_wxyz, s.t, 5.0, seed=1), "wanders",
         "gaze_lead_wander"),
    )  # fmt: skip
    for name, heads, says, option in cases:
        s = read_samples(tmp_path / "away.csv")
        s.head_wxyz[:] = heads(s)
        write_samples(tmp_path / f"{name}.csv", s)
        run = ("sim", "--trace", f"{name}.csv", "--mode", "D", "--cup", f"{cup[0]},{cup[1]}")
        out = _aa(*run, "--option", f"{option}=false", cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert f"aa sim: warning: {name}.csv: the head's direction {says} by about" in out.stderr
        assert f"--option {option}=true" in out.stderr
        out = _aa(*run, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert says not in out.stderr
