"""What the tools' two readings of a head tracker's noise give (``samples_io``: the
one-sample jitter, ``head_jitter_deg``, and the wander 45 ms apart, ``head_wander_deg``)
on the traces written apart (``independent_traces.py``) and on the study's operators,
and whether the warning of a smoothing tracker (``wander_fix``) would fire there, with
the recommended preset. Prints two markdown tables; writes nothing.

    .venv/bin/python benchmarks/wander_read.py [--seed 7] [--trials 30]
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

import independent_traces as it
from adaptive_autonomy.presets import preset
from adaptive_autonomy.samples_io import head_jitter_deg, head_wander_deg, lead_noise
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import cell_for, run_trial
from adaptive_autonomy.trials.protocol import plan_trials

X = (1.0, 0.0, 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7, help="the study's seed (a tuning one)")
    ap.add_argument("--trials", type=int, default=30, help="trials of each trace")
    args = ap.parse_args()
    if args.seed in (2020, 2021):
        ap.error("2020 and 2021 are the reported seeds: read on others")
    behaviour = preset("recommended")
    cfg = behaviour.inference

    print("| traces written apart | jitter [deg] | wander at 45 ms [deg] | ratio | warned |")
    print("| --- | --- | --- | --- | --- |")
    for label, kw in it.CONDITIONS:
        m = it.trace(1, args.trials, **kw)  # type: ignore[arg-type]
        j, w = head_jitter_deg(X, m[:, 4:8]), head_wander_deg(X, m[:, 0], m[:, 4:8])
        found = lead_noise(cfg, m[:, 4:8], m[:, 0])
        warned = "no" if found is None else f"yes: {found.fix}"
        print(f"| {label} | {j:.2f} | {w:.2f} | {w / j:.2f} | {warned} |")

    study = StudyConfig(seed=args.seed, calibrate=False)
    cell = cell_for(study.cups)
    worst: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
    for spec in plan_trials(study):
        t: list[float] = []
        q: list[np.ndarray] = []

        def keep(sample, command, robot, t=t, q=q):  # type: ignore[no-untyped-def]
            t.append(float(sample.t))
            q.append(sample.head.wxyz)

        run_trial(spec, study, "recommended", behaviour, cell=cell, listeners=[keep])
        ts, qs = np.array(t), np.array(q)
        j, w = head_jitter_deg(X, qs), head_wander_deg(X, ts, qs)
        row = worst[spec.kind]
        row[0], row[1] = max(row[0], w), max(row[1], w / j)
        row[2] += lead_noise(cfg, qs, ts) is not None
    print()
    print(f"| the study's operators (seed {args.seed}), every trial | most wander at 45 ms "
          "[deg] | most ratio to the jitter | trials warned of |")  # fmt: skip
    print("| --- | --- | --- | --- |")
    for kind, (w, r, n) in sorted(worst.items()):
        print(f"| {kind} | {w:.2f} | {r:.2f} | {int(n)} |")


if __name__ == "__main__":
    main()
