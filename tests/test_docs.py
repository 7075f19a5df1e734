"""The docs say what the code does: every option, command and module is documented."""

from __future__ import annotations

import dataclasses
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

    # the studies' eight, the sweeps over latency, faults and the distractor, the rates
    assert len(tables()) == 12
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
