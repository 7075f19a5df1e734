"""Recordings as trials: a recording read from a samples file or a bag (ROS 2 or ROS 1)
(:func:`read_recording`, here in the study's room because a bag is read through the
transport room, which the operators' room below may not import), each played open loop
in the cell in each mode (``operators.recorded``), measured by the study's own meter,
with the floor of an oracle for a recording that looks away, into trials.csv and
samples.csv rows that ``aa analyze`` reads as it reads a study's (``aa sim --trace ...
--out DIR``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import numpy as np

from ..errors import ConfigError
from ..modes import Mode
from ..operators.recorded import RecordedOperator, Recording, from_arrays
from ..presets import Preset
from ..transport.record import is_bag
from ..trials.meter import TrialMeter, trial_row
from .runner import OracleStop, TrialOutcome


def read_recording(
    path: str | Path, label: str | None = None, frame: str | None = None
) -> Recording:
    """A recording from a samples file (CSV or Parquet, the columns of ``aa infer``; the
    0/1 column ``label``, if given, says when the operator looked away) or from a bag,
    ROS 2 or ROS 1 (its /vr_rig head and proxy topics, paired as the inference node pairs them; its
    first Cup1Pose is the cup). ``frame`` converts a samples file recorded in another
    convention (``frames.FRAMES``: threejs, unity).

    Raises:
        FileNotFoundError: if there is nothing at ``path``.
        ConfigError: for a label or a frame with a bag, or an unknown frame.
        DataFormatError: for a file that is not a recording (naming what is wrong).
    """
    from ..samples_io import read_label, read_samples

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if is_bag(path):
        if label is not None or frame is not None:
            raise ConfigError("a bag has no label column and is in our frame already: "
                              "give --label and --frame with a CSV or Parquet file")  # fmt: skip
        from ..transport.record import read_messages
        from ..transport.replay import operator_stream
        from ..transport.topics import CUP1

        stream = operator_stream(path)
        cup = None
        for name, _, msg in read_messages(path):
            if name == CUP1:
                p = msg.pose.position
                cup = np.array([p.x, p.y, p.z], dtype=np.float64)
                break
        return from_arrays(stream.t, stream.head_pos, stream.head_wxyz, stream.proxy_pos,
                           stream.proxy_wxyz, None, cup, str(path))  # fmt: skip
    samples = read_samples(path)
    head_pos, head_wxyz = samples.head_pos, samples.head_wxyz
    proxy_pos, proxy_wxyz = samples.proxy_pos, samples.proxy_wxyz
    if frame is not None:
        from ..frames import convert_poses

        head_pos, head_wxyz = convert_poses(frame, head_pos, head_wxyz)
        proxy_pos, proxy_wxyz = convert_poses(frame, proxy_pos, proxy_wxyz)
    away = read_label(path, label) if label is not None else None
    return from_arrays(samples.t, head_pos, head_wxyz, proxy_pos, proxy_wxyz, away, None,
                       str(path))  # fmt: skip


#: The operator and kind columns of a recording's rows.
KIND = "recorded"


@dataclass(frozen=True)
class _Spec:
    """What the meter and :func:`~..trials.meter.trial_row` read of a trial's plan."""

    subject: int
    trial: int
    distractor: bool
    mode: Mode
    seed: int
    distraction: Any
    kind: str = KIND

    @property
    def condition(self) -> str:
        return f"{int(self.distractor)}{self.mode}"


@dataclass(frozen=True)
class RecordedTrial:
    """One recording in one mode: the session's result and the trial's outcome (its
    trials.csv row and samples)."""

    result: Any
    outcome: TrialOutcome


def run_recording(
    operator: Any,
    session: Any,
    modes: list[str],
    behaviour: Preset,
    variant: str,
    subject: int,
    seed: int,
    name: str,
    kind: str = KIND,
) -> tuple[list[RecordedTrial], float | None]:
    """Play one recorded operator (``operators.recorded.RecordedOperator``) in each mode
    with a behaviour's inference and speed rules. ``session`` is
    ``(cell, SessionConfig, Session class)``, the config giving the episode's length,
    link, sample rate and cup. Returns each mode's trial and, for a recording that looks
    away, the floor [m] (mode D with an oracle that stops the arm when the look away
    begins), else None. ``kind`` is the trials' operator_kind (the per-kind goals).

    The trials are numbered in the order of ``modes`` (the subject is the recording), so
    that each has samples of its own in samples.csv. A trial's samples are labelled
    distracted wherever the recording's label says so
    (every look away, for the detection figures); its path while away is the first
    look away's, as a study trial has one."""
    cell, base, session_cls = session
    recording = operator.recording
    interval = recording.interval()
    distraction = None
    if interval is not None:
        distraction = SimpleNamespace(bell_s="", colour="")
    trials = []
    for number, mode in enumerate(modes, start=1):
        cfg = replace(base, mode=Mode.parse(mode), inference=behaviour.inference,
                      policy=behaviour.shared_speed,
                      inference_policy=behaviour.inference_speed,
                      compare_predictors=mode == "S")  # fmt: skip
        spec = _Spec(subject, number, interval is not None, cfg.mode, seed, distraction, kind)
        meter = TrialMeter()
        result = session_cls(cell, operator, cfg).run(seed=seed, meter=meter)
        row = trial_row(cast(Any, spec), variant, name, subject, result.success, result.time_s,
                        cfg.seconds, meter)  # fmt: skip
        if interval is not None:
            row.update(distraction_start_s=interval[0],
                       distraction_end_s=min(interval[1], cfg.seconds))  # fmt: skip
        samples = np.array(meter.trace().table(), dtype=np.float64).reshape(-1, 5)
        samples[:, 4] = _labelled(recording, samples[:, 0])
        trials.append(RecordedTrial(result, TrialOutcome(row, samples)))
    floor = None
    if interval is not None:
        cfg = replace(base, mode=Mode.TELEOPERATION, stop_after_look_away=True)
        meter = TrialMeter()
        session_cls(cell, OracleStop(operator), cfg).run(seed=seed, meter=meter)
        floor = meter.distracted_motion()[0]
        for tr in trials:
            tr.outcome.row["floor_path_m"] = floor
    return trials, floor


def _labelled(recording: Any, t: np.ndarray) -> np.ndarray:
    """The label at each sample time (the recorded sample held at t), 0/1."""
    if recording.away is None:
        return np.zeros(t.shape)
    i = np.clip(np.searchsorted(recording.t, t + 1e-9, side="right") - 1, 0, None)
    return recording.away[i].astype(np.float64)


def _job(job: tuple[Any, ...]) -> tuple[list[RecordedTrial], float | None]:
    """One recording's trials in a worker (its cell made once per process)."""
    from ..trials.session import Session
    from .runner import cell_for

    recording, config, modes, behaviour, variant, subject, seed, kind = job
    return run_recording(RecordedOperator(recording), (cell_for(1), config, Session), modes,
                         behaviour, variant, subject, seed, recording.source, kind)  # fmt: skip


def run_recordings(
    jobs: list[tuple[Any, ...]],
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[tuple[list[RecordedTrial], float | None]]:
    """:func:`run_recording` for each job ``(recording, SessionConfig, modes, behaviour,
    variant, subject, seed, kind)``, in ``workers`` local processes; results in the jobs'
    order (a trial is a pure function of its job: the same whatever runs it)."""
    from .executors import LocalExecutor

    out: dict[int, tuple[list[RecordedTrial], float | None]] = {}
    if progress is not None:
        progress(0, len(jobs))  # the clock of the rate and the ETA starts now
    for i, result in LocalExecutor(workers, chunk=1).imap(_job, jobs):
        out[i] = result
        if progress is not None:
            progress(len(out), len(jobs))
    return [out[i] for i in range(len(jobs))]
