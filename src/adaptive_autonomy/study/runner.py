"""Running the trials (in worker processes) and writing trials.csv and samples.csv."""

from __future__ import annotations

import contextlib
import csv
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import AdaptiveAutonomyError, TrialError
from ..modes import Mode
from ..presets import Preset
from ..trials.config import StudyConfig
from ..trials.meter import SAMPLE_COLUMNS, TRIAL_COLUMNS, TrialMeter, cell_text, trial_row
from ..trials.protocol import TrialSpec
from .executors import Executor, LocalExecutor, ordered

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrialOutcome:
    """One trial's row of trials.csv and its per-sample arrays."""

    row: dict[str, Any]
    samples: FloatArray  # (n, 5): t, alpha, distance, sigma_n, distracted


_CELLS: dict[int, Any] = {}


@contextlib.contextmanager
def trial_errors(spec: TrialSpec, what: str = "") -> Iterator[None]:
    """Turn an exception that a trial's operator model (or the session) raises into a
    :class:`~adaptive_autonomy.errors.TrialError` that names the trial, its kind and the
    line that raised: an operator of one's own may have bugs, and a worker's traceback
    says neither which trial nor which kind. This package's own errors pass as they are."""
    try:
        yield
    except AdaptiveAutonomyError:
        raise
    except Exception as exc:
        frames = traceback.extract_tb(exc.__traceback__)
        at = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
        of = f" ({what})" if what else ""
        raise TrialError(
            f"subject {spec.subject}, trial {spec.trial}{of}, operator kind {spec.kind!r}, "
            f"mode {spec.mode}: {type(exc).__name__}: {exc}{at}"
        ) from None


def cell_for(cups: int = 1) -> Any:
    """The worker's cell with this many cups (made once per process)."""
    if cups not in _CELLS:
        from ..sim import Cell, CellConfig
        from ..sim.scene import SceneConfig

        _CELLS[cups] = Cell(CellConfig(scene=SceneConfig(cups=cups)))
    return _CELLS[cups]


def first_of_each_kind(items: Iterable[Any], spec_of: Callable[[Any], TrialSpec]) -> dict[str, Any]:
    """Per operator kind, the first of ``items`` whose trial (``spec_of(item)``) is of
    it: a focused one if the kind has one (before its look away there is more to see)."""
    first: dict[str, Any] = {}
    for item in items:
        spec = spec_of(item)
        if spec.kind not in first or (
            spec_of(first[spec.kind]).distraction is not None and spec.distraction is None
        ):
            first[spec.kind] = item
    return first


def operator_hints(
    specs: Sequence[TrialSpec],
    cups: int = 1,
    seconds: float = 3.0,
    rate_hz: float = 90.0,
    inference: Any = None,
) -> list[str]:
    """A check of each operator kind of a plan before its study runs: a warning for each
    kind whose samples' time is not the time it is asked for, for each whose positions
    look like millimetres or centimetres (as ``aa infer`` warns of a file's), for each
    whose head jitters so much that the gaze lead of ``inference`` (an InferenceConfig;
    None: the recommended preset's) reads it as turns
    (:func:`~adaptive_autonomy.samples_io.head_jitter_deg`), and for each
    whose head looks along another axis than +x, the forward axis of
    docs/conventions.md. While a person works the hand is in front of the eyes, so the
    head's forward axis points near the proxy; a kind written in another convention
    (three.js and WebXR look along -z) makes rays that never meet, and its study would
    show α low throughout and say nothing of why
    (:func:`~adaptive_autonomy.samples_io.axis_check`, as ``aa infer`` and ``aa sim
    --trace`` check recordings). Each kind's first trial (a focused one if it has one) is
    sampled ``seconds`` at ``rate_hz`` against the arm at rest, before its look away:
    a few milliseconds a kind. What the kind's model raises here, or a sample that is no
    :class:`~adaptive_autonomy.pipeline.Sample` of Poses, is raised at once as that
    trial's :class:`~adaptive_autonomy.errors.TrialError`, not after the study's first
    phase."""
    from ..operators.base import not_a_sample, not_an_interval
    from ..presets import preset
    from ..samples_io import axis_check, lead_noise, unit_hints

    hints = []
    for kind, spec in first_of_each_kind(specs, lambda s: s).items():
        robot = cell_for(cups).reset(spec.seed).robot_state()
        rows = []
        with trial_errors(spec, "the check before the study"):
            operator = spec.operator()
            operator.reset(robot, np.random.default_rng(spec.seed))
            interval = operator.distraction_interval()
            wrong = not_an_interval(operator, interval)
            if wrong is not None:
                raise TypeError(wrong)
            end = seconds if interval is None else min(seconds, float(interval[0]))
            off = 0.0  # how far the samples' t stray from the t they were asked at
            for k in range(int(end * rate_hz)):
                sample = operator.sample(k / rate_hz, robot)
                wrong = not_a_sample(operator, sample)
                if wrong is not None:
                    raise TypeError(wrong)
                off = max(off, abs(float(sample.t) - k / rate_hz))
                head, proxy = sample.head, sample.proxy
                rows.append((*head.position, *head.wxyz, *proxy.position))
        if not off <= 1e-6:  # (NaN too)
            hints.append(
                f"operator kind {kind!r}: its samples' t is up to {off:.3g} s from the t"
                " sample() is called with: the study measures the look away, the bell and"
                " the link in that time, so stamp each sample with the t it is asked for"
            )
        m = np.array(rows, dtype=np.float64).reshape(-1, 10)
        # (a model written in millimetres: the arm would chase targets kilometres away)
        for hint in unit_hints(np.arange(m.shape[0]) / rate_hz, m[:, :3]):
            hints.append(f"operator kind {kind!r}: {hint}")
        lead = inference if inference is not None else preset("recommended").inference
        found = lead_noise(lead, m[:, 3:7], np.arange(m.shape[0]) / rate_hz)
        if found is not None:
            name, value = found.fix.split("=")
            what = found.what.replace("the head's", "its head's", 1)
            hints.append(
                f"operator kind {kind!r}: {what}, which the gaze lead reads as the start of "
                "turns away: alpha falls while it works. For such a kind give the inference"
                f" option {name} = {value} (a study's [recommended_inference]; a sweep's"
                f' inference.{name}; docs/method.md, "The lead beyond the tracker\'s noise")'
            )
        axes = axis_check((1.0, 0.0, 0.0), m[:, :3], m[:, 3:7], m[:, 7:])
        if axes is not None:
            ours, best, best_deg = axes
            hints.append(
                f"operator kind {kind!r}: its head's +x axis points a median {ours:.0f}° away "
                f"from its proxy in its first {end:.1f} s, its {best} axis {best_deg:.0f}°; "
                "the pipeline takes +x as where the head looks (docs/conventions.md). If "
                f"this model's head looks along {best}, its rays will not meet and alpha "
                "will stay low: turn its head poses so that +x points where the person looks"
            )
    return hints


def run_trial(
    spec: TrialSpec,
    config: StudyConfig,
    variant: str,
    behaviour: Preset,
    record_dir: str | None = None,
    cell: Any = None,
    listeners: Sequence[Callable[[Any, Any, Any], None]] = (),
) -> TrialOutcome:
    """Run one trial in the simulated cell with a behaviour (a preset's inference and
    speed rules) and measure it; with ``record_dir``, record every topic to the bag
    ``<record_dir>/<variant>/s<subject>_t<trial>``. ``cell`` (made when None) and
    ``listeners`` (called as ``listener(sample, command, robot)`` after each pipeline
    step) let a caller watch it (``aa view``)."""
    from ..trials.session import Session, SessionConfig

    cfg = SessionConfig(
        mode=Mode.parse(spec.mode),
        seconds=config.time_limit_s,
        sample_rate_hz=config.sample_rate_hz,
        latency=config.latency,
        faults=config.faults,
        inference=behaviour.inference,
        policy=behaviour.shared_speed,
        inference_policy=behaviour.inference_speed,
        stop_on_success=True,
        compare_predictors=spec.mode == "S",
    )
    operator = spec.operator()
    bell = spec.distraction.bell_s if spec.distraction is not None else None
    meter = TrialMeter(config.alpha_threshold, bell)
    recorder = None
    if record_dir is not None:
        from ..transport.record import BagRecorder

        recorder = BagRecorder(
            Path(record_dir) / variant / f"s{spec.subject:02d}_t{spec.trial:02d}"
        )
    try:
        if cell is None:
            cell = cell_for(config.cups)
        session = Session(cell, operator, cfg, recorder, listeners=listeners)
        with trial_errors(spec):
            result = session.run(spec.seed, meter=meter)
    finally:
        if recorder is not None:
            recorder.close()
    row = trial_row(
        spec, variant, "simulated", spec.subject, result.success, result.time_s,
        config.time_limit_s, meter,
    )  # fmt: skip
    interval = operator.distraction_interval()
    if interval is not None:  # (a trial without the bell too: an operator of one's own
        # may look away on its own; its samples are labelled away, and so is its row.
        # Floats: such an operator may give numpy's, whose text is np.float64(..).)
        row.update(distraction_start_s=float(interval[0]), distraction_end_s=float(interval[1]))
    return TrialOutcome(row, meter.trace().table())


class OracleStop:
    """An operator whose tracking button goes off at the instant its head starts turning
    away, for good: an oracle that stops the arm then. What the arm still travels while
    the operator looks away is the physical floor of any method: the link's latency and
    the controller's braking."""

    def __init__(self, operator: Any):
        self.operator = operator

    def reset(self, robot: Any, rng: Any) -> None:
        self.operator.reset(robot, rng)

    def distraction_interval(self) -> tuple[float, float] | None:
        return self.operator.distraction_interval()

    def sample(self, t: float, robot: Any) -> Any:
        s = self.operator.sample(t, robot)
        interval = self.operator.distraction_interval()
        if interval is not None and t >= interval[0]:
            return replace(s, tracking=False)
        return s


def run_floor(spec: TrialSpec, config: StudyConfig) -> float:
    """The floor of a distracted trial [m]: the gripper's path while the operator looks
    away, in mode D with an oracle that stops the arm the instant the head starts
    turning (:class:`OracleStop`); the same trial otherwise (seed, link, operator), up to
    the first tick past the look away (nothing later counts: the arm stays stopped, so
    running on to the time limit only cost time)."""
    from ..trials.session import Session, SessionConfig

    cfg = SessionConfig.from_preset(
        "thesis", mode=Mode.TELEOPERATION, seconds=config.time_limit_s,
        sample_rate_hz=config.sample_rate_hz, latency=config.latency, faults=config.faults,
        stop_on_success=True, stop_after_look_away=True,
    )  # fmt: skip
    operator = OracleStop(spec.operator())
    meter = TrialMeter(config.alpha_threshold)
    with trial_errors(spec, "its floor"):
        Session(cell_for(config.cups), operator, cfg).run(spec.seed, meter=meter)
    return meter.distracted_motion()[0]


def _work(job: tuple[TrialSpec, StudyConfig, str, Preset, str | None]) -> TrialOutcome:
    return run_trial(*job)


def _floor(job: tuple[TrialSpec, StudyConfig]) -> float:
    return run_floor(*job)


def run_floors(
    specs: list[TrialSpec],
    config: StudyConfig,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> dict[tuple[int, int], float]:
    """The floor of every distracted trial, by (subject, trial)."""
    todo = [s for s in specs if s.distraction is not None]
    work = [(s, config) for s in todo]
    values = _map(_floor, work, jobs, progress, executor, config.cups)
    return {(s.subject, s.trial): v for s, v in zip(todo, values, strict=True)}


def _map(fn: Callable[[Any], Any], work: list[Any], jobs: int,
         progress: Callable[[int, int], None] | None,
         executor: Executor | None = None, cups: int | None = None) -> list[Any]:  # fmt: skip
    """``fn`` over ``work`` in order: on ``executor``, else in ``jobs`` local worker
    processes. Those fork from this one on Linux: with ``cups``, the cell is made here
    first, so that every worker inherits it (the model and the compiled IK tick, 0.7 s
    here) instead of each worker of each phase of a study making its own."""
    if executor is None and jobs > 1 and cups is not None and sys.platform.startswith("linux"):
        cell_for(cups)
    return ordered(executor or LocalExecutor(jobs, chunk=2), fn, work, progress)


def run_trials(
    specs: Iterable[TrialSpec],
    config: StudyConfig,
    variant: str,
    behaviour: Preset,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    record_dir: str | None = None,
    executor: Executor | None = None,
) -> list[TrialOutcome]:
    """Run trials, on ``executor`` or in ``jobs`` local worker processes; results in the
    order of ``specs``."""
    work = [(s, config, variant, behaviour, record_dir) for s in specs]
    return _map(_work, work, jobs, progress, executor, config.cups)


def write_trials(path: Path, outcomes: list[TrialOutcome]) -> None:
    """Write trials.csv."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TRIAL_COLUMNS)
        w.writeheader()
        for o in outcomes:
            w.writerow({k: cell_text(v) for k, v in o.row.items()})


def write_samples(path: Path, outcomes: list[TrialOutcome]) -> None:
    """Write samples.csv (per delivered sample), or samples.parquet for a ``.parquet``
    path (the same columns; extra ``[io]``: pyarrow)."""
    if path.suffix == ".parquet":
        _write_samples_parquet(path, outcomes)
        return
    with path.open("w", newline="") as fh:
        fh.write(",".join(SAMPLE_COLUMNS) + "\n")
        for o in outcomes:
            r = o.row
            head = f"{r['variant']},{r['subject']},{r['trial']},{r['condition']}"
            for t, a, d, s, away in o.samples.tolist():
                fh.write(f"{head},{t!r},{a!r},{d!r},{s!r},{int(away)}\n")


def _write_samples_parquet(path: Path, outcomes: list[TrialOutcome]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    traces = [np.asarray(o.samples, dtype=np.float64).reshape(-1, 5) for o in outcomes]
    counts = [len(tr) for tr in traces]
    m = np.concatenate(traces) if traces else np.zeros((0, 5))

    def per_row(key: str, kind: Any) -> Any:
        return np.repeat(np.asarray([kind(o.row[key]) for o in outcomes], dtype=object), counts)

    table = pa.table(
        {
            "variant": pa.array(per_row("variant", str).tolist(), pa.string()),
            "subject": pa.array(per_row("subject", int).tolist(), pa.int64()),
            "trial": pa.array(per_row("trial", int).tolist(), pa.int64()),
            "condition": pa.array(per_row("condition", str).tolist(), pa.string()),
            "t": m[:, 0],
            "alpha": m[:, 1],
            "distance": m[:, 2],
            "sigma_n": m[:, 3],
            "distracted": m[:, 4].astype(np.int64),
        }
    )
    assert tuple(table.column_names) == SAMPLE_COLUMNS
    pq.write_table(table, path)


def with_scales(behaviour: Preset, d0: float, s0: float) -> Preset:
    """The behaviour with other scales d0, s0."""
    inference = replace(behaviour.inference, distance_scale=d0, sigma_scale=s0)
    return replace(behaviour, inference=inference)
