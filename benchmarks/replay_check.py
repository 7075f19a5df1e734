"""Open loop against closed loop: the default study's operators taped in their D trials
(as the study runs them: the link, the operator's view of the arm, its seed) and played
back open loop in D, I and S (``aa sim --trace``'s ``RecordedOperator``,
``study/recorded.py``), held to the study's goals, beside the study's own closed-loop
figures of the same seed (docs/results/seed-<seed>/summary.json). It says how far the
goals of a set of recordings, which is all a held-out set of traces can give, are from
what the same operators do when they see the arm.

    .venv/bin/python benchmarks/replay_check.py                 # seed 2020, both presets
    .venv/bin/python benchmarks/replay_check.py --limit 30      # the first 30 trials
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from adaptive_autonomy.cli.common import progress_bar
from adaptive_autonomy.operators.recorded import RecordedOperator, from_arrays
from adaptive_autonomy.presets import preset
from adaptive_autonomy.sim import Cell
from adaptive_autonomy.study.analysis import analyze
from adaptive_autonomy.study.goals import LABELS
from adaptive_autonomy.study.recorded import run_recording
from adaptive_autonomy.study.runner import write_samples, write_trials
from adaptive_autonomy.trials.config import StudyConfig
from adaptive_autonomy.trials.protocol import plan_trials
from adaptive_autonomy.trials.session import Session, SessionConfig

ROOT = Path(__file__).resolve().parents[1]


class Taped:
    """The operator, its samples kept as it makes them."""

    def __init__(self, operator: Any):
        self.operator, self.made = operator, []

    def reset(self, robot: Any, rng: Any) -> None:
        self.operator.reset(robot, rng)

    def sample(self, t: float, robot: Any) -> Any:
        s = self.operator.sample(t, robot)
        self.made.append(s)
        return s

    def distraction_interval(self) -> Any:
        return self.operator.distraction_interval()


#: A tape runs this long past the D trial's success and the end of its look away, [s].
TAIL_S = 1.0


def tape(spec: Any, config: StudyConfig, cell: Cell) -> tuple[Any, tuple[float, float]]:
    """A trial's operator taped in mode D, and the cup its seed draws. The tape goes on
    past the trial's success until the operator has looked back (and ``TAIL_S``): a D
    trial may succeed while its operator still looks away (the hand runs on), and a
    recording that ends there holds I's and S's arm for good, by design."""
    cfg = SessionConfig(mode="D", seconds=config.time_limit_s,
                        sample_rate_hz=config.sample_rate_hz, latency=config.latency,
                        faults=config.faults, stop_on_success=False)  # fmt: skip
    taped = Taped(spec.operator())
    result = Session(cell, taped, cfg).run(seed=spec.seed)
    interval = taped.distraction_interval()
    until = (result.time_s if result.success else config.time_limit_s) + TAIL_S
    if interval is not None:
        until = max(until, interval[1] + TAIL_S)
    m = [s for s in taped.made if s.t <= until]
    t = np.array([s.t for s in m])
    away = None if interval is None else (t >= interval[0]) & (t < interval[1])

    def col(f: Any) -> np.ndarray:
        return np.array([f(s) for s in m])

    rec = from_arrays(t, col(lambda s: s.head.position), col(lambda s: s.head.wxyz),
                      col(lambda s: s.proxy.position), col(lambda s: s.proxy.wxyz), away,
                      source=f"s{spec.subject}t{spec.trial}")  # fmt: skip
    cell.reset(np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(5)[0]))
    x, y, _ = cell.cup_pose().position.tolist()
    return rec, (x, y)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=2020)
    ap.add_argument("--limit", type=int, default=None, help="only the first N trials")
    args = ap.parse_args(argv)
    config = StudyConfig(seed=args.seed)
    specs = plan_trials(config)[: args.limit]
    cell = Cell()
    tapes = []
    progress_bar("taped", 0, len(specs))
    for i, spec in enumerate(specs):
        tapes.append((spec, *tape(spec, config, cell)))
        progress_bar("taped", i + 1, len(specs))
    stored = ROOT / "docs" / "results" / f"seed-{args.seed}" / "summary.json"
    closed = json.loads(stored.read_text())["variants"] if stored.exists() else {}
    table: dict[str, dict[str, Any]] = {}
    for name in ("thesis", "recommended"):
        behaviour = preset(name)
        outcomes = []
        for k, (spec, rec, cup) in enumerate(tapes):
            base = SessionConfig(seconds=config.time_limit_s, sample_rate_hz=config.sample_rate_hz,
                                 latency=config.latency, faults=config.faults, cup=cup)  # fmt: skip
            trials, _ = run_recording(RecordedOperator(rec), (cell, base, Session),
                                      ["D", "I", "S"], behaviour, name, spec.subject * 100
                                      + spec.trial, spec.seed, rec.source)  # fmt: skip
            outcomes += [tr.outcome for tr in trials]
            progress_bar(name, k + 1, len(tapes))
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            write_trials(folder / "trials.csv", outcomes)
            write_samples(folder / "samples.csv", outcomes)
            table[name] = analyze(folder, figures=False)["variants"][name]["safety_goals"]
    print(
        f"seed {args.seed}, {len(tapes)} trials taped in D, each played back in D, I and S "
        "(open loop) against the study's closed-loop trials (each in its own mode):\n"
    )
    print("| figure | " + " | ".join(f"{v}, closed loop | {v}, open loop" for v in table) + " |")
    print("| --- |" + " --- | --- |" * len(table))

    def cell_of(g: dict[str, Any] | None) -> str:
        if g is None:
            return "-"
        v = g["value"]
        shown = f"{v:.3f}" if isinstance(v, float) and np.isfinite(v) else "-"
        return shown + ("" if g["met"] else " **not met**")

    rows = [("floor / D", "floor_over_D")] + [(LABELS[k], k) for k in LABELS]
    for label, key in rows:
        cells = []
        for v, sg in table.items():
            c = closed.get(v, {}).get("safety_goals", {}) if closed else {}
            if key == "floor_over_D":
                cells += [f"{c.get('floor_over_D', float('nan')):.3f}" if c else "-",
                          f"{sg['floor_over_D']:.3f}"]  # fmt: skip
            else:
                cells += [cell_of(c.get("goals", {}).get(key)), cell_of(sg["goals"].get(key))]
        print(f"| {label} | " + " | ".join(cells) + " |")
    met = [f"{c.get('met', '-') if (c := closed.get(v, {}).get('safety_goals')) else '-'} | "
           f"{sg['met']}" for v, sg in table.items()]  # fmt: skip
    print("| goals met | " + " | ".join(met) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
