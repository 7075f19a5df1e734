"""What one operator sample costs in Python, the part of a simulated trial around the
physics: the study operators' ``sample()`` per operator kind and the pipeline's ``step``
per mode (recommended preset), each replayed from recorded trials.

- Trials of the default study (every k-th of its plan, so that every subject and kind
  runs) run once, each operator wrapped so that every ``sample(t, robot)`` call it gets
  (the robot as it sees it through the link) is kept, and every pipeline step's sample
  and robot state with it.
- Each round then replays them: a fresh operator, reset as in its trial, takes the same
  calls, and a fresh pipeline the same steps; the outputs are checked to be those of the
  trial, bit for bit.
- The baseline, in the same rounds: bare ``mj_step`` (the cell at rest), so that a figure
  reads in mj_steps too; and with ``--against REV``, the same work done by the package as
  it was at that git revision, loaded beside this one (as ``aa_rev``) and interleaved
  with it round by round. On a shared machine whose speed moves from minute to minute,
  that ratio is the figure to trust.
- CPU time (``time.process_time``), medians over the rounds; the two packages take
  turns going first.

Writes the figures to docs/performance.md (``--no-write`` to only print them).

    .venv/bin/python benchmarks/bench_sample.py [--trials 30] [--rounds 7]
    .venv/bin/python benchmarks/bench_sample.py --against 6ed590a --no-write
"""

from __future__ import annotations

import argparse
import copy
import functools
import gc
import importlib
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_inference import ROOT, machine, write_block


def package_api(name: str) -> SimpleNamespace:
    """What the benchmark uses of a package of this project, by its import name."""

    def get(module: str, attr: str) -> Any:
        return getattr(importlib.import_module(f"{name}.{module}"), attr)

    return SimpleNamespace(
        Mode=get("modes", "Mode"),
        Pipeline=get("pipeline", "Pipeline"),
        preset=get("presets", "preset"),
        ArbitrationStage=get("stages", "ArbitrationStage"),
        AutonomyStage=get("stages", "AutonomyStage"),
        StudyConfig=get("study", "StudyConfig"),
        cell_for=get("study.runner", "cell_for"),
        run_trial=get("study.runner", "run_trial"),
        plan_trials=get("trials.protocol", "plan_trials"),
        Session=get("trials.session", "Session"),
        SessionConfig=get("trials.session", "SessionConfig"),
    )


def load_revision(rev: str) -> SimpleNamespace:
    """The package as it was at git revision ``rev``, importable as ``aa_rev`` (its
    imports inside the package are relative, so it runs beside this one)."""
    try:
        blob = subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, "src/adaptive_autonomy"],
            check=True, capture_output=True,
        ).stdout  # fmt: skip
    except subprocess.CalledProcessError as e:
        raise SystemExit(f"--against {rev}: {e.stderr.decode().strip()}") from None
    folder = Path(tempfile.mkdtemp(prefix="aa_rev_"))
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        try:
            tar.extractall(folder, filter="data")
        except TypeError:  # Python before 3.10.12 / 3.11.4: no filters (git's own archive)
            tar.extractall(folder)
    (folder / "src" / "adaptive_autonomy").rename(folder / "aa_rev")
    sys.path.insert(0, str(folder))
    return package_api("aa_rev")


class Recording:
    """An operator that passes everything to another and keeps what it was given."""

    def __init__(self, operator: Any):
        self.operator = operator
        self.reset_args: tuple[Any, Any] | None = None
        self.calls: list[tuple[float, Any]] = []
        self.outputs: list[Any] = []

    def reset(self, robot: Any, rng: Any) -> None:
        self.reset_args = (robot, copy.deepcopy(rng))
        self.operator.reset(robot, rng)

    def distraction_interval(self) -> tuple[float, float] | None:
        return self.operator.distraction_interval()  # type: ignore[no-any-return]

    def sample(self, t: float, robot: Any) -> Any:
        s = self.operator.sample(t, robot)
        self.calls.append((t, robot))
        self.outputs.append(_sample_key(s))
        return s


def _sample_key(s: Any) -> tuple:
    return (
        s.t, s.head.position.tobytes(), s.head.wxyz.tobytes(), s.proxy.position.tobytes(),
        s.proxy.wxyz.tobytes(), s.tracking, s.gripper_closed,
    )  # fmt: skip


def _command_key(c: Any) -> tuple:
    return (
        c.t, c.target.position.tobytes(), c.target.wxyz.tobytes(), c.speed, c.hold_reason,
        c.dropped, c.user.floats, c.user.alpha,
    )  # fmt: skip


def _keep(steps: list[tuple[Any, Any, tuple]], sample: Any, command: Any, robot: Any) -> None:
    steps.append((sample, robot, _command_key(command)))


def _session_config(api: SimpleNamespace, spec: Any, cfg: Any) -> Any:
    """The trial's session, as the study's runner makes it (recommended preset)."""
    behaviour = api.preset("recommended")
    return api.SessionConfig(
        mode=api.Mode.parse(spec.mode), seconds=cfg.time_limit_s,
        sample_rate_hz=cfg.sample_rate_hz, latency=cfg.latency, faults=cfg.faults,
        inference=behaviour.inference, policy=behaviour.shared_speed,
        inference_policy=behaviour.inference_speed, stop_on_success=True,
        compare_predictors=spec.mode == "S",
    )  # fmt: skip


def record(api: SimpleNamespace, n_trials: int) -> list[dict[str, Any]]:
    """Run the trials (every k-th of the plan) once, keeping each operator's calls and
    each pipeline step."""
    cfg = api.StudyConfig()
    specs = api.plan_trials(cfg)
    step = max(1, len(specs) // n_trials)  # spread over the subjects, so every kind runs
    out = []
    for spec in specs[::step][:n_trials]:
        scfg = _session_config(api, spec, cfg)
        op = Recording(spec.operator())
        steps: list[tuple[Any, Any, tuple]] = []
        listener = functools.partial(_keep, steps)
        api.Session(api.cell_for(cfg.cups), op, scfg, listeners=[listener]).run(spec.seed)
        out.append({"spec": spec, "session": scfg, "op": op, "steps": steps, "api": api})
    return out


def whole(trials: list[dict[str, Any]]) -> tuple[float, float]:
    """The trials run whole, as the study runs them: (CPU time [s], simulated time [s])."""
    api = trials[0]["api"]
    cfg = api.StudyConfig()
    behaviour = api.preset("recommended")
    t0 = time.process_time()
    rows = [api.run_trial(tr["spec"], cfg, "recommended", behaviour).row for tr in trials]
    return time.process_time() - t0, sum(float(r["completion_time_s"]) for r in rows)


def replay_operators(trials: list[dict[str, Any]]) -> dict[str, tuple[float, int]]:
    """CPU time and calls of ``sample()`` per kind, the outputs checked."""
    spent: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    clock = time.process_time
    for tr in trials:
        rec = tr["op"]
        op = tr["spec"].operator()
        robot, rng = rec.reset_args
        op.reset(robot, copy.deepcopy(rng))
        calls = rec.calls
        t0 = clock()
        got = [op.sample(t, r) for t, r in calls]
        dt = clock() - t0
        if [_sample_key(s) for s in got] != rec.outputs:
            raise SystemExit(f"operator {tr['spec'].kind}: the replay differs from the trial")
        acc = spent[tr["spec"].kind]
        acc[0] += dt
        acc[1] += len(calls)
    return {k: (v[0], int(v[1])) for k, v in spent.items()}


def replay_pipelines(trials: list[dict[str, Any]]) -> dict[str, tuple[float, int]]:
    """CPU time and steps of ``Pipeline.step`` per mode, the commands checked."""
    spent: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    clock = time.process_time
    for tr in trials:
        c, api = tr["session"], tr["api"]
        pipe = api.Pipeline(
            c.mode, c.inference, api.AutonomyStage(c.autonomy, compare=c.compare_predictors),
            api.ArbitrationStage(c.policy, c.inference_policy),
        )  # fmt: skip
        steps = tr["steps"]
        t0 = clock()
        got = [pipe.step(s, r) for s, r, _ in steps]
        dt = clock() - t0
        if [_command_key(x) for x in got] != [k for _, _, k in steps]:
            raise SystemExit(f"pipeline, mode {c.mode}: the replay differs from the trial")
        acc = spent[str(tr["spec"].mode)]
        acc[0] += dt
        acc[1] += len(steps)
    return {k: (v[0], int(v[1])) for k, v in spent.items()}


def bare(api: SimpleNamespace, n: int) -> float:
    """Bare mj_step's CPU time a step [s] (the cell at rest)."""
    cell = api.cell_for(1)
    cell.reset(0)
    t0 = time.process_time()
    for _ in range(n):
        mujoco.mj_step(cell.model, cell.data)
    return (time.process_time() - t0) / n


class Figures:
    """Each figure's per-round values [s a call], and how many calls it covers."""

    def __init__(self) -> None:
        self.values: dict[str, list[float]] = defaultdict(list)
        self.counts: dict[str, int] = {}

    def add(self, prefix: str, spent: dict[str, tuple[float, int]], total: str) -> None:
        for k, (s, n) in spent.items():
            self.values[f"{prefix}{k}"].append(s / n)
            self.counts[f"{prefix}{k}"] = n
        self.values[total].append(
            sum(s for s, _ in spent.values()) / sum(n for _, n in spent.values())
        )

    def median(self, key: str) -> float:
        return statistics.median(self.values[key])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=30, help="trials to record (default 30)")
    ap.add_argument("--rounds", type=int, default=7, help="replay rounds (default 7)")
    ap.add_argument(
        "--against", metavar="REV", help="also time the package at this git revision, "
        "interleaved, and print each figure's ratio to it",
    )  # fmt: skip
    ap.add_argument("--no-write", action="store_true", help="only print the figures")
    args = ap.parse_args()
    if args.trials < 1 or args.rounds < 1:
        ap.error("--trials and --rounds must be at least 1")

    apis = {"this": package_api("adaptive_autonomy")}
    if args.against:
        apis[args.against] = load_revision(args.against)
    trials = {name: record(api, args.trials) for name, api in apis.items()}
    figs = {name: Figures() for name in apis}
    steps_bare: list[float] = []
    for r in range(args.rounds):
        order = list(trials) if r % 2 == 0 else list(trials)[::-1]  # neither always first
        for name in order:
            gc.collect()
            figs[name].add("op ", replay_operators(trials[name]), "op all")
        steps_bare.append(bare(apis["this"], 20_000))
        for name in order:
            gc.collect()
            figs[name].add("mode ", replay_pipelines(trials[name]), "mode all")
        for name in order:
            gc.collect()
            cpu, simulated = whole(trials[name])
            figs[name].values["whole"].append(cpu / simulated)
    step = statistics.median(steps_bare)
    this = figs["this"]

    def fig(key: str) -> str:
        m = this.median(key)
        out = f"{m * 1e6:.1f} µs = {m / step:.1f} mj_steps"
        if args.against:
            old = figs[args.against].values[key]
            ratios = [a / b for a, b in zip(this.values[key], old, strict=True)]
            out += f" = {statistics.median(ratios):.2f}x {args.against}'s"
        return out

    def label(key: str) -> str:
        what, k = key.split(" ", 1)
        if what == "op":
            return "Operator sample(), all kinds" if k == "all" else (
                f"Operator sample(), {k} ({this.counts[key]:,} calls)"
            )  # fmt: skip
        return "Pipeline step, all modes" if k == "all" else (
            f"Pipeline step, mode {k} ({this.counts[key]:,} steps)"
        )  # fmt: skip

    keys = ["op all", *sorted(k for k in this.counts if k.startswith("op "))]
    keys += ["mode all", *sorted(k for k in this.counts if k.startswith("mode "))]
    rows = [("Bare mj_step (the cell at rest)", f"{step * 1e6:.1f} µs", "", "")]
    rows += [(label(k), fig(k), "", "") for k in keys]
    rate = f"{1 / this.median('whole'):.1f}x real time"
    if args.against:
        old = figs[args.against].values["whole"]
        ratios = [b / a for a, b in zip(this.values["whole"], old, strict=True)]
        rate += f" = {statistics.median(ratios):.2f}x {args.against}'s rate"
    rows.append((f"The same {len(trials['this'])} trials run whole", rate, "", ""))
    for r in rows:
        print(f"{r[0]:52s} {r[1]}")
    if not args.no_write:
        against = f", against {args.against} interleaved" if args.against else ""
        note = (
            f"Measured on {machine()}, MuJoCo {mujoco.__version__}, by `python "
            f"benchmarks/bench_sample.py{' --against ' + args.against if args.against else ''}`"
            f" ({args.trials} trials of the default study recorded, replayed {args.rounds} "
            f"rounds with bare mj_step between{against}; CPU time, medians; every replay "
            "checked bit for bit against its trial)."
        )
        write_block("bench_sample", note, rows)


if __name__ == "__main__":
    main()
