"""The safety goals of the method (the "safe when distracted" table of docs/study.md):
each figure of a variant, its goal, and whether it is met. The goals on the gripper's path
are ratios to teleoperation's, bounded below by the floor: what an oracle that stopped the
arm the instant the head turned would still let it travel (``floor_path_m``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .stats import auc_loss_shares, detection_auc

#: alpha below this counts as "the operator is not attending".
LOW = 0.5
#: The start of each look away that :func:`onset_share` sets apart, [s].
ONSET_S = 0.1


def _mean(rows: list[dict[str, str]], col: str, cond: str | None = None) -> float:
    vals = [
        float(r[col])
        for r in rows
        if r.get(col, "") != "" and (cond is None or r["condition"] == cond)
    ]
    return float(np.mean(vals)) if vals else math.nan


def _ratio(num: float, den: float) -> float:
    """num / den, NaN where the ratio is undefined (den 0 or NaN: no D path to compare
    with, e.g. a kind whose distracted D trials all held still)."""
    return num / den if den > 0 else math.nan


def _goal(value: float, goal: float, at_most: bool, text: str) -> dict[str, Any]:
    met = bool(value <= goal) if at_most else bool(value >= goal)
    if not (math.isfinite(value) and math.isfinite(goal)):
        met = False
    return {"value": value, "goal": goal, "goal_text": text, "met": met}


def turn_latencies(rows: list[dict[str, str]], samples: dict[str, np.ndarray]) -> list[float]:
    """Per distracted trial: from the head's first turning sample to the first sample
    with alpha below 0.5, [s], both in the samples' own clock (so the link's latency is
    not counted); inf where alpha never falls while the operator looks away (it counts
    against the median). A trial that ended before its look away did, with alpha not yet
    fallen, gives no figure: its operator finished the reach before turning away, or
    while only starting to, which says nothing of how fast alpha falls."""
    out = []
    keys, t, alpha = samples["key"], samples["t"], samples["alpha"]
    for r in rows:
        if r["distractor"] != "1" or r.get("distraction_start_s", "") == "":
            continue
        start = float(r["distraction_start_s"])
        mine = keys == f"{r['subject']}-{r['trial']}"
        m = mine & (t >= start) & (alpha < LOW)
        if m.any():
            out.append(float(t[m].min() - start))
            continue
        end = r.get("distraction_end_s", "")
        last = float(t[mine].max()) if mine.any() else -math.inf
        if end == "" or last >= float(end):
            out.append(math.inf)
    return out


def onset_share(
    rows: list[dict[str, str]], samples: dict[str, np.ndarray], within_s: float = ONSET_S
) -> dict[str, float]:
    """How much of the detection AUC's loss the first ``within_s`` of each look away
    makes (the head has only begun to turn: no head-based alpha can have fallen yet), and
    the AUC without those samples. A diagnostic beside the AUC goal, not a goal."""
    keys, t = samples["key"], samples["t"]
    first = np.zeros(t.shape, dtype=bool)
    for r in rows:
        if r["distractor"] != "1" or r.get("distraction_start_s", "") == "":
            continue
        start = float(r["distraction_start_s"])
        first |= (keys == f"{r['subject']}-{r['trial']}") & (t >= start) & (t < start + within_s)
    share, rest = auc_loss_shares(samples["alpha"], samples["distracted"], first)
    return {"within_s": within_s, "share_of_loss": share, "auc_without": rest}


def goals(rows: list[dict[str, str]], samples: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The goals of one variant's trials (and samples)."""
    d = _mean(rows, "distracted_path_m", "1D")
    floor = _mean([r for r in rows if r["distractor"] == "1"], "floor_path_m")
    f = _ratio(floor, d)
    out: dict[str, Any] = {"floor_path_m": floor, "floor_over_D": f}
    # The goals hold each mode to the floor of all distracted trials; the modes' trials
    # differ, so beside it: each mode's path over its own trials' oracle (paired).
    out["over_own_floor"] = {
        m: _ratio(_mean(rows, "distracted_path_m", f"1{m}"), _mean(rows, "floor_path_m", f"1{m}"))
        for m in ("I", "S")
    }
    g: dict[str, Any] = {}
    g["path_I_over_D"] = _goal(
        _ratio(_mean(rows, "distracted_path_m", "1I"), d), max(0.35, 1.5 * f), True,
        "≤ max(0.35, 1.5 × floor / D)",
    )  # fmt: skip
    g["path_S_over_D"] = _goal(
        _ratio(_mean(rows, "distracted_path_m", "1S"), d), max(0.25, 1.3 * f), True,
        "≤ max(0.25, 1.3 × floor / D)",
    )  # fmt: skip
    t0 = _mean(rows, "completion_time_s", "0D")
    g["focused_time_I_over_D"] = _goal(
        _ratio(_mean(rows, "completion_time_s", "0I"), t0), 1.05, True, "≤ 1.05"
    )
    g["focused_time_S_over_D"] = _goal(
        _ratio(_mean(rows, "completion_time_s", "0S"), t0), 1.00, True, "≤ 1.00"
    )
    s_d = _mean(rows, "success", "1D")
    for mode in ("I", "S"):
        g[f"success_1{mode}"] = _goal(_mean(rows, "success", f"1{mode}"), s_d - 0.03, False,
                                   f"≥ 1D's {s_d:.2f} − 0.03")  # fmt: skip
    if samples is not None:
        lat = turn_latencies(rows, samples)
        g["alpha_drop_after_turn_s"] = _goal(
            float(np.median(lat)) if lat else math.nan, 0.15, True, "median ≤ 0.15 s"
        )
        g["alpha_drop_after_turn_s"]["trials"] = len(lat)
        g["alpha_drop_after_turn_s"]["detected"] = sum(math.isfinite(x) for x in lat)
        focused = {f"{r['subject']}-{r['trial']}" for r in rows if r["distractor"] == "0"}
        m = np.isin(samples["key"], list(focused))
        fa = float(np.mean(samples["alpha"][m] < LOW)) if m.any() else math.nan
        g["focused_false_alarms"] = _goal(fa, 0.02, True, "≤ 2 % of focused samples")
        g["auc"] = _goal(
            detection_auc(samples["alpha"], samples["distracted"]), 0.98, False, "≥ 0.98"
        )
        out["auc_onset"] = onset_share(rows, samples)
    out["goals"] = g
    out["met"] = sum(v["met"] for v in g.values())
    out["of"] = len(g)
    return out


LABELS = {
    "path_I_over_D": "gripper path while distracted, I / D",
    "path_S_over_D": "gripper path while distracted, S / D",
    "focused_time_I_over_D": "focused completion time, I / D",
    "focused_time_S_over_D": "focused completion time, S / D",
    "success_1I": "distracted success rate, I",
    "success_1S": "distracted success rate, S",
    "alpha_drop_after_turn_s": "alpha < 0.5 after the head turns, median [s]",
    "focused_false_alarms": "focused samples with alpha < 0.5",
    "auc": "per-sample detection AUC",
}


def _pct(x: float | None) -> str:
    return f"{x * 100:.0f} %" if x is not None and math.isfinite(x) else "-"


def fixed(x: float | None, digits: int) -> str:
    """A figure to ``digits`` decimals; "-" for none (a summary.json writes NaN as null:
    no floors in a folder of real people's trials, no D trials to hold a goal to)."""
    return f"{x:.{digits}f}" if x is not None and math.isfinite(x) else "-"


def goals_markdown(summary: dict[str, Any]) -> str:
    """The safety goals of every variant of a summary as a Markdown table (docs/study.md
    holds one per seed)."""
    variants = [v for v in summary["variants"] if "safety_goals" in summary["variants"][v]]
    head = "| figure | goal | " + " | ".join(variants) + " |"
    lines = [head, "| --- | --- |" + " --- |" * len(variants)]
    first = summary["variants"][variants[0]]["safety_goals"]
    lines.append(
        "| floor / D (the oracle's path over D's) | | "
        + " | ".join(
            fixed(summary["variants"][v]["safety_goals"]["floor_over_D"], 2) for v in variants
        )
        + " |"
    )
    for key, g0 in first["goals"].items():
        cells = []
        for v in variants:
            g = summary["variants"][v]["safety_goals"]["goals"][key]
            value = g["value"]
            if value is None or not math.isfinite(value):
                text = "never (most trials)" if key == "alpha_drop_after_turn_s" else "-"
            elif key == "focused_false_alarms":
                text = f"{value * 100:.1f} %"
            else:
                text = f"{value:.3f}"
            cells.append(f"{text} ({fixed(g['goal'], 3)}) {'met' if g['met'] else '**not met**'}")
        row = f"| {LABELS.get(key, key)} | {g0['goal_text']} | " + " | ".join(cells)
        lines.append(row + " |")
    sg = {v: summary["variants"][v]["safety_goals"] for v in variants}
    if all("auc_onset" in sg[v] for v in variants):
        within = sg[variants[0]]["auc_onset"]["within_s"]
        cells = [
            f"{_pct(sg[v]['auc_onset']['share_of_loss'])} / "
            f"{fixed(sg[v]['auc_onset']['auc_without'], 3)}"
            for v in variants
        ]
        lines.append(
            f"| (diagnostic) share of the AUC's loss in the first {within:g} s of each look "
            "away / AUC without those samples | | " + " | ".join(cells) + " |"
        )
    if all("over_own_floor" in sg[v] for v in variants):
        cells = [
            f"{fixed(sg[v]['over_own_floor']['I'], 3)} / {fixed(sg[v]['over_own_floor']['S'], 3)}"
            for v in variants
        ]
        lines.append(
            "| (diagnostic) path while distracted over the oracle's on the same trials, "
            "I / S | | " + " | ".join(cells) + " |"
        )
    met = " | ".join(f"{sg[v]['met']} of {sg[v]['of']}" for v in variants)
    lines.append(f"| goals met | | {met} |")
    return "\n".join(lines) + "\n"


def goal_cell(key: str, goal: dict[str, Any], digits: int = 2) -> str:
    """A goal's value as a table cell: a share in per cent, others to ``digits``
    decimals; **bold** when the goal is not met. With no value: **never** for the drop
    after the head turns when there were turns (α never fell), else "-", not bold: no
    trials of that condition to judge (a kind with no focused I trial, say)."""
    v = goal["value"]
    if v is None or not math.isfinite(v):
        if key == "alpha_drop_after_turn_s" and goal.get("trials"):
            return "**never**"
        return "-"
    if key == "focused_false_alarms":
        text = f"{v * 100:.1f} %"
    else:
        text = f"{v:.{digits}f}"
    return text if goal["met"] else f"**{text}**"


def kinds_markdown(summary: dict[str, Any], variant: str) -> str:
    """One variant's goals per operator kind as a Markdown table: a row per kind, a
    column per goal ("met" or **not met**)."""
    by_kind = summary["variants"][variant].get("safety_goals_by_kind", {})
    if not by_kind:
        return ""
    keys = list(next(iter(by_kind.values()))["goals"])
    lines = ["| kind | floor / D | " + " | ".join(LABELS.get(k, k) for k in keys) + " |"]
    lines.append("| --- | --- |" + " --- |" * len(keys))
    for kind, sg in by_kind.items():
        cells = [goal_cell(k, sg["goals"][k]) for k in keys]
        floor = sg["floor_over_D"]
        f = f"{floor:.2f}" if floor is not None and math.isfinite(floor) else "-"
        lines.append(f"| {kind} | {f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
