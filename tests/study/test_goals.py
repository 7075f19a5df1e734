"""The floor (an oracle that stops the arm as the head turns) and the safety goals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.study.goals import (
    goal_cell,
    goals,
    goals_markdown,
    kinds_markdown,
    onset_share,
    turn_latencies,
)

from ..conftest import require_or_skip


def _row(cond, path="", floor="", t="3.0", success="1", start=""):
    return {
        "subject": "1", "trial": cond + path, "condition": cond, "distractor": cond[0],
        "mode": cond[1], "distracted_path_m": path, "floor_path_m": floor,
        "completion_time_s": t, "success": success, "distraction_start_s": start,
    }  # fmt: skip


def test_the_goals_are_ratios_to_teleoperation_bounded_by_the_floor():
    rows = [
        _row("1D", "0.4", "0.2"), _row("1I", "0.1", "0.2"), _row("1S", "0.15", "0.2"),
        _row("0D", t="3.0"), _row("0I", t="3.3"), _row("0S", t="2.9", success="1"),
    ]  # fmt: skip
    g = goals(rows, None)
    assert g["floor_over_D"] == pytest.approx(0.5)
    i, s = g["goals"]["path_I_over_D"], g["goals"]["path_S_over_D"]
    assert i["value"] == pytest.approx(0.25) and i["goal"] == pytest.approx(0.75) and i["met"]
    assert s["goal"] == pytest.approx(0.65) and s["met"]  # 1.3 x the floor's 0.5
    assert not g["goals"]["focused_time_I_over_D"]["met"]  # 1.1 > 1.05
    assert g["goals"]["focused_time_S_over_D"]["met"]


def test_each_mode_is_also_set_against_its_own_trials_floor():
    # The I trials here are harder than the D trials (their oracle travels more): against
    # the pooled floor I misses its goal, against its own trials' floor it is at 1.2 floors.
    rows = [
        _row("1D", "0.4", "0.05"), _row("1I", "0.3", "0.25"), _row("1S", "0.05", "0.1"),
        _row("0D"), _row("0I"), _row("0S"),
    ]  # fmt: skip
    g = goals(rows, None)
    assert g["over_own_floor"]["I"] == pytest.approx(1.2)
    assert g["over_own_floor"]["S"] == pytest.approx(0.5)
    assert not g["goals"]["path_I_over_D"]["met"]  # I / D 0.75 > 1.5 x pooled floor / D 0.5
    text = goals_markdown({"variants": {"x": {"safety_goals": g}}})
    assert (
        "| (diagnostic) path while distracted over the oracle's on the same trials, "
        "I / S | | 1.200 / 0.500 |" in text
    )


def test_a_d_path_of_zero_gives_undefined_ratios_not_a_crash():
    # A kind whose distracted D trial held still (seed 11's first kinds run crashed here).
    rows = [_row("1D", "0.0", "0.0"), _row("1I", "0.1", "0.0"), _row("1S", "0.0", "0.0"),
            _row("0D", t="0.0"), _row("0I", t="3.3")]  # fmt: skip
    g = goals(rows, None)
    assert math.isnan(g["floor_over_D"])
    for name in ("path_I_over_D", "path_S_over_D", "focused_time_I_over_D"):
        assert math.isnan(g["goals"][name]["value"]) and not g["goals"][name]["met"]
    assert "-" in kinds_markdown({"variants": {"v": {"safety_goals_by_kind": {"k": g}}}}, "v")


def test_a_trial_where_alpha_never_falls_counts_against_the_median():
    rows = [_row("1I", "0.1", start="1.0"), {**_row("1D", "0.1", start="1.0"), "trial": "b"}]
    t = np.array([0.9, 1.0, 1.1, 1.2] * 2)
    samples = {
        "key": np.array(["1-1I0.1"] * 4 + ["1-b"] * 4),
        "t": t,
        "alpha": np.array([1.0, 1.0, 0.2, 0.1, 1.0, 1.0, 0.9, 0.9]),
    }
    lat = turn_latencies(rows, samples)
    assert lat[0] == pytest.approx(0.1) and lat[1] == math.inf


def test_a_trial_that_ends_before_its_look_away_does_gives_no_drop_time():
    """A reach finished (the trial ended) as the head began to turn: alpha had no time
    to fall, and that is no miss. A trial whose samples outlast the look away with alpha
    high is one; the first still gives its time."""
    done = {**_row("1I", "0.1", start="1.0"), "trial": "a", "distraction_end_s": "2.0"}
    miss = {**done, "trial": "b"}
    hit = {**done, "trial": "c"}
    samples = {
        "key": np.array(["1-a"] * 3 + ["1-b"] * 4 + ["1-c"] * 3),
        "t": np.array([0.9, 1.0, 1.05, 1.0, 1.5, 2.0, 2.1, 1.0, 1.1, 1.2]),
        "alpha": np.array([1.0, 1.0, 0.9, 1.0, 0.9, 0.9, 1.0, 1.0, 0.3, 0.2]),
    }
    lat = turn_latencies([done, miss, hit], samples)
    assert lat[0] == math.inf and lat[1] == pytest.approx(0.1) and len(lat) == 2


def test_the_onset_share_sets_apart_the_first_tenth_of_a_second_of_each_look_away():
    rows = [_row("1I", "0.1", start="1.0"), {**_row("0I"), "trial": "f"}]
    samples = {
        "key": np.array(["1-1I0.1"] * 4 + ["1-f"] * 2),
        "t": np.array([0.9, 1.0, 1.05, 1.2, 1.0, 1.1]),
        # at 1.0 the head has just begun to turn: alpha is still high
        "alpha": np.array([1.0, 0.95, 0.3, 0.1, 0.9, 0.9]),
        "distracted": np.array([0, 1, 1, 1, 0, 0]),
    }
    o = onset_share(rows, samples)
    assert o["share_of_loss"] == 1.0 and o["auc_without"] == 1.0
    none = onset_share(rows, samples, within_s=0.0)  # nothing set apart: the whole AUC
    assert none["share_of_loss"] == 0.0 and none["auc_without"] == pytest.approx(7 / 9)
    rows2 = [*rows, _row("1D", "0.4", "0.2"), _row("0D")]
    text = goals_markdown({"variants": {"x": {"safety_goals": goals(rows2, samples)}}})
    assert "| (diagnostic) share of the AUC's loss in the first 0.1 s" in text


def test_the_floor_is_what_the_arm_travels_once_an_oracle_stops_it():
    require_or_skip(__import__("importlib").util.find_spec("mujoco") is not None, "no MuJoCo")
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.study.runner import run_floor, run_trial
    from adaptive_autonomy.trials import StudyConfig, plan_trials

    cfg = StudyConfig(seed=5, subjects=1, trials=6, modes=("D",), distractor_probability=1.0)
    spec = plan_trials(cfg)[0]
    floor = run_floor(spec, cfg)
    d = float(run_trial(spec, cfg, "thesis", preset("thesis")).row["distracted_path_m"])
    assert 0.0 < floor < 0.5 * d  # latency and braking only


def test_the_goals_table_says_which_are_met():
    rows = [_row("1D", "0.4", "0.2"), _row("1I", "0.1", "0.2"), _row("1S", "0.15", "0.2"),
            _row("0D"), _row("0I"), _row("0S")]  # fmt: skip
    summary = {"variants": {"x": {"safety_goals": goals(rows, None)}}}
    text = goals_markdown(summary)
    assert "| gripper path while distracted, I / D |" in text and "met" in text
    assert text.splitlines()[-1].startswith("| goals met | | ")


def test_the_kinds_table_has_a_row_per_kind_and_bolds_what_is_not_met():
    ok = goals([_row("1D", "0.4", "0.1"), _row("1I", "0.1", "0.1")], None)
    bad = goals([_row("1D", "0.4", "0.1"), _row("1I", "0.4", "0.1")], None)
    summary = {"variants": {"v": {"safety_goals_by_kind": {"a": ok, "b": bad}}}}
    rows = kinds_markdown(summary, "v").splitlines()
    assert rows[2].startswith("| a | 0.25 | 0.25 |") and rows[3].startswith(
        "| b | 0.25 | **1.00** |"
    )


def test_the_report_keeps_every_cell_of_the_goals_table_in_its_column():
    """report.html draws goals_markdown's tables: rows whose goal cell is empty (the
    floor, the diagnostics, the count) keep their figures under their variants (split on
    " | " an empty cell merged with the next, and every figure moved one column left)."""
    from adaptive_autonomy.study.report import _markdown_table

    rows = [_row("1D", "0.4", "0.2"), _row("1I", "0.1", "0.2"), _row("1S", "0.15", "0.2"),
            _row("0D"), _row("0I"), _row("0S")]  # fmt: skip
    g = goals(rows, None)
    text = goals_markdown({"variants": {"x": {"safety_goals": g}, "y": {"safety_goals": g}}})
    table = _markdown_table(text)
    lines = table.split("</tr>")[:-1]
    assert lines[0].count("<th>") == 4  # figure, goal, x, y
    assert all(line.count("<td>") == 4 for line in lines[1:]), lines
    floor = next(line for line in lines if "floor / D" in line)
    assert "<td></td><td>0.50</td><td>0.50</td>" in floor  # 0.2 m over 0.4 m
    last = lines[-1]
    assert "<td>goals met</td><td></td>" in last and "|" not in last
    assert _markdown_table("| a | b |\n| --- | --- |\n| x \\| y | |") == (
        "<table><tr><th>a</th><th>b</th></tr><tr><td>x | y</td><td></td></tr></table>"
    )


def test_a_cell_without_a_value_says_never_or_nothing_to_judge():
    # No value is a miss only where there was something to judge: a drop with turns but
    # alpha never falling is "never" (bold); a kind with no trial of a condition is "-".
    never = {"value": None, "goal": 0.15, "met": False, "trials": 5, "detected": 0}
    assert goal_cell("alpha_drop_after_turn_s", never) == "**never**"
    none = {"value": None, "goal": 0.15, "met": False, "trials": 0, "detected": 0}
    assert goal_cell("alpha_drop_after_turn_s", none) == "-"
    assert (
        goal_cell("focused_time_I_over_D", {"value": math.nan, "goal": 1.05, "met": False}) == "-"
    )
    assert (
        goal_cell("focused_time_I_over_D", {"value": 1.2, "goal": 1.05, "met": False}) == "**1.20**"
    )
    assert goal_cell("focused_false_alarms", {"value": 0.001, "goal": 0.02, "met": True}) == "0.1 %"
