"""Figures (PNG) and report.html of a results folder (extra ``[study]``: matplotlib)."""

from __future__ import annotations

import html
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..trials.protocol import CONDITIONS


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _values(rows: list[dict[str, str]], variant: str, col: str, cond: str) -> np.ndarray:
    return np.asarray(
        [
            float(r[col])
            for r in rows
            if r["variant"] == variant and r["condition"] == cond and r[col] != ""
        ]
    )


def thesis_box(ax: Any, data: list[np.ndarray], labels: list[str]) -> None:
    """The thesis's box plot: box centred on the mean, height one standard deviation each
    way, whiskers from the minimum to the maximum."""
    for i, v in enumerate(data, start=1):
        if v.size == 0:
            continue
        m, s = float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0
        ax.add_patch(_rect(i, m, s))
        ax.plot([i, i], [v.min(), m - s], color="k", lw=1)
        ax.plot([i, i], [m + s, v.max()], color="k", lw=1)
        ax.plot([i - 0.15, i + 0.15], [v.min()] * 2, color="k", lw=1)
        ax.plot([i - 0.15, i + 0.15], [v.max()] * 2, color="k", lw=1)
        ax.plot([i - 0.3, i + 0.3], [m, m], color="tab:red", lw=2)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_xlim(0.4, len(labels) + 0.6)
    ax.autoscale_view()


def _rect(i: int, m: float, s: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((i - 0.3, m - s), 0.6, 2 * s, facecolor="tab:blue", alpha=0.35, edgecolor="k")


def write_report(
    folder: Path,
    rows: list[dict[str, str]],
    samples: dict[str, dict[str, np.ndarray]],
    summary: dict[str, Any],
) -> list[Path]:
    """Write the figures and report.html; returns the figure paths."""
    plt = _plt()
    variants = list(summary["variants"])
    figs = [
        _save(_completion_figure(plt, rows, variants), folder / "completion_time.png", plt),
        _save(_confidence_figure(plt, rows, variants), folder / "confidence.png", plt),
        _save(_traces_figure(plt, rows, samples, variants), folder / "alpha_traces.png", plt),
        _save(_roc_figure(plt, samples, summary, variants), folder / "roc.png", plt),
    ]
    if _has_answers(rows):
        figs.append(_save(_likert_figure(plt, rows, variants), folder / "likert.png", plt))
    (folder / "report.html").write_text(_html(summary, figs, heading(rows)))
    return figs


def _completion_figure(plt: Any, rows: list[dict[str, str]], variants: list[str]) -> Any:
    # One time axis for every panel: the variants run the same trials, and each variant
    # on a scale of its own read as if one were as slow as another.
    fig, axes = plt.subplots(len(variants), 2, figsize=(10, 3.6 * len(variants)), squeeze=False,
                             sharey=True)  # fmt: skip
    for r, v in enumerate(variants):
        data = [_values(rows, v, "completion_time_s", c) for c in CONDITIONS]
        thesis_box(axes[r][0], data, list(CONDITIONS))
        axes[r][0].set_title(f"{v}: mean ± sd, min–max (the thesis's style)")
        axes[r][1].boxplot(
            [d if d.size else np.array([np.nan]) for d in data], tick_labels=list(CONDITIONS)
        )
        axes[r][1].set_title(f"{v}: box plot (median, quartiles, 1.5 IQR)")
        axes[r][0].set_ylabel("completion time [s]")
    fig.tight_layout()
    return fig


def _has_answers(rows: list[dict[str, str]]) -> bool:
    return any(r.get("q1_ease", "") != "" or r.get("q2_quality", "") != "" for r in rows)


def _likert_figure(plt: Any, rows: list[dict[str, str]], variants: list[str]) -> Any:
    """The thesis's Figure 5.3: per condition, the answers to Q1 (left, blue) and Q2
    (right, green), as box plots (median, quartiles, whiskers to 1.5 IQR)."""
    shown = [v for v in variants if any(
        r["variant"] == v and r.get("q1_ease", "") != "" for r in rows)]  # fmt: skip
    fig, axes = plt.subplots(len(shown), 1, figsize=(8, 3.4 * len(shown)), squeeze=False)
    for ax, v in zip(axes[:, 0], shown, strict=True):
        conds = [c for c in CONDITIONS if _values(rows, v, "q1_ease", c).size]
        for k, (col, colour) in enumerate((("q1_ease", "tab:blue"), ("q2_quality", "tab:green"))):
            data = [_values(rows, v, col, c) for c in conds]
            pos = [i * 3 + k for i in range(len(conds))]
            b = ax.boxplot(data, positions=pos, widths=0.8, patch_artist=True)
            for patch in b["boxes"]:
                patch.set_facecolor(colour)
                patch.set_alpha(0.5)
        ax.set_xticks([i * 3 + 0.5 for i in range(len(conds))], conds)
        ax.set_ylim(0.5, 5.5)
        ax.set_yticks([1, 2, 3, 4, 5])
        ax.set_ylabel("answer (1-5)")
        ax.set_title(f"{v}: Q1 ease (blue, left) and Q2 quality (green, right)")
    fig.tight_layout()
    return fig


def _confidence_figure(plt: Any, rows: list[dict[str, str]], variants: list[str]) -> Any:
    fig, ax = plt.subplots(figsize=(max(6.0, 2.0 * len(variants)), 3.8))
    data, labels = [], []
    for v in variants:
        for c in ("0I", "1I"):
            data.append(_values(rows, v, "mean_alpha", c))
            labels.append(c)
    thesis_box(ax, data, labels)
    # Each variant's name once, under its pair of boxes (under each box they overlapped).
    for k, v in enumerate(variants):
        ax.text(2 * k + 1.5, -0.14, v, transform=ax.get_xaxis_transform(), ha="center",
                va="top")  # fmt: skip
    ax.set_ylabel("average alpha")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Average confidence, no distractor (0I) vs distractor (1I)")
    fig.tight_layout()
    return fig


def _traces_figure(
    plt: Any,
    rows: list[dict[str, str]],
    samples: dict[str, dict[str, np.ndarray]],
    variants: list[str],
) -> Any:
    # The same trials in every variant, on one time axis; each trial's look away shaded
    # in its line's colour (in one red, three overlapping looks away could not be told
    # apart).
    fig, axes = plt.subplots(len(variants), 1, figsize=(9, 2.8 * len(variants)), squeeze=False,
                             sharex=True)  # fmt: skip
    for r, v in enumerate(variants):
        ax = axes[r][0]
        s = samples.get(v, {})
        picks = [row for row in rows if row["variant"] == v and row["distractor"] == "1"][:3]
        for row in picks if s else []:
            m = s["key"] == f"{row['subject']}-{row['trial']}"
            label = f"subject {row['subject']} trial {row['trial']} ({row['mode']})"
            (line,) = ax.plot(s["t"][m], s["alpha"][m], lw=1.2, label=label)
            if row["distraction_start_s"]:
                # (no end: a look away that never ends, written as an empty cell, lasts
                # to the trial's end)
                end_cell = row.get("distraction_end_s", "")
                end = float(end_cell) if end_cell else float(row["completion_time_s"])
                start = float(row["distraction_start_s"])
                ax.axvspan(start, end, color=line.get_color(), alpha=0.12, lw=0)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("alpha")
        ax.set_title(f"{v}: alpha over distractor trials (shaded in its colour: each"
                     " trial's look away)")  # fmt: skip
        if picks:
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="lower left")
    axes[-1][0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def _roc_figure(
    plt: Any,
    samples: dict[str, dict[str, np.ndarray]],
    summary: dict[str, Any],
    variants: list[str],
) -> Any:
    from .stats import roc_curve

    fig, ax = plt.subplots(figsize=(4.5, 4.2))
    for v in variants:
        s = samples.get(v)
        if s is None:
            continue
        fpr, tpr = roc_curve(s["alpha"], s["distracted"])
        auc = summary["variants"][v].get("auc")
        ax.plot(fpr, tpr, label=f"{v} (AUC {auc:.3f})" if isinstance(auc, float) else v)
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.set_title("alpha as a distraction detector")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _num(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 and x != 0 else f"{x:.{digits}f}"
    return html.escape(str(x))


#: Column headings of the report's tables, in words.
HEADINGS = {
    "a": "condition A",
    "b": "condition B",
    "n_a": "trials A",
    "n_b": "trials B",
    "mean_a": "mean A",
    "mean_b": "mean B",
    "median_a": "median A",
    "median_b": "median B",
    "t_student": "t (Student)",
    "p_student": "p (Student, as the thesis)",
    "p_welch": "p (Welch)",
    "p_welch_holm": "p (Welch, Holm-adjusted over the six pairs)",
    "cohens_d": "Cohen's d",
    "significant_thesis": "significant at the thesis's threshold",
    "U": "Mann-Whitney U",
    "p": "p (Mann-Whitney, two-sided)",
    "p_holm": "p (Holm-adjusted)",
}
T_COLUMNS = ("a", "b", "n_a", "n_b", "mean_a", "mean_b", "t_student", "p_student", "p_welch",
             "p_welch_holm", "cohens_d", "significant_thesis")  # fmt: skip
RANK_COLUMNS = ("a", "b", "n_a", "n_b", "median_a", "median_b", "U", "p", "p_holm")
FIGURE_TITLES = {
    "completion_time": "Completion time by condition",
    "confidence": "Average confidence (alpha) in mode I",
    "alpha_traces": "Alpha over time, distracted trials",
    "roc": "Detection of distraction from per-sample alpha (ROC)",
    "likert": "The questionnaire's answers (thesis Figure 5.3)",
}


def _table(tests: list[dict[str, Any]], cols: tuple[str, ...] = T_COLUMNS) -> str:
    head = "".join(f"<th>{html.escape(HEADINGS.get(c, c))}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{_num(t.get(c))}</td>" for c in cols) + "</tr>" for t in tests
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{c}: {n}" for c, n in counts.items() if n)


def _mixed(m: dict[str, Any]) -> str:
    if "skipped" in m:
        return f"<p>Mixed model: not fitted ({html.escape(str(m['skipped']))}).</p>"
    rows = "".join(
        f"<tr><td style='text-align:left'>{html.escape(k)}</td><td>{_num(v['estimate'])}</td>"
        f"<td>{_num(v['se'])}</td><td>{_num(v['p'])}</td></tr>"
        for k, v in m["fixed"].items()
    )
    note = "" if m["converged"] else " <b>The fit did not converge: read it with care.</b>"
    return (
        "<p>Linear mixed model of the completion time over the thesis's 2x2, with a random "
        f"intercept per subject ({m['subjects']} subjects, {m['trials']} trials; "
        f"statsmodels MixedLM, REML): subjects' intercept variance "
        f"{_num(m['subject_variance'])} s², residual {_num(m['residual_variance'])} s².{note}"
        "</p><table><tr><th>effect [s]</th><th>estimate</th><th>standard error</th>"
        f"<th>p</th></tr>{rows}</table>"
    )


def _markdown_table(md: str) -> str:
    """One of :mod:`.goals`' Markdown tables as HTML: ``**x**`` bold, "nan" as "-"."""
    lines = [ln for ln in md.strip().splitlines() if ln.startswith("|")]
    if not lines:
        return ""

    def cells(line: str) -> list[str]:
        out = []
        # Between the outer pipes, each pipe ends a cell: an empty cell ("| |") is one
        # cell too (split on " | " it merged with the next, shifting the row).
        for c in re.split(r"(?<!\\)\|", line.strip()[1:-1]):
            c = c.replace("\\|", "|")
            c = html.escape(c.strip().replace("nan", "-"))
            out.append(re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", c))
        return out

    head = "".join(f"<th>{c}</th>" for c in cells(lines[0]))
    body = "".join(
        "<tr>" + "".join(f"<td>{c}</td>" for c in cells(ln)) + "</tr>" for ln in lines[2:]
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _goals_html(summary: dict[str, Any]) -> str:
    """The safety goals of every variant (docs/study.md's table), first in the report:
    they are what the method is for."""
    from .goals import goals_markdown

    if not any("safety_goals" in v for v in summary["variants"].values()):
        return ""
    return (
        "<h2>Safe when distracted: the goals</h2><p>Each cell: the figure, in parentheses "
        "the goal it is held to, and whether it is met. The floor is the path an oracle "
        "that stopped the arm the instant the head began to turn away would still let the "
        "gripper travel; the path goals are ratios to teleoperation's (D), bounded by it "
        "(docs/study.md).</p>" + _markdown_table(goals_markdown(summary))
    )


def _kinds_html(summary: dict[str, Any], variant: str) -> str:
    """A variant's goals per operator kind (bold: not met), when it has more than one."""
    from .goals import kinds_markdown

    md = kinds_markdown(summary, variant)
    if not md:
        return ""
    return (
        "<h3>The goals per operator kind (bold: not met; -: no trial of the kind in that "
        "condition to judge; never: alpha never fell while it looked away)</h3>"
        + _markdown_table(md)
    )


#: The report's title and line for the study's own trials.
IN_SILICO = ("The thesis's study, in silico", "")


def heading(rows: list[dict[str, str]]) -> tuple[str, str]:
    """The report's title, and a line on what its trials are, from who ran them: the
    study's simulated operators, the console's experiment mode (people, or its simulated
    operator), or recordings played in the cell (``aa sim --trace --out``: each trial's
    operator is its file)."""
    who = {r.get("operator", "") for r in rows}
    if any(r.get("variant") == "console" for r in rows):
        if who <= {"simulated"}:
            return ("The thesis's study at the console, with its simulated operator",
                    "")  # fmt: skip
        return (
            "The thesis's study, with people at the console",
            "Real subjects, in the console's experiment mode (docs/console.md).",
        )
    if who <= {"simulated"}:
        return IN_SILICO
    return (
        "Recorded operators, played in the simulated cell",
        "Each recording played open loop in each mode (aa sim --trace, docs/sim.md): the "
        "person did not see this arm, so the completion times and the successes say less "
        "than a study's; the paths while the operator looks away and the confidence's "
        "figures mean the same.",
    )


def _html(summary: dict[str, Any], figs: list[Path], title: tuple[str, str] = IN_SILICO) -> str:
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;font-size:13px;margin:0.5em 0 1.5em}"
        "td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}"
        "td:first-child,th:first-child{text-align:left}img{max-width:100%}"
    )
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>adaptive-autonomy study</title><style>{style}</style></head><body>",
        f"<h1>{html.escape(title[0])}</h1>",
        f"<p>{html.escape(title[1])}</p>" if title[1] else "",
        "<p>Two-tailed t-tests over the thesis's six pairs (Student, as the thesis; Welch; "
        "Holm over the six Welch p-values; Cohen's d). The thesis judged significance at "
        f"p &lt; {summary['threshold']}.</p>",
    ]
    if "calibration" in summary:
        c = summary["calibration"]
        parts.append(
            f"<p>Calibrated variant: d0 = {_num(c.get('d0'))} m, s0 = {_num(c.get('s0'))} m, "
            f"chosen for the best detection AUC ({_num(c.get('auc'))}) on {c.get('trials')} "
            f"calibration trials of seed {c.get('seed')}, not on the trials reported here.</p>"
        )
    options = summary.get("recommended_options")
    if options and "recommended" in summary["variants"]:
        said = ", ".join(f"{k} = {v}" for k, v in options.items())
        parts.append(
            "<p>Recommended variant: the recommended preset with "
            f"{html.escape(said)} (config.toml, [recommended_inference]).</p>"
        )
    parts.append(_goals_html(summary))
    for name, v in summary["variants"].items():
        sa, dt = v["safety"], v["detection_time"]
        parts.append(f"<h2>Variant: {html.escape(name)}</h2>")
        parts.append(_kinds_html(summary, name))
        if dt["trials"] and dt.get("with_bell", dt["trials"]) == 0:
            bell = (
                f"the {dt['trials']} 1I trials had no bell (their look aways are the "
                "recordings' own): the drop after the head turns is in the goals table"
            )
        else:
            bell = (
                f"alpha fell below the threshold after the bell in {dt['detected']} of "
                f"{dt['trials']} 1I trials (median {_num(dt['median_s'])} s)"
            )
        parts.append(
            f"<p>{v['trials']} trials ({html.escape(_counts(v['counts']))}), success rate "
            f"{_num(v['success_rate'])}; detection AUC of per-sample alpha "
            f"{_num(v.get('auc'))}; gripper path while distracted: 1I "
            f"{_num(sa['path_1I_mean_m'])} m vs 1D {_num(sa['path_1D_mean_m'])} m (Welch p "
            f"{_num(sa.get('p_welch'))}); {bell}.</p>"
        )
        if "shared" in v:
            sh = v["shared"]
            parts.append(
                "<h3>Mode S (shared)</h3>"
                f"<p>Gripper path while distracted: 1S {_num(sa.get('path_1S_mean_m'))} m "
                f"(Welch p vs 1I {_num(sa.get('p_welch_1S_1I'))}, vs 1D "
                f"{_num(sa.get('p_welch_1S_1D'))}); mean autonomy alpha "
                f"{_num(sh['mean_auto_alpha'])}, helpfulness {_num(sh['mean_helpfulness'])}, "
                f"friendliness {_num(sh['mean_friendliness'])}, prediction accuracy "
                f"{_num(sh['prediction_accuracy'])} (on the same trials: memory-based "
                f"{_num(sh['predictors'].get('memory_mean'))}, amnesic "
                f"{_num(sh['predictors'].get('amnesic_mean'))}, Wilcoxon p "
                f"{_num(sh['predictors'].get('wilcoxon_p'))}).</p>"
                + _table(v["completion_time_shared"])
            )
        parts.append("<h3>Completion time [s]</h3>" + _table(v["completion_time"]))
        if "mixed_model" in v:
            parts.append(_mixed(v["mixed_model"]))
        parts.append("<h3>Average confidence</h3>" + _table(v["mean_alpha"]))
        for q, label in (("q1_ease", "Q1: ease"), ("q2_quality", "Q2: quality")):
            if q in v:
                parts.append(
                    f"<h3>Questionnaire, {label} (1-5)</h3><p>Mann-Whitney U tests over the "
                    "thesis's six pairs, ours: the thesis ran no test on the answers (it "
                    "says t-tests do not suit them).</p>" + _table(v[q], RANK_COLUMNS)
                )
    for f in figs:
        name = html.escape(FIGURE_TITLES.get(f.stem, f.stem.replace("_", " ")))
        parts.append(f"<h2>{name}</h2><img src='{html.escape(f.name)}'>")
    parts.append("</body></html>")
    return "\n".join(parts)
