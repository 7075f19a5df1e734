"""Compare two runs of the same study (two results folders of ``aa experiment``, e.g.
before and after a change to the simulator): per variant and condition, the mean
completion time and the distracted gripper path of the new run against the old run's
bootstrap 95 % interval; the success rates, the detection AUC, and the safety goals met.
Prints a Markdown table (docs/sim.md, "The faster simulator").

    .venv/bin/python benchmarks/compare_study.py OLD_FOLDER NEW_FOLDER
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "trials.csv").open() as fh:
        return [r for r in csv.DictReader(fh) if r["variant"] != "calibration"]


def _ci(values: list[float], rng: np.random.Generator) -> tuple[float, float, float]:
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    means = x[rng.integers(0, x.size, size=(4000, x.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(x.mean()), float(lo), float(hi)


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def compare(old: Path, new: Path) -> tuple[list[tuple[str, ...]], int, int]:
    """The table's rows, and how many of the new means fall inside the old intervals."""
    a, b = _rows(old), _rows(new)
    rng = np.random.default_rng(0)
    out: list[tuple[str, ...]] = []
    inside = total = 0
    variants = sorted({r["variant"] for r in a}, key=["thesis", "calibrated", "recommended"].index)
    for variant in variants:
        for cond in ("0D", "0I", "0S", "1D", "1I", "1S"):
            ra = [r for r in a if r["variant"] == variant and r["condition"] == cond]
            rb = [r for r in b if r["variant"] == variant and r["condition"] == cond]
            if not ra or not rb:
                continue
            figures = [("completion time [s]", "completion_time_s")]
            if cond.startswith("1"):
                figures.append(("distracted path [m]", "distracted_path_m"))
            for label, col in figures:
                m, lo, hi = _ci([float(r[col]) for r in ra if r[col] != ""], rng)
                mb = _mean([float(r[col]) for r in rb if r[col] != ""])
                ok = lo <= mb <= hi
                inside += ok
                total += 1
                out.append((variant, cond, label, f"{m:.3f} [{lo:.3f}, {hi:.3f}]", f"{mb:.3f}",
                            "yes" if ok else "**no**"))  # fmt: skip
    sa = json.loads((old / "summary.json").read_text())["variants"]
    sb = json.loads((new / "summary.json").read_text())["variants"]
    for variant in variants:
        for key, label in (("success_rate", "success rate"), ("auc", "detection AUC")):
            out.append((variant, "all", label, f"{sa[variant][key]:.3f}", f"{sb[variant][key]:.3f}",
                        ""))  # fmt: skip
        ga, gb = sa[variant]["safety_goals"], sb[variant]["safety_goals"]
        met_a = sum(bool(g.get("met")) for g in ga["goals"].values())
        met_b = sum(bool(g.get("met")) for g in gb["goals"].values())
        out.append((variant, "all", "safety goals met", f"{met_a} of {len(ga['goals'])}",
                    f"{met_b} of {len(gb['goals'])}", ""))  # fmt: skip
    return out, inside, total


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    args = ap.parse_args(argv)
    rows, inside, total = compare(args.old, args.new)
    print("| variant | condition | figure | old: mean [95 % CI] | new: mean | inside |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print(f"\n{inside} of {total} new means fall inside the old run's 95 % intervals.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
