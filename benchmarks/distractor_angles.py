"""How far from the work a study's distractor stands, as the operator's head sees it:
for each distracted trial of the plan, the angle at the head between the cup and the
distractor sphere, per ``distractor_azimuth_deg`` range (docs/study.md, "A distractor
near the work"). A head turns only part of a gaze shift (``head_gain``), so a distractor
50 deg from the cup leaves the head some 30-45 deg from it, inside the gaze cone.

    .venv/bin/python benchmarks/distractor_angles.py --seed 7 --seed 11
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from adaptive_autonomy.operators.models import HEAD_POSITION
from adaptive_autonomy.sim import Cell
from adaptive_autonomy.study import StudyConfig, plan_trials

RANGES = ((70.0, 290.0), (70.0, 100.0), (50.0, 70.0))


def angles(config: StudyConfig, cell: Cell) -> np.ndarray:
    """The cup-to-distractor angle at the head of every distracted trial, [deg]."""
    head = np.asarray(HEAD_POSITION)
    out = []
    for spec in plan_trials(config):
        if spec.distraction is None:
            continue
        cell.reset(seed=spec.seed)
        a = np.asarray(spec.distraction.position) - head
        b = np.asarray(cell.cup_poses()[0].position) - head
        out.append(np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))))
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, action="append", help="a plan's seed (default 2020)")
    args = ap.parse_args(argv)
    cell = Cell()
    print("| bearing from the table | seed | trials | least | 10th percentile | median | most |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for lo, hi in RANGES:
        for seed in args.seed or [2020]:
            cfg = StudyConfig(seed=seed, calibrate=False, distractor_azimuth_deg=(lo, hi))
            a = angles(cfg, cell)
            p10, mid = np.percentile(a, 10), np.median(a)
            print(f"| {lo:.0f}-{hi:.0f}° | {seed} | {a.size} | {a.min():.0f}° | {p10:.0f}° | "
                  f"{mid:.0f}° | {a.max():.0f}° |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
