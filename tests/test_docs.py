"""The docs say what the code does: every option, command and module is documented."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from adaptive_autonomy import InferenceConfig
from adaptive_autonomy.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]


def test_every_inference_option_is_in_method_md():
    text = (ROOT / "docs" / "method.md").read_text()
    for field in dataclasses.fields(InferenceConfig):
        assert f"`{field.name}`" in text, field.name


def test_readme_shows_the_two_commands_and_every_subcommand():
    text = (ROOT / "README.md").read_text()
    assert "make demo" in text and "make test" in text
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in sub.choices:
        assert f"aa {name}" in text, name


def test_every_module_is_in_design_md():
    text = (ROOT / "docs" / "design.md").read_text()
    for path in sorted((ROOT / "src" / "adaptive_autonomy").glob("*.py")):
        if path.name.startswith("_"):
            continue
        assert f"`{path.name}`" in text, path.name


def test_performance_md_holds_measured_figures():
    text = (ROOT / "docs" / "performance.md").read_text()
    assert "<!-- bench_inference:start -->" in text and "µs" in text and "M samples/s" in text


def test_every_autonomy_option_is_in_method_md():
    from adaptive_autonomy.autonomy import AutonomyConfig

    text = (ROOT / "docs" / "method.md").read_text()
    for field in dataclasses.fields(AutonomyConfig):
        assert f"`{field.name}`" in text, field.name


def test_the_study_tables_are_generated_from_the_results_they_report():
    # docs/study.md's tables are renderings of docs/results (summary.json, trials.csv of
    # the runs reported): a hand-edited number, or a table not regenerated after a new
    # run, fails here (python -m adaptive_autonomy.study.doc_tables --write).
    from adaptive_autonomy.study.doc_tables import stale, tables

    # the verdict, the studies' nine, the sweeps over latency, faults and the
    # distractor, the rates, the audit of fresh seeds and its operator kinds
    assert len(tables()) == 16
    assert stale() == []


def test_a_changed_number_in_a_study_table_is_caught(tmp_path):
    from adaptive_autonomy.study.doc_tables import DOC, stale

    doc = tmp_path / "study.md"
    text = DOC.read_text()
    marker = "<!-- table conditions -->\n"
    i = text.index(marker) + len(marker)
    row = text.index("| detection AUC", i)
    end = text.index("\n", row)
    doc.write_text(text[:row] + text[row:end].replace("0.", "0.9", 1) + text[end:])
    assert stale(doc) == ["conditions"]


def test_the_verdict_says_on_which_seed_each_goal_is_met(tmp_path):
    # The table at the head of the results follows the summaries: a goal met on one seed
    # only says which, one met on both says so, and the count follows.
    import json
    import shutil

    from adaptive_autonomy.study.doc_tables import RESULTS, Results, verdict_table

    for seed in ("seed-2020", "seed-2021"):
        shutil.copytree(RESULTS / seed, tmp_path / seed)
    summary = tmp_path / "seed-2021" / "summary.json"
    data = json.loads(summary.read_text())
    sg = data["variants"]["recommended"]["safety_goals"]
    sg["goals"]["auc"].update(value=0.99, met=True)
    sg["met"] += 1
    summary.write_text(json.dumps(data))
    rows = {
        line.split(" | ")[0].lstrip("| "): line
        for line in verdict_table(Results(tmp_path / "seed-2020"), Results(tmp_path / "seed-2021"))
        .splitlines()[2:]
    }  # fmt: skip
    auc = rows["per-sample detection AUC"]
    assert auc.endswith("| **on seed 2021 only** |") and "0.990 (0.980)" in auc
    assert "**0.99" not in auc  # met: not bold
    assert rows["focused completion time, I / D"].endswith("| on both seeds |")
    real = verdict_table(Results(RESULTS / "seed-2020"), Results(RESULTS / "seed-2021"))
    before = next(line for line in real.splitlines() if line.startswith("| goals met, the pattern"))
    n2020, n2021, both = (int(n) for n in re.findall(r"(\d+) of 10", before))
    after = [int(n) for n in re.findall(r"(\d+) of 10", rows["goals met, the pattern with them"])]
    assert after == [n2020, n2021 + 1, both]  # (met on seed 2021 only: not on both)


def _perf_goals():  # the benchmarks' own helper (benchmarks/ is not a package)
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "perf_goals", ROOT / "benchmarks" / "perf_goals.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_performance_md_lists_every_goal_of_its_blocks_at_its_head():
    # The table at the head of docs/performance.md is the rendering of the benchmarks'
    # blocks below it (each benchmark refreshes it as it writes its block).
    perf_goals = _perf_goals()
    text = (ROOT / "docs" / "performance.md").read_text()
    assert perf_goals.refresh(text) == text, "run .venv/bin/python benchmarks/perf_goals.py"
    rows = perf_goals.goal_rows(text)
    names = {r[0] for r in rows}
    assert {"bench_inference", "bench_sim", "bench_study"} <= names and "goals" not in names
    # a verdict that changes in a block changes the head's table and its count
    line = next(ln for ln in text.splitlines() if ln.startswith("| Streaming update, median"))
    assert line.endswith("| met |")
    changed = text.replace(line, line[: -len("| met |")] + "| NOT met |")
    table = perf_goals.goals_table(changed)
    met = sum(r[5] == "met" for r in rows)
    assert f"**{met - 1} of {len(rows)} met**" in table
    row = next(ln for ln in table.splitlines() if "| Streaming update, median |" in ln)
    assert row.startswith("| `bench_inference` (") and row.endswith("| **NOT met** |")
    assert perf_goals.refresh(changed) != changed
