"""The study's reach under each link fault (docs/sim.md, "Link faults"): the focused
trials of the default population, in modes D, I and S with the recommended preset, on
a faultless link and under loss, duplicates, reordering and bursts at 10 % and 30 %.

Run: ``python -m adaptive_autonomy.study.faults [--jobs N]``; prints the Markdown table.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from ..operators.latency import LinkFaults
from ..presets import preset
from ..trials import StudyConfig, plan_trials
from .runner import run_trials

#: The faults of the table, by name.
FAULTS: dict[str, LinkFaults] = {
    "none": LinkFaults(),
    **{f"loss {p:.0%}": LinkFaults(loss=p) for p in (0.1, 0.3)},
    **{f"duplicates {p:.0%}": LinkFaults(duplicate=p) for p in (0.1, 0.3)},
    **{f"reordering {p:.0%}": LinkFaults(reorder=p) for p in (0.1, 0.3)},
    **{f"bursts {p:.0%} (0.3 s)": LinkFaults(burst=p) for p in (0.1, 0.3)},
}


def fault_rows(
    jobs: int = 1, seed: int = 2020, subjects: int = 6, trials: int = 9
) -> list[tuple[str, str, float, float]]:
    """(fault, mode, success rate, mean completion time [s]) for each fault and mode."""
    base = StudyConfig(
        seed=seed, subjects=subjects, trials=trials, distractor_probability=0.0,
        calibrate=False, recommended=False,
    )  # fmt: skip
    behaviour = preset("recommended")
    out = []
    for name, faults in FAULTS.items():
        cfg = replace(base, faults=faults)
        outcomes = run_trials(plan_trials(cfg), cfg, "recommended", behaviour, jobs)
        for mode in ("D", "I", "S"):
            rows = [o.row for o in outcomes if o.row["mode"] == mode]
            ok = np.array([r["success"] for r in rows], dtype=float)
            t = np.array([r["completion_time_s"] for r in rows], dtype=float)
            out.append((name, mode, float(ok.mean()), float(t.mean())))
    return out


def fault_table(rows: list[tuple[str, str, float, float]]) -> str:
    """The rows as a Markdown table: a row per fault, success and time per mode."""
    modes = ("D", "I", "S")
    lines = ["| link fault | " + " | ".join(f"{m}: success, time [s]" for m in modes) + " |"]
    lines.append("| --- |" + " --- |" * len(modes))
    by = {(f, m): (s, t) for f, m, s, t in rows}
    for name in dict.fromkeys(f for f, _, _, _ in rows):
        cells = [f"{by[name, m][0]:.0%}, {by[name, m][1]:.2f}" for m in modes]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--seed", type=int, default=2020, help="the study's seed (default 2020)")
    args = ap.parse_args()
    print(fault_table(fault_rows(args.jobs, args.seed)), end="")


if __name__ == "__main__":
    main()
