"""Where the per-sample detection AUC loses, from a results folder's samples.csv (`aa
experiment --out DIR`, or `benchmarks/tune_preset.py --out DIR` on a tuning seed): the
AUC with the samples of the first ``--onset`` seconds of each look away left out (the
head has only begun to turn: the study's diagnostic, ``study.goals.onset_share``), with
the focused samples of the first seconds after each look away left out (alpha coming back
over the release ramp while the samples are labelled focused), and with both; and alpha's
quantiles in each group.

    .venv/bin/python benchmarks/tune_preset.py --seed 7 --out results-7
    .venv/bin/python benchmarks/auc_split.py results-7
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from adaptive_autonomy.study.stats import detection_auc


def since_edges(key: np.ndarray, t: np.ndarray, away: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample (in a trial's time order): the time since its look away began (inf
    for a focused sample) and since the last look away ended (inf for a distracted one,
    or before any)."""
    since_start = np.full(t.shape, np.inf)
    since_end = np.full(t.shape, np.inf)
    start = end = -np.inf
    for i in range(t.size):
        new = i == 0 or key[i] != key[i - 1]
        if new:
            start = end = -np.inf
        if away[i] and (new or not away[i - 1]):
            start = t[i]
        if not away[i] and not new and away[i - 1]:
            end = t[i]
        if away[i]:
            since_start[i] = t[i] - start
        else:
            since_end[i] = t[i] - end
    return since_start, since_end


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("results", type=Path, help="a results folder with samples.csv")
    ap.add_argument("--variant", default="recommended", help="the variant (default recommended)")
    ap.add_argument("--onset", type=float, default=0.1, help="onset to leave out [s] (0.1)")
    args = ap.parse_args(argv)
    path = args.results / "samples.csv"
    if not path.is_file():
        ap.error(f"{path}: no such file (aa experiment --out writes it)")
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["variant"] == args.variant]
    if not rows:
        ap.error(f"{path}: no samples of the variant {args.variant!r}")
    rows.sort(key=lambda r: (int(r["subject"]), int(r["trial"]), float(r["t"])))
    key = np.array([f"{r['subject']}-{r['trial']}" for r in rows])
    t = np.array([float(r["t"]) for r in rows])
    alpha = np.array([float(r["alpha"]) for r in rows])
    away = np.array([r["distracted"] == "1" for r in rows])
    since_start, since_end = since_edges(key, t, away)
    onset = away & (since_start < args.onset)

    print(f"{path}, {args.variant}: {away.sum()} distracted and {(~away).sum()} focused samples")
    print("| samples left out | AUC |")
    print("| --- | --- |")
    print(f"| none | {detection_auc(alpha, away):.4f} |")
    for w in (0.5, 1.0, 2.0):
        keep = ~(~away & (since_end < w))
        print(f"| focused, the first {w:g} s after each look away | "
              f"{detection_auc(alpha[keep], away[keep]):.4f} |")  # fmt: skip
    keep = ~onset
    print(f"| distracted, the first {args.onset:g} s of each look away | "
          f"{detection_auc(alpha[keep], away[keep]):.4f} |")  # fmt: skip
    keep = ~onset & ~(~away & (since_end < 1.0))
    print(f"| both ({args.onset:g} s and 1 s) | {detection_auc(alpha[keep], away[keep]):.4f} |")
    print()
    print("| samples | alpha: 10 % | 25 % | 50 % | 75 % | 90 % |")
    print("| --- | --- | --- | --- | --- | --- |")
    groups = (
        (f"distracted, the first {args.onset:g} s of a look away", onset),
        ("distracted, later", away & ~onset),
        ("focused, within 1 s after a look away", ~away & (since_end < 1.0)),
        ("focused, the others", ~away & ~(since_end < 1.0)),
    )
    for name, m in groups:
        q = np.quantile(alpha[m], [0.1, 0.25, 0.5, 0.75, 0.9]) if m.any() else [np.nan] * 5
        print(f"| {name} ({m.sum()}) | " + " | ".join(f"{x:.4f}" for x in q) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
