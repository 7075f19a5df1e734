"""The safety goals of the method (the "safe when distracted" table of docs/study.md):
each figure of a variant, its goal, and whether it is met. The goals on the gripper's path
are ratios to teleoperation's, bounded below by the floor: what an oracle that stopped the
arm the instant the head turned would still let it travel (``floor_path_m``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .stats import detection_auc

#: alpha below this counts as "the operator is not attending".
LOW = 0.5


def _mean(rows: list[dict[str, str]], col: str, cond: str | None = None) -> float:
    vals = [
        float(r[col])
        for r in rows
        if r.get(col, "") != "" and (cond is None or r["condition"] == cond)
    ]
    return float(np.mean(vals)) if vals else math.nan


def _goal(value: float, goal: float, at_most: bool, text: str) -> dict[str, Any]:
    met = bool(value <= goal) if at_most else bool(value >= goal)
    if not (math.isfinite(value) and math.isfinite(goal)):
        met = False
    return {"value": value, "goal": goal, "goal_text": text, "met": met}


def turn_latencies(rows: list[dict[str, str]], samples: dict[str, np.ndarray]) -> list[float]:
    """Per distracted trial: from the head's first turning sample to the first sample
    with alpha below 0.5, [s], both in the samples' own clock (so the link's latency is
    not counted); trials where alpha never falls are left out."""
    out = []
    keys, t, alpha = samples["key"], samples["t"], samples["alpha"]
    for r in rows:
        if r["distractor"] != "1" or r.get("distraction_start_s", "") == "":
            continue
        start = float(r["distraction_start_s"])
        m = (keys == f"{r['subject']}-{r['trial']}") & (t >= start) & (alpha < LOW)
        if m.any():
            out.append(float(t[m].min() - start))
    return out


def goals(rows: list[dict[str, str]], samples: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The goals of one variant's trials (and samples)."""
    d = _mean(rows, "distracted_path_m", "1D")
    floor = _mean([r for r in rows if r["distractor"] == "1"], "floor_path_m")
    f = floor / d if d > 0 else math.nan
    out: dict[str, Any] = {"floor_path_m": floor, "floor_over_D": f}
    g: dict[str, Any] = {}
    g["path_I_over_D"] = _goal(
        _mean(rows, "distracted_path_m", "1I") / d, max(0.35, 1.5 * f), True,
        "≤ max(0.35, 1.5 × floor / D)",
    )  # fmt: skip
    g["path_S_over_D"] = _goal(
        _mean(rows, "distracted_path_m", "1S") / d, max(0.25, 1.3 * f), True,
        "≤ max(0.25, 1.3 × floor / D)",
    )  # fmt: skip
    t0 = _mean(rows, "completion_time_s", "0D")
    g["focused_time_I_over_D"] = _goal(
        _mean(rows, "completion_time_s", "0I") / t0, 1.05, True, "≤ 1.05"
    )
    g["focused_time_S_over_D"] = _goal(
        _mean(rows, "completion_time_s", "0S") / t0, 1.00, True, "≤ 1.00"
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
        focused = {f"{r['subject']}-{r['trial']}" for r in rows if r["distractor"] == "0"}
        m = np.isin(samples["key"], list(focused))
        fa = float(np.mean(samples["alpha"][m] < LOW)) if m.any() else math.nan
        g["focused_false_alarms"] = _goal(fa, 0.02, True, "≤ 2 % of focused samples")
        g["auc"] = _goal(
            detection_auc(samples["alpha"], samples["distracted"]), 0.98, False, "≥ 0.98"
        )
    out["goals"] = g
    out["met"] = sum(v["met"] for v in g.values())
    out["of"] = len(g)
    return out
