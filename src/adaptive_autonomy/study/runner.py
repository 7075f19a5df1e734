"""Running the trials (in worker processes) and writing trials.csv and samples.csv."""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import InferenceConfig
from .config import StudyConfig
from .protocol import TrialSpec

FloatArray = npt.NDArray[np.float64]

#: The columns of trials.csv that only mode-S trials fill (the autonomy side).
SHARED_COLUMNS = (
    "mean_auto_alpha",
    "mean_helpfulness",
    "mean_friendliness",
    "prediction_accuracy",
    "prediction_settle_s",
    "prediction_accuracy_memory",
    "prediction_accuracy_amnesic",
)
#: The columns of trials.csv, one row per trial. The console's experiment mode writes the
#: same schema for real people (with the Likert answers filled in).
TRIAL_COLUMNS = (
    "variant",
    "operator",
    "subject",
    "trial",
    "condition",
    "distractor",
    "mode",
    "seed",
    "success",
    "completion_time_s",
    "mean_alpha",
    "distracted_path_m",
    "distracted_peak_speed_mps",
    "bell_s",
    "distraction_start_s",
    "distraction_end_s",
    "bell_to_alpha_drop_s",
    "distractor_colour",
    "q1_ease",
    "q2_quality",
    "colour_answer",
    *SHARED_COLUMNS,
)
#: The columns of samples.csv: per delivered sample, for the ROC analysis of alpha.
SAMPLE_COLUMNS = (
    "variant",
    "subject",
    "trial",
    "condition",
    "t",
    "alpha",
    "distance",
    "sigma_n",
    "distracted",
)


@dataclass(frozen=True)
class TrialOutcome:
    """One trial's row of trials.csv and its per-sample arrays."""

    row: dict[str, Any]
    samples: FloatArray  # (n, 5): t, alpha, distance, sigma_n, distracted


_CELLS: dict[int, Any] = {}


def _cell(cups: int = 1) -> Any:
    """The worker's cell with this many cups (made once per process)."""
    if cups not in _CELLS:
        from ..sim import Cell, CellConfig
        from ..sim.scene import SceneConfig

        _CELLS[cups] = Cell(CellConfig(scene=SceneConfig(cups=cups)))
    return _CELLS[cups]


def trial_row(
    spec: TrialSpec,
    variant: str,
    operator: str,
    subject: Any,
    success: bool,
    time_s: float,
    time_limit_s: float,
    mean_alpha: float,
) -> dict[str, Any]:
    """A trials.csv row with the fields every trial has (the rest empty): a failed
    trial counts as the time limit."""
    row: dict[str, Any] = {c: "" for c in TRIAL_COLUMNS}
    row.update(
        variant=variant,
        operator=operator,
        subject=subject,
        trial=spec.trial,
        condition=spec.condition,
        distractor=int(spec.distractor),
        mode=spec.mode,
        seed=spec.seed,
        success=int(success),
        completion_time_s=round(time_s if success else time_limit_s, 6),
        mean_alpha=mean_alpha,
    )
    return row


def run_trial(
    spec: TrialSpec,
    config: StudyConfig,
    variant: str,
    inference: InferenceConfig,
    record_dir: str | None = None,
) -> TrialOutcome:
    """Run one trial in the simulated cell and measure it; with ``record_dir``, record
    every topic to the bag ``<record_dir>/<variant>/s<subject>_t<trial>``."""
    from ..sim import Session, SessionConfig

    cfg = SessionConfig(
        mode=spec.mode,
        seconds=config.time_limit_s,
        latency=config.latency,
        inference=inference,
        stop_on_success=True,
        record=True,
        compare_predictors=spec.mode == "S",
    )
    operator = spec.operator()
    recorder = None
    if record_dir is not None:
        from ..transport.record import BagRecorder

        recorder = BagRecorder(
            Path(record_dir) / variant / f"s{spec.subject:02d}_t{spec.trial:02d}"
        )
    try:
        result = Session(_cell(config.cups), operator, cfg, recorder).run(seed=spec.seed)
    finally:
        if recorder is not None:
            recorder.close()
    tr = result.trace
    row = trial_row(
        spec, variant, "simulated", spec.subject, result.success, result.time_s,
        config.time_limit_s, result.mean_alpha,
    )  # fmt: skip
    interval = getattr(operator, "distraction_interval", lambda: None)()
    if spec.distraction is not None and interval is not None:
        start, end = interval
        t, tcp = tr["t"], tr["tcp"]
        inside = (t >= start) & (t < end)
        if inside.sum() >= 2:
            idx = np.flatnonzero(inside)
            seg = tcp[idx[0] - 1 if idx[0] > 0 else 0 : idx[-1] + 1]
            steps = np.linalg.norm(np.diff(seg, axis=0), axis=1)
            row["distracted_path_m"] = float(steps.sum())
            row["distracted_peak_speed_mps"] = (
                float(steps.max() / (t[1] - t[0])) if steps.size else 0.0
            )
        else:
            row["distracted_path_m"] = 0.0
            row["distracted_peak_speed_mps"] = 0.0
        bell = spec.distraction.bell_s
        row.update(
            bell_s=bell,
            distraction_start_s=start,
            distraction_end_s=end,
            distractor_colour=spec.distraction.colour,
        )
        st, alpha = tr["sample_t"], tr["alpha"]
        drop = np.flatnonzero((st >= bell) & (alpha < config.alpha_threshold))
        if drop.size:
            row["bell_to_alpha_drop_s"] = float(st[drop[0]] - bell)
    if spec.mode == "S":
        row.update(shared_metrics(tr))
    samples = np.column_stack(
        [tr["sample_t"], tr["alpha"], tr["distance"], tr["sigma_n"], tr["distracted"]]
    )
    return TrialOutcome(row, samples)


def shared_metrics(trace: dict[str, Any]) -> dict[str, float | str]:
    """Per-trial means of a mode-S trace: autonomy alpha, helpfulness, friendliness; the
    fraction of samples whose most probable goal is the true one (the first cup), and
    the time from which the prediction stays on it ("" if it never settles)."""
    goal = trace["predicted_goal"]
    ok = np.isfinite(goal)
    if not ok.any():
        return {}
    right = goal[ok] == 0
    t = trace["sample_t"][ok]
    wrong = np.flatnonzero(~right)
    if wrong.size == 0:
        settle: float | str = float(t[0] - trace["sample_t"][0])
    elif wrong[-1] + 1 < right.size:
        settle = float(t[wrong[-1] + 1] - trace["sample_t"][0])
    else:
        settle = ""
    out: dict[str, float | str] = {
        "mean_auto_alpha": float(np.nanmean(trace["auto_alpha"])),
        "mean_helpfulness": float(np.nanmean(trace["helpfulness"])),
        "mean_friendliness": float(np.nanmean(trace["friendliness"])),
        "prediction_accuracy": float(right.mean()),
        "prediction_settle_s": settle,
    }
    for name in ("memory", "amnesic"):
        g = trace.get(f"predicted_goal_{name}")
        if g is not None and np.isfinite(g).any():
            out[f"prediction_accuracy_{name}"] = float(np.mean(g[np.isfinite(g)] == 0))
    return out


def _work(job: tuple[TrialSpec, StudyConfig, str, InferenceConfig, str | None]) -> TrialOutcome:
    return run_trial(*job)


def run_trials(
    specs: Iterable[TrialSpec],
    config: StudyConfig,
    variant: str,
    inference: InferenceConfig,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    record_dir: str | None = None,
) -> list[TrialOutcome]:
    """Run trials, in ``jobs`` worker processes; results in the order of ``specs``."""
    work = [(s, config, variant, inference, record_dir) for s in specs]
    out: list[TrialOutcome] = []
    if jobs <= 1:
        for i, job in enumerate(work):
            out.append(_work(job))
            if progress is not None:
                progress(i + 1, len(work))
        return out
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    with ctx.Pool(jobs) as pool:
        for i, res in enumerate(pool.imap(_work, work, chunksize=2)):
            out.append(res)
            if progress is not None:
                progress(i + 1, len(work))
    return out


def write_trials(path: Path, outcomes: list[TrialOutcome]) -> None:
    """Write trials.csv."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TRIAL_COLUMNS)
        w.writeheader()
        for o in outcomes:
            w.writerow({k: _cell_text(v) for k, v in o.row.items()})


def write_samples(path: Path, outcomes: list[TrialOutcome]) -> None:
    """Write samples.csv (per delivered sample)."""
    with path.open("w", newline="") as fh:
        fh.write(",".join(SAMPLE_COLUMNS) + "\n")
        for o in outcomes:
            r = o.row
            head = f"{r['variant']},{r['subject']},{r['trial']},{r['condition']}"
            for t, a, d, s, away in o.samples.tolist():
                fh.write(f"{head},{t!r},{a!r},{d!r},{s!r},{int(away)}\n")


def _cell_text(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def with_scales(inference: InferenceConfig, d0: float, s0: float) -> InferenceConfig:
    """The inference with other scales d0, s0."""
    return replace(inference, distance_scale=d0, sigma_scale=s0)
