"""The tables of docs/study.md, made from the results they report, so that the docs cannot
go stale: each table sits between ``<!-- table NAME -->`` and ``<!-- end table NAME -->``
and is the rendering of a results folder kept in ``docs/results/`` (its summary.json and
trials.csv, as ``aa experiment`` wrote them). A test fails when a table and its rendering
differ.

    python -m adaptive_autonomy.study.doc_tables            # check
    python -m adaptive_autonomy.study.doc_tables --write    # rewrite the tables

To report a new run: ``aa experiment --out results --jobs 2``, copy its summary.json and
trials.csv to ``docs/results/seed-2020/`` (and the others), then ``--write``. The audit
of 30 other seeds (``docs/results/seed-audit/``) is ``benchmarks/seed_audit.py``'s.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .goals import LABELS, fixed, goal_cell, goals_markdown, kinds_markdown

ROOT = Path(__file__).resolve().parents[3]
DOC = ROOT / "docs" / "study.md"
RESULTS = ROOT / "docs" / "results"
VARIANTS = ("thesis", "calibrated", "recommended")
_HEAD = "| | thesis scales (1 m) | calibrated scales | recommended |\n| --- | --- | --- | --- |"


class Results:
    """One results folder: its summary and its trials."""

    def __init__(self, folder: Path):
        self.summary: dict[str, Any] = json.loads((folder / "summary.json").read_text())
        with (folder / "trials.csv").open(newline="") as fh:
            self.rows: list[dict[str, str]] = list(csv.DictReader(fh))

    @classmethod
    def of(cls, summary: dict[str, Any]) -> Results:
        """A summary alone, without its trials (what needs only the summary reads it)."""
        r = cls.__new__(cls)
        r.summary, r.rows = summary, []
        return r

    def v(self, variant: str) -> dict[str, Any]:
        return dict(self.summary["variants"][variant])

    def pair(self, variant: str, metric: str, a: str, b: str) -> tuple[float, float, float]:
        for r in self.v(variant)[metric]:
            if {r["a"], r["b"]} == {a, b}:
                ma, mb = (r["mean_a"], r["mean_b"]) if r["a"] == a else (r["mean_b"], r["mean_a"])
                return float(ma), float(mb), float(r["p_student"])
        raise KeyError((metric, a, b))

    def mean(self, variant: str, cond: str, col: str = "completion_time_s") -> float:
        x = [float(r[col]) for r in self.rows
             if r["variant"] == variant and r["condition"] == cond and r[col] != ""]  # fmt: skip
        return sum(x) / len(x)

    def success(self, variant: str, cond: str) -> float:
        x = [int(r["success"]) for r in self.rows
             if r["variant"] == variant and r["condition"] == cond]  # fmt: skip
        return sum(x) / len(x)


def _times(r: Results, conds: tuple[str, ...]) -> list[str]:
    """Per variant: the mean completion times of ``conds``, "a vs b vs c s"."""
    return [" vs ".join(f"{r.mean(v, c):.2f}" for c in conds) + " s" for v in VARIANTS]


def _successes(r: Results, first: str, others: tuple[str, ...]) -> list[str]:
    """Per variant: the success rate of ``first``, then of ``others`` in brackets."""
    return [
        f"{100 * r.success(v, first):.0f} % ("
        + ", ".join(f"{100 * r.success(v, c):.0f} %" for c in others)
        + ")"
        for v in VARIANTS
    ]


def _row(label: str, cells: list[str]) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def conditions_table(r: Results) -> str:
    """The thesis's conditions (D and I), per variant."""
    lines = [_HEAD]
    lines.append(_row("success rate (all 120 trials)",
                      [f"{r.v(v)['success_rate'] * 100:.0f} %" for v in VARIANTS]))  # fmt: skip
    for a, b in (("1D", "1I"), ("1I", "0D")):
        lines.append(_row(f"completion time {a} vs {b}", [
            "{:.2f} s vs {:.2f} s, p = {:.2g}".format(*r.pair(v, "completion_time", a, b))
            for v in VARIANTS
        ]))  # fmt: skip
    lines.append(_row("average alpha 0I vs 1I", [
        "{:.3f} vs {:.3f}, p = {:.2g}".format(*r.pair(v, "mean_alpha", "0I", "1I"))
        for v in VARIANTS
    ]))  # fmt: skip
    lines.append(_row("detection AUC of per-sample alpha",
                      [f"{r.v(v)['auc']:.3f}" for v in VARIANTS]))  # fmt: skip

    def det(v: str) -> str:
        t = r.v(v)["detection_time"]
        m = t.get("median_s")
        tail = f", median {m:.2f} s after the bell" if isinstance(m, float) and m == m else ""
        return f"{t['detected']} of {t['trials']}" + tail

    lines.append(_row(
        "1I trials where alpha fell below 0.5 after the bell (reaction time included)",
        [det(v) for v in VARIANTS],
    ))  # fmt: skip
    sf = [r.v(v)["safety"] for v in VARIANTS]
    lines.append(_row("gripper path while distracted, 1I vs 1D", [
        f"{s['path_1I_mean_m']:.3f} m vs {s['path_1D_mean_m']:.3f} m (Welch p = {s['p_welch']:.2g})"
        for s in sf
    ]))  # fmt: skip
    lines.append(_row("peak gripper speed while distracted, 1I vs 1D", [
        f"{s['peak_1I_mean_mps']:.2f} vs {s['peak_1D_mean_mps']:.2f} m/s" for s in sf
    ]))  # fmt: skip
    return "\n".join(lines)


def shared_table(r: Results) -> str:
    """Mode S against D and I, per variant."""
    lines = [_HEAD]
    lines.append(_row("completion time, focused: 0S vs 0D vs 0I", [
        "{:.2f} vs {:.2f} vs {:.2f} s (0S-0D p = {:.2g})".format(
            r.mean(v, "0S"), r.mean(v, "0D"), r.mean(v, "0I"),
            r.pair(v, "completion_time_shared", "0S", "0D")[2],
        ) for v in VARIANTS
    ]))  # fmt: skip
    sf = [r.v(v)["safety"] for v in VARIANTS]
    lines.append(_row("gripper path while distracted: 1S vs 1I vs 1D", [
        f"{s['path_1S_mean_m']:.3f} m vs {s['path_1I_mean_m']:.3f} m vs "
        f"{s['path_1D_mean_m']:.3f} m (1S-1D p = {s['p_welch_1S_1D']:.2g})" for s in sf
    ]))  # fmt: skip
    lines.append(_row("peak speed while distracted, 1S vs 1I vs 1D", [
        f"{s['peak_1S_mean_mps']:.2f} vs {s['peak_1I_mean_mps']:.2f} vs "
        f"{s['peak_1D_mean_mps']:.2f} m/s" for s in sf
    ]))  # fmt: skip
    lines.append(_row("completion time, distracted: 1S vs 1I vs 1D",
                      _times(r, ("1S", "1I", "1D"))))  # fmt: skip
    lines.append(_row("success rate 1S (1I, 1D)", _successes(r, "1S", ("1I", "1D"))))
    sh = [r.v(v)["shared"] for v in VARIANTS]
    lines.append(_row("mean autonomy alpha / helpfulness / friendliness (S trials)", [
        f"{h['mean_auto_alpha']:.2f} / {h['mean_helpfulness']:.2f} / {h['mean_friendliness']:.2f}"
        for h in sh
    ]))  # fmt: skip
    return "\n".join(lines)


def cups_table(r: Results) -> str:
    """Three cups: the predictors and mode S, per variant."""
    sh = [r.v(v)["shared"] for v in VARIANTS]
    n = sh[-1]["predictors"]["trials"]
    lines = [_HEAD]
    lines.append(_row(
        f"prediction accuracy, memory-based vs amnesic ({n} S trials, fraction of samples)",
        [f"{p['memory_mean']:.2f} vs {p['amnesic_mean']:.2f} (Wilcoxon p = {p['wilcoxon_p']:.0e}; "
         f"{p['memory_better']} vs {p['amnesic_better']} trials)"
         for p in (h["predictors"] for h in sh)],
    ))  # fmt: skip
    lines.append(_row(
        "time until the prediction settles on the true cup for good (mean where it does)",
        [f"{h['prediction_settle_s']:.1f} s" for h in sh],
    ))  # fmt: skip
    lines.append(_row("completion time, focused: 0S vs 0D vs 0I", _times(r, ("0S", "0D", "0I"))))
    sf = [r.v(v)["safety"] for v in VARIANTS]
    lines.append(_row("gripper path while distracted: 1S vs 1I vs 1D", [
        f"{s['path_1S_mean_m']:.3f} vs {s['path_1I_mean_m']:.3f} vs {s['path_1D_mean_m']:.3f} m"
        for s in sf
    ]))  # fmt: skip
    lines.append(_row("success rate 1S (1D)", _successes(r, "1S", ("1D",))))
    return "\n".join(lines)


#: The thesis's finding for each pair, and whether I must be the slower.
THESIS_PATTERN = (
    ("0D", "0I", "completion time", "not significant"),
    ("0I", "1D", "completion time", "not significant"),
    ("1D", "1I", "completion time", "significant (I slower)"),
    ("1I", "0D", "completion time", "significant (I slower)"),
    ("0D", "1D", "completion time", "not significant"),
    ("0I", "1I", "completion time", "not significant"),
)


def pattern_cells(r: Results) -> list[tuple[str, str]]:
    """(ours, same?) for each row of the pattern table, thesis preset."""
    out = []
    for a, b, _, want in THESIS_PATTERN:
        ma, mb, p = r.pair("thesis", "completion_time", a, b)
        sig = p < 0.125
        ok = sig == want.startswith("significant")
        if ok and sig:  # I must be the slower one
            ok = (ma if a.endswith("I") else mb) > (mb if a.endswith("I") else ma)
        out.append((f"{ma:.2f} vs {mb:.2f} s, p = {p:.2g}", "yes" if ok else "**no**"))
    ma, mb, p = r.pair("thesis", "mean_alpha", "0I", "1I")
    ok = p < 0.125 and mb < ma
    out.append((f"{ma:.3f} vs {mb:.3f}, p = {p:.2g}", "yes" if ok else "**no**"))
    return out


def pattern_table(r2020: Results, r2021: Results) -> str:
    """The thesis's pattern of significant pairs against the study's, on two seeds."""
    lines = [
        "| pair | measure | the thesis (6 subjects, p < 0.125) | seed 2020 | same? | seed 2021 "
        "| same? |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    rows = [(f"{a}-{b}", m, w) for a, b, m, w in THESIS_PATTERN]
    rows.append(("0I-1I", "average alpha", "significant (lower with the distractor)"))
    for (pair, measure, want), c20, c21 in zip(
        rows, pattern_cells(r2020), pattern_cells(r2021), strict=True
    ):
        lines.append(f"| {pair} | {measure} | {want} | {c20[0]} | {c20[1]} | {c21[0]} | {c21[1]} |")
    return "\n".join(lines)


def _pattern_met(r: Results) -> int:
    """How many of the thesis's seven pairs the study's thesis preset reproduces."""
    return sum(same == "yes" for _, same in pattern_cells(r))


def verdict_table(r2020: Results, r2021: Results, variant: str = "recommended") -> str:
    """Issue 13's goals at a glance: each goal of a variant on both reported seeds, the
    figure, the goal it is held to and the verdict, and the thesis's pattern of pairs;
    the last column says plainly where it is met."""
    seeds = (("seed 2020", r2020), ("seed 2021", r2021))
    sg = {name: r.v(variant)["safety_goals"] for name, r in seeds}
    lines = [
        "| goal | held to | " + " | ".join(name for name, _ in seeds) + " | met |",
        "| --- | --- | --- | --- | --- |",
    ]
    first = sg["seed 2020"]["goals"]
    met_rows = 0
    for key, g0 in first.items():
        cells, met = [], []
        for name, _ in seeds:
            g = sg[name]["goals"][key]
            cells.append(goal_cell(key, g, 3) + f" ({fixed(g['goal'], 3)})")
            met.append(bool(g["met"]))
        only = [n for (n, _), m in zip(seeds, met, strict=True) if m]
        verdict = (
            "on both seeds" if all(met) else "**on neither**" if not only
            else f"**on {only[0]} only**"
        )  # fmt: skip
        met_rows += all(met)
        held = "≥ 1D's rate − 0.03" if key.startswith("success_") else g0["goal_text"]
        lines.append(f"| {LABELS.get(key, key)} | {held} | " + " | ".join(cells)
                     + f" | {verdict} |")  # fmt: skip
    pairs = len(THESIS_PATTERN) + 1
    got = [_pattern_met(r) for _, r in seeds]
    verdict = "on both seeds" if all(g == pairs for g in got) else "**on neither**" if all(
        g < pairs for g in got) else "**on one seed only**"  # fmt: skip
    lines.append(
        "| the thesis's pattern of significant pairs (its preset; \"The thesis's "
        f'conditions") | {pairs} of {pairs} | '
        + " | ".join(f"{g} of {pairs}" if g == pairs else f"**{g} of {pairs}**" for g in got)
        + f" | {verdict} |"
    )
    met_rows += all(g == pairs for g in got)
    of = len(first) + 1
    counts = " | ".join(
        f"{sg[name]['met'] + (g == pairs)} of {of}" for (name, _), g in zip(seeds, got, strict=True)
    )
    lines.append(f"| goals met, the pattern with them | | {counts} | {met_rows} of {of} on both |")
    return "\n".join(lines)


def sweep_latency_table(folder: Path) -> str:
    """The sweep over latency (its summary.csv): the distracted path over D's, with its
    bootstrap 95 % interval, per mean latency, preset and mode."""
    with (folder / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    cols = [(p, m) for p in ("thesis", "recommended") for m in ("I", "S")]
    head = "| mean latency | " + " | ".join(f"{p} {m}" for p, m in cols) + " |"
    lines = [head, "| --- |" + " --- |" * len(cols)]
    for lat in sorted({float(r["p_latency_mean_s"]) for r in rows}):
        cells = []
        for p, m in cols:
            r = next(r for r in rows if r["p_preset"] == p and r["mode"] == m
                     and float(r["p_latency_mean_s"]) == lat)  # fmt: skip
            lo, mid, hi = (float(r[f"path_ratio_to_D{s}"]) for s in ("_lo", "", "_hi"))
            cells.append(f"{mid:.2f} [{lo:.2f}, {hi:.2f}]")
        lines.append(f"| {lat * 1000:.0f} ms | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The link faults of the faults sweep, in words: (summary column, name).
_FAULTS = (("p_faults_loss", "loss"), ("p_faults_duplicate", "duplicates"),
           ("p_faults_reorder", "reordering"), ("p_faults_burst", "outages"))  # fmt: skip


def _sweep_points(folder: Path) -> list[tuple[dict[str, dict[str, str]], list[str]]]:
    """A sweep's summary.csv by point: (its rows by mode, the cells every sweep table
    gives: the success rate of each mode, the distracted path over D's in I and in S
    with its bootstrap 95 % interval, and the focused false alarms in I and S)."""
    with (folder / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for point in dict.fromkeys(r["point"] for r in rows):
        by = {r["mode"]: r for r in rows if r["point"] == point}
        success = " / ".join(f"{100 * float(by[m]['success_rate']):.0f} %" for m in "DIS")
        paths = [
            f"{float(by[m]['path_ratio_to_D']):.2f} [{float(by[m]['path_ratio_to_D_lo']):.2f}, "
            f"{float(by[m]['path_ratio_to_D_hi']):.2f}]"
            for m in "IS"
        ]
        alarms = " / ".join(f"{100 * float(by[m]['false_alarm_share']):.1f} %" for m in "IS")
        out.append((by, [success, *paths, alarms]))
    return out


def sweep_faults_table(folder: Path) -> str:
    """The sweep over link faults (its summary.csv): per fault, the success rate of each
    mode, the distracted path over D's (I, S) and the focused false alarms (I, S), with
    the path's bootstrap 95 % interval."""

    def fault(r: dict[str, str]) -> str:
        on = [f"{name} {100 * float(r[c]):.0f} %" for c, name in _FAULTS if float(r[c]) > 0]
        return ", ".join(on) or "none"

    lines = [
        "| link fault | success D / I / S | path over D's, I | path over D's, S "
        "| focused samples with alpha < 0.5, I / S |",
        "| --- | --- | --- | --- | --- |",
    ]
    for by, cells in _sweep_points(folder):
        lines.append(f"| {fault(by['D'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sweep_distractor_table(folder: Path) -> str:
    """The sweep over where the distractor stands (its summary.csv): per bearing range
    and ``gaze_return_deg``, the success rate of each mode, the distracted path over D's
    (I, S) with its bootstrap 95 % interval and the focused false alarms (I, S)."""
    lines = [
        "| distractor's bearing from the table | return | success D / I / S "
        "| path over D's, I | path over D's, S | focused samples with alpha < 0.5, I / S |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for by, cells in _sweep_points(folder):
        lo, hi = (float(v) for v in by["D"]["p_study_distractor_azimuth_deg"].split(","))
        ret = float(by["D"]["p_inference_gaze_return_deg"])
        where = f"{lo:.0f}-{hi:.0f}°" + (" (the default)" if (lo, hi) == (70.0, 290.0) else "")
        turn = f"{ret:.0f}°" if ret > 0 else "off"
        lines.append(f"| {where} | {turn} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rates_table(results: Path) -> str:
    """The recommended preset's goals at three headset sample rates: 60 and 120 Hz
    (``rate-60``, ``rate-120``) beside the default 90 Hz (``seed-2020``), on the same
    trials."""
    runs = {"60 Hz": "rate-60", "90 Hz": "seed-2020", "120 Hz": "rate-120"}
    merged = {
        "variants": {
            name: Results(results / folder).summary["variants"]["recommended"]
            for name, folder in runs.items()
        }
    }
    return goals_markdown(merged).rstrip("\n")


def seed_audit_table(results: Path) -> str:
    """How often each goal is met on the audit's fresh seeds (``seed-audit/goals.csv``
    and ``pooled.json``, ``benchmarks/seed_audit.py``), beside the reported seeds."""
    from .seed_audit import audit_table, read_pooled, read_rows, reported_rows

    folder = results / "seed-audit"
    return audit_table(
        read_rows(folder / "goals.csv"), reported_rows(results), read_pooled(folder / "pooled.json")
    )


def seed_audit_kinds_table(results: Path) -> str:
    """The audit's goals per operator kind, all its seeds' trials pooled
    (``pooled.json``'s ``safety_goals_by_kind``)."""
    from .seed_audit import kinds_table, read_pooled

    return kinds_table(read_pooled(results / "seed-audit" / "pooled.json")).rstrip("\n")


def tables(results: Path = RESULTS) -> dict[str, str]:
    """Every table of docs/study.md by name, rendered from ``results``."""
    r20 = Results(results / "seed-2020")
    r21 = Results(results / "seed-2021")
    cups = Results(results / "three-cups")
    renders: dict[str, Callable[[], str]] = {
        "verdict": lambda: verdict_table(r20, r21),
        "goals-2020": lambda: goals_markdown(r20.summary).rstrip("\n"),
        "goals-2021": lambda: goals_markdown(r21.summary).rstrip("\n"),
        "kinds-recommended": lambda: kinds_markdown(r20.summary, "recommended").rstrip("\n"),
        "kinds-thesis": lambda: kinds_markdown(r20.summary, "thesis").rstrip("\n"),
        "kinds-recommended-2021": lambda: kinds_markdown(r21.summary, "recommended").rstrip("\n"),
        "conditions": lambda: conditions_table(r20),
        "pattern": lambda: pattern_table(r20, r21),
        "shared": lambda: shared_table(r20),
        "three-cups": lambda: cups_table(cups),
        "sweep-latency": lambda: sweep_latency_table(results / "sweep-latency"),
        "sweep-faults": lambda: sweep_faults_table(results / "sweep-faults"),
        "sweep-distractor": lambda: sweep_distractor_table(results / "sweep-distractor"),
        "sample-rates": lambda: rates_table(results),
        "seed-audit": lambda: seed_audit_table(results),
        "seed-audit-kinds": lambda: seed_audit_kinds_table(results),
    }
    return {k: f() for k, f in renders.items()}


def _block(name: str) -> re.Pattern[str]:
    n = re.escape(name)
    return re.compile(rf"(<!-- table {n} -->\n).*?(\n<!-- end table {n} -->)", re.S)


def stale(doc: Path = DOC, results: Path = RESULTS) -> list[str]:
    """The names of the tables of ``doc`` that differ from their rendering (or are
    missing from it)."""
    text = doc.read_text()
    out = []
    for name, table in tables(results).items():
        m = _block(name).search(text)
        if m is None or text[m.end(1) : m.start(2)] != table:
            out.append(name)
    return out


def _replacer(table: str) -> Callable[[re.Match[str]], str]:
    def sub(m: re.Match[str]) -> str:
        return m.group(1) + table + m.group(2)

    return sub


def write(doc: Path = DOC, results: Path = RESULTS) -> None:
    """Rewrite the tables of ``doc`` from ``results``."""
    text = doc.read_text()
    for name, table in tables(results).items():
        pattern = _block(name)
        if pattern.search(text) is None:
            raise SystemExit(f"{doc} has no markers for the table {name!r}")
        text = pattern.sub(_replacer(table), text)
    doc.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description="the tables of docs/study.md, from docs/results")
    ap.add_argument("--write", action="store_true", help="rewrite the tables")
    args = ap.parse_args()
    if args.write:
        write()
        print(f"rewrote the tables of {DOC}")
        return
    bad = stale()
    if bad:
        print(f"stale tables in {DOC}: {bad} (python -m {__spec__.name} --write)")
        sys.exit(1)
    print("the tables of docs/study.md match docs/results")


if __name__ == "__main__":
    main()
