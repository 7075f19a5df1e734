"""The audit of fresh seeds (study.seed_audit): each row is its seed's summary, the CSV
keeps it exactly, and the table counts what the rows say."""

from __future__ import annotations

import copy
import json

import pytest

from adaptive_autonomy.study.doc_tables import RESULTS, Results, pattern_cells
from adaptive_autonomy.study.seed_audit import (
    GOALS,
    PAIRS,
    audit_figure,
    audit_row,
    audit_table,
    columns,
    kinds_table,
    paired_parts,
    paired_rows,
    pooled_goals,
    pooled_goals_by_kind,
    pooled_record,
    read_paired,
    read_pooled,
    read_rows,
    subject_interval,
    write_paired,
    write_pooled,
    write_rows,
)


@pytest.fixture(scope="module")
def summaries():
    return {s: Results(RESULTS / f"seed-{s}").summary for s in (2020, 2021)}


def test_a_row_is_its_summarys_goals_and_pattern(summaries):
    s = summaries[2020]
    row = audit_row(2020, s)
    sg = s["variants"]["recommended"]["safety_goals"]
    assert row["goals_met"] == sg["met"] == sum(row[f"{k}_met"] for k in GOALS)
    for key in GOALS:
        g = sg["goals"][key]
        assert row[key] == g["value"] and row[f"{key}_goal"] == g["goal"]
        assert row[f"{key}_met"] == int(g["met"])
    same = [c == "yes" for _, c in pattern_cells(Results(RESULTS / "seed-2020"))]
    assert [bool(row[f"pattern {p}"]) for p in PAIRS] == same
    assert row["pattern_met"] == sum(same) == 5  # docs/study.md: 5 of the 7 pairs
    assert row["paired_focused_I_over_D"] is None and row["paired_trials"] == 0
    assert list(row) == columns()
    assert (row["paired_failed_I"], row["paired_failed_D"]) == (0, 0)
    paired = audit_row(2020, s, [(3.0, 2.0), (5.0, 6.0)], (1, 0))
    assert paired["paired_focused_I_over_D"] == 1.0 and paired["paired_trials"] == 2
    assert (paired["paired_failed_I"], paired["paired_failed_D"]) == (1, 0)


def test_the_csv_keeps_every_value_exactly(tmp_path, summaries):
    rows = [audit_row(s, summary, [(3.0, 2.5)]) for s, summary in summaries.items()]
    never = copy.deepcopy(summaries[2021])  # a seed on which alpha never fell
    never["variants"]["recommended"]["safety_goals"]["goals"]["alpha_drop_after_turn_s"][
        "value"
    ] = None
    rows.append(audit_row(9999, never))
    path = tmp_path / "audit" / "goals.csv"
    write_rows(reversed(rows), path)
    back = read_rows(path)
    assert [r["seed"] for r in back] == [2020, 2021, 9999]  # sorted by seed
    assert back == rows
    assert back[2]["alpha_drop_after_turn_s"] is None


def test_the_table_counts_the_seeds_on_which_each_goal_is_met(summaries):
    rows = [audit_row(s, summary) for s, summary in summaries.items()]
    reported = {"seed 2020": rows[0]}
    table = audit_table(rows, reported)
    lines = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()}
    # the I path is met on seed 2021 only, the AUC on neither, the S path on both
    assert lines["gripper path while distracted, I / D"].split(" | ")[1] == "1"
    assert lines["per-sample detection AUC"].split(" | ")[1] == "0"
    assert lines["gripper path while distracted, S / D"].split(" | ")[1] == "2"
    # a goal the reported seed misses is bold in its column, one it meets is not
    assert lines["gripper path while distracted, I / D"].endswith("| **0.459** |")
    assert lines["gripper path while distracted, S / D"].endswith("| 0.222 |")
    assert "| 7.5 (7-8) | 7 |" in lines["goals met (of 9)"]
    pairs = lines["the thesis's pairs reproduced (of 7)"].split(" | ")
    assert pairs[1:3] == ["0", "5 (5-5)"]
    assert "Seeds 2020-2021." in table
    with pytest.raises(ValueError, match="no seeds"):
        audit_table([], reported)


def test_the_benchmark_refuses_the_reported_and_tuning_seeds(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "seed_audit_bench", RESULTS.parents[1] / "benchmarks" / "seed_audit.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.parse_seeds("3000-3002,3010") == [3000, 3001, 3002, 3010]
    for seeds in ("2019-2021", "7", "11,3000", "4010"):
        with pytest.raises(SystemExit):
            bench.main(["--seeds", seeds])
        assert "reported or tuned on" in capsys.readouterr().err
    # weighing a change: on the tuning seeds, never on the audit's or the reported ones
    for args in (["3000", "--param", "still_mps=0.5"], ["2021", "--tune"]):
        with pytest.raises(SystemExit):
            bench.main(["--seeds", *args])
        assert "weigh changes on others" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "4000", "--param", "no_such_option=1"])
    assert "no_such_option" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "x-y"])
    assert "give 3000-3029" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "3010-3000"])
    assert "names no seed" in capsys.readouterr().err


def _study(drop_at: float | None):
    """A study of four hand-made trials (focused and distracted, D and I) and their
    samples: the distracted I trial's alpha falls below 0.5 at ``drop_at`` (None: never)."""
    import numpy as np

    def row(subject, trial, cond, path, floor, time):
        return {"subject": str(subject), "trial": str(trial), "condition": cond,
                "distractor": cond[0], "mode": cond[1], "success": "1",
                "completion_time_s": str(time), "distracted_path_m": path,
                "floor_path_m": floor, "distraction_start_s": "1.0" if cond[0] == "1" else "",
                "distraction_end_s": "2.0" if cond[0] == "1" else ""}  # fmt: skip

    rows = [row(1, 1, "0D", "", "", 3.0), row(1, 2, "0I", "", "", 3.3),
            row(2, 1, "1D", "0.2", "0.05", 4.0), row(2, 2, "1I", "0.1", "0.05", 4.4)]  # fmt: skip
    t = np.round(np.arange(0.0, 3.0, 0.1), 10)
    keys, ts, alpha, away = [], [], [], []
    for r in rows:
        k = f"{r['subject']}-{r['trial']}"
        a = np.ones_like(t)
        if r["condition"] == "1I" and drop_at is not None:
            a[(t >= drop_at) & (t < 2.0)] = 0.1
        keys += [k] * t.size
        ts.append(t)
        alpha.append(a)
        away.append(((t >= 1.0) & (t < 2.0)).astype(int) * (r["distractor"] == "1"))
    samples = {"key": np.asarray(keys), "t": np.concatenate(ts),
               "alpha": np.concatenate(alpha), "distracted": np.concatenate(away)}  # fmt: skip
    return rows, samples


def test_pooling_keeps_each_seeds_trials_apart():
    from adaptive_autonomy.study.goals import goals

    rows, samples = _study(1.2)
    one = goals(rows, samples)
    # the same study under two seeds: every mean and so every ratio is the same
    two = pooled_goals([(3000, rows, samples), (3001, rows, samples)])
    for key in ("path_I_over_D", "focused_time_I_over_D", "alpha_drop_after_turn_s", "auc"):
        assert two["goals"][key]["value"] == pytest.approx(one["goals"][key]["value"])
    assert one["goals"]["alpha_drop_after_turn_s"]["trials"] == 2  # 1D's and 1I's
    assert two["goals"]["alpha_drop_after_turn_s"]["trials"] == 4
    # a seed whose alpha never falls: its trial counts as never, not as the other seed's
    # trial of the same subject and number
    never_rows, never_samples = _study(None)
    mixed = pooled_goals([(3000, rows, samples), (3001, never_rows, never_samples)])
    drop = mixed["goals"]["alpha_drop_after_turn_s"]
    assert drop["trials"] == 4 and drop["detected"] == 1
    with pytest.raises(ValueError, match="no seeds"):
        pooled_goals([])


def _of_kind(rows, samples, name):
    """A study's rows and samples, its subjects all of kind ``name``."""
    return [{**r, "operator_kind": name} for r in rows], samples


def test_pooling_by_kind_pools_each_kinds_trials_of_every_seed(tmp_path):
    """Each kind's pooled goals are those of its own trials of all the seeds (a kind's
    alpha that never falls shows in its row alone), kept in the record and its JSON, and
    drawn as a row per kind."""

    quick = _of_kind(*_study(1.2), "glance")
    never = _of_kind(*_study(None), "moving_away")
    parts = [(3000, *quick), (3001, *never), (3002, *quick)]
    by_kind = pooled_goals_by_kind(parts)
    assert list(by_kind) == ["glance", "moving_away"]
    want = pooled_goals([(3000, *quick), (3002, *quick)])
    assert json.dumps(by_kind["glance"], sort_keys=True) == json.dumps(want, sort_keys=True)
    drop = "alpha_drop_after_turn_s"
    glance, away = by_kind["glance"]["goals"][drop], by_kind["moving_away"]["goals"][drop]
    assert (glance["trials"], glance["detected"]) == (4, 2)  # both seeds' 1I trials
    assert (away["trials"], away["detected"]) == (2, 0)  # its alpha never fell
    record = pooled_record(pooled_goals(parts), [3000, 3001, 3002], 12, by_kind=by_kind)
    write_pooled(record, tmp_path / "pooled.json")
    back = read_pooled(tmp_path / "pooled.json")
    assert json.dumps(back["safety_goals_by_kind"], sort_keys=True) == json.dumps(
        by_kind, sort_keys=True
    )
    table = kinds_table(back).splitlines()
    assert [line.split(" | ")[0] for line in table[2:]] == ["| glance", "| moving_away"]
    assert table[0] == kinds_table(record).splitlines()[0]  # the goals' order, from JSON too
    assert table[0].split(" | ")[2].startswith("gripper path while distracted, I")
    assert kinds_table(pooled_record(want, [3000], 4)) == ""


def test_the_same_trials_ratio_is_split_by_kind_and_drawn_in_the_kinds_table(tmp_path):
    """Each kind's focused I over D on the same trials pools that kind's paired runs
    alone, with a 95 % interval over its subjects; the kinds table gains it as a last
    column, bold over 1.05, and a kind without paired runs reads "-"."""

    parts = [(3000, *_of_kind(*_study(1.2), "glance")), (3001, *_of_kind(*_study(1.2), "standard"))]
    paired = [(6.0, 5.0), (3.0, 2.0), (4.0, 4.0), (2.0, 2.5)]
    kinds = ["glance", "glance", "standard", "standard"]
    who = ["3000/1", "3000/2", "3001/1", "3001/1"]
    record = pooled_record(
        pooled_goals(parts), [3000, 3001], 8, paired, pooled_goals_by_kind(parts), kinds, who
    )
    assert record["paired_focused_I_over_D"] == pytest.approx(15.0 / 13.5)
    glance, standard = record["paired_by_kind"]["glance"], record["paired_by_kind"]["standard"]
    assert glance["focused_I_over_D"] == pytest.approx(9.0 / 7.0)
    assert (glance["trials"], glance["subjects"]) == (2, 2)
    # its two subjects alone read 6/5 and 3/2: the interval spans them, and no more
    assert 6.0 / 5.0 <= glance["ci95"][0] < 9.0 / 7.0 < glance["ci95"][1] <= 3.0 / 2.0
    assert standard["focused_I_over_D"] == pytest.approx(6.0 / 6.5)
    assert (standard["trials"], standard["subjects"]) == (2, 1)
    assert standard["ci95"] == pytest.approx([6.0 / 6.5, 6.0 / 6.5])  # one subject: no spread
    write_pooled(record, tmp_path / "pooled.json")
    table = kinds_table(read_pooled(tmp_path / "pooled.json")).splitlines()
    assert table[0].endswith("focused completion time, I / D on the same trials |")
    assert table[1].count("---") == table[0].count(" | ") + 1  # a column more, each ruled
    lo, hi = glance["ci95"]
    assert table[2].startswith("| glance")
    assert table[2].endswith(f"| **1.29** ({lo:.2f}-{hi:.2f}; 2 trials, 2 subjects) |")
    assert table[3].startswith("| standard")
    assert table[3].endswith("| 0.92 (0.92-0.92; 2 trials, 1 subject) |")
    lone = pooled_record(pooled_goals(parts), [3000, 3001], 8, paired[2:],
                         pooled_goals_by_kind(parts), kinds[2:], who[2:])  # fmt: skip
    assert kinds_table(lone).splitlines()[2].endswith("| - |")  # glance has no paired runs
    with pytest.raises(ValueError, match="3 kinds and 4 subjects for 4 paired runs"):
        pooled_record(pooled_goals(parts), [3000], 8, paired, None, kinds[:3], who)


def test_the_subject_interval_resamples_people_not_trials():
    """Many trials of few subjects give a wide interval when the subjects differ, and
    the same runs give the same interval."""

    fast = [(2.0, 2.0)] * 50  # ratio 1.0
    slow = [(3.0, 2.0)] * 50  # ratio 1.5
    lo, hi = subject_interval(fast + slow, ["a"] * 50 + ["b"] * 50)
    assert lo == pytest.approx(1.0) and hi == pytest.approx(1.5)  # either subject alone
    assert subject_interval(fast + slow, ["a"] * 50 + ["b"] * 50) == (lo, hi)
    many = [f"s{j}" for j in range(100)]  # each trial its own subject: a narrow interval
    lo2, hi2 = subject_interval(fast + slow, many)
    assert 1.15 < lo2 < 1.25 < hi2 < 1.35


def test_the_table_gives_the_pooled_figures_of_the_same_seeds(tmp_path, summaries):

    rows = [audit_row(s, summary) for s, summary in summaries.items()]
    study_rows, samples = _study(1.2)
    pooled = pooled_goals([(2020, study_rows, samples), (2021, study_rows, samples)])
    record = pooled_record(pooled, [2021, 2020], 8, [(3.0, 2.0), (2.0, 3.0)])
    write_pooled(record, tmp_path / "pooled.json")
    back = read_pooled(tmp_path / "pooled.json")
    assert back["seeds"] == [2020, 2021] and back["trials"] == 8
    assert back["paired_focused_I_over_D"] == 1.0 and back["paired_trials"] == 2
    assert json.dumps(back, sort_keys=True) == json.dumps(record, sort_keys=True)  # (NaN too)
    table = audit_table(rows, {"seed 2020": rows[0]}, back)
    assert "| all 8 trials pooled | seed 2020 |" in table.splitlines()[0]
    i_path = next(
        line for line in table.splitlines() if line.startswith("| gripper path while distracted, I")
    )
    assert (
        "| **0.500** | **0.459** |" in i_path  # 0.1 / 0.2 against max(0.35, 1.5 x 0.05 / 0.2)
    )
    # the paired diagnostic shows once the rows carry it: seeds at or under 1.05, the
    # spread, and the pooled ratio of all pairs
    assert "on the same trials" not in table
    rows = [audit_row(2020, summaries[2020], [(2.0, 2.0)], (0, 1)),
            audit_row(2021, summaries[2021], [(3.0, 2.0)], (2, 0))]  # fmt: skip
    lines = audit_table(rows, {"seed 2020": rows[0]}, back).splitlines()
    line = next(x for x in lines if "same trials" in x)
    assert line.split(" | ")[1:4] == ["1", "1.250 (1.000-1.500)", "1.000"]
    assert "(2 trials run in both" in line
    failed = next(x for x in lines if "failed (timed out)" in x)
    assert failed.endswith("| 2 / 1 | - |")  # summed over the seeds, in the pooled column
    with pytest.raises(ValueError, match="other seeds"):
        audit_table(rows[:1], {"seed 2020": rows[0]}, back)


def test_the_figure_draws_every_goal_of_the_stored_audit(tmp_path, summaries):

    rows = read_rows(RESULTS / "seed-audit" / "goals.csv")
    assert len(rows) == 30 and [r["seed"] for r in rows] == list(range(3000, 3030))
    reported = {f"seed {s}": audit_row(s, summary) for s, summary in summaries.items()}
    path = audit_figure(rows, reported, tmp_path / "audit.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_paired_csv_keeps_every_paired_run_and_gives_the_records_split_back(tmp_path):
    """paired.csv holds each focused trial's I and D runs exactly; read back, it gives
    pooled_record the same split as the runs it came from; runs of other trials refuse
    to pair."""

    def run(subject, trial, time, success=1, kind="glance"):
        return {"subject": str(subject), "trial": str(trial), "operator_kind": kind,
                "completion_time_s": repr(time), "success": str(success)}  # fmt: skip

    runs_i = [run(1, 2, 3.1 + 1e-13), run(1, 5, 20.0, 0), run(2, 1, 2.5, kind="standard")]
    runs_d = [run(1, 2, 2.9), run(1, 5, 4.0), run(2, 1, 2.75, kind="standard")]
    rows = paired_rows(3007, runs_i, runs_d)
    want = {"seed": 3007, "subject": 1, "trial": 5, "operator_kind": "glance",
            "I_time_s": 20.0, "D_time_s": 4.0, "I_success": 0, "D_success": 1}  # fmt: skip
    assert rows[1] == want
    write_paired(rows, tmp_path / "paired.csv")
    back = read_paired(tmp_path / "paired.csv")
    assert back == rows  # 3.1 + 1e-13 too: every digit kept
    pairs, kinds, subjects = paired_parts(back)
    assert subjects == ["3007/1", "3007/1", "3007/2"]
    record = pooled_record({}, [3007], 3, pairs, None, kinds, subjects)
    assert record["paired_by_kind"]["glance"]["focused_I_over_D"] == pytest.approx(
        (23.1 + 1e-13) / 6.9
    )
    assert record["paired_by_kind"]["standard"]["subjects"] == 1
    with pytest.raises(ValueError, match="subject 1 trial 5 paired with subject 1 trial 2"):
        paired_rows(3007, runs_i[1:2], runs_d[:1])
