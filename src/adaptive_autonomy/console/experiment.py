"""Experiment mode: the thesis's protocol for real people, in the console (the desktop
page and the headset page run this one object).

A subject enters an id, handedness and age range (``subjects.csv``), runs ``practice``
practice trials (mode D; the second has the bell; ``practice.csv``) and then ``trials``
trials. The conditions (distractor or not,
mode D or I: the thesis's 2x2, with S too when ``modes`` has it) are drawn by the
study's own :func:`~adaptive_autonomy.trials.protocol.plan_trials` and never shown. On a
distractor trial a bell rings at a random moment (a sound and a banner) and a sphere of
a random colour appears; the subject picks its colour. After each trial come Q1 and Q2
(1-5). Each trial appends one row to ``trials.csv`` (the study's
schema, so ``aa analyze`` reads it) and its samples to ``samples.csv``, at once: a crash
loses at most the trial in progress.
"""

from __future__ import annotations

import csv
import re
import zlib
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..modes import Mode
from ..pipeline import Command, Sample
from ..trials.config import StudyConfig
from ..trials.meter import (
    SAMPLE_COLUMNS,
    TRIAL_COLUMNS,
    TrialMeter,
    cell_text,
    sample_rows,
    trial_row,
)
from ..trials.protocol import COLOUR_RGB, COLOURS, TrialSpec, plan_trials
from .bell import bell_html

#: When the bell may ring for a person (desktop reaches take several seconds), [s].
HUMAN_BELL_RANGE_S = (1.0, 5.0)
SUBJECT_ID = re.compile(r"^[A-Za-z0-9_.-]{1,32}$")
Q1 = "Q1: How easy was it to perform the task? (1 very hard - 5 very easy)"
Q2 = (
    "Q2: How good is the system? How well does it respond to your expectation? "
    "(1 very bad - 5 very good)"
)
LIKERT = ("-", "1", "2", "3", "4", "5")
HANDEDNESS = ("unspecified", "right", "left", "both")
AGE_RANGES = ("unspecified", "18-24", "25-34", "35-44", "45-54", "55-64", "65+")
SUBJECT_COLUMNS = (
    "subject", "handedness", "age_range", "started_at", "trials", "practice", "modes", "seed",
)  # fmt: skip


def check_results(folder: Path, name: str, columns: tuple[str, ...]) -> None:
    """Raise if ``folder/name`` exists with another header (appending would corrupt it)."""
    path = folder / name
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open(newline="") as fh:
        header = next(csv.reader(fh), [])
    if tuple(header) != columns:
        raise ConfigError(
            f"{path} exists with other columns; choose another --results folder "
            f"(found {header[:4]}..., expected {list(columns[:4])}...)"
        )


def _append(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    new = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        if new:
            w.writeheader()
        for r in rows:
            w.writerow({k: cell_text(r.get(k, "")) for k in columns})
        fh.flush()


class Experiment:
    """The protocol's state: ``idle`` -> (``ready`` -> ``running`` -> ``questions``) per
    trial -> ``done``. Driven by the subject's GUI and by the console's loop
    (:meth:`poll`, under the console's lock).

    Args:
        console: The console it runs in.
    """

    def __init__(self, console: Any):
        self.console = console
        cfg = console.config
        self.folder = Path(cfg.results)
        self.simulated = cfg.operator == "simulated"
        self.study = StudyConfig(
            seed=cfg.seed,
            subjects=1,
            trials=cfg.trials,
            modes=cfg.modes,
            time_limit_s=cfg.time_limit_s,
            calibrate=False,
            calibration_seed=cfg.seed + 1,
        )
        if not self.simulated:
            self.study = replace(self.study, bell_range_s=HUMAN_BELL_RANGE_S)
        self.state = "idle"
        self.subject = ""
        self.practice = 0 if self.simulated else cfg.practice
        self.plan: list[TrialSpec] = []
        self.index = -1
        self.operator: Any = None
        self.rows: list[dict[str, Any]] = []
        self.ui: Any = None
        self._ring = 0
        self._reset_trial()
        console.on_sample(self._on_sample)
        console.on_tick(self._on_tick)

    # -- protocol ---------------------------------------------------------------------

    @property
    def spec(self) -> TrialSpec | None:
        """The current trial, or None."""
        return self.plan[self.index] if 0 <= self.index < len(self.plan) else None

    @property
    def in_practice(self) -> bool:
        """True during the practice trials."""
        return 0 <= self.index < self.practice

    def numbering(self) -> tuple[str, int, int]:
        """("Practice trial" or "Trial", k, n) of the current trial, for the screens."""
        if self.in_practice:
            return "Practice trial", self.index + 1, self.practice
        return "Trial", self.index + 1 - self.practice, len(self.plan) - self.practice

    def start(
        self, subject: str, handedness: str = "unspecified", age_range: str = "unspecified"
    ) -> None:
        """Record the subject, plan the practice and the trials, get the first ready.

        Raises:
            ConfigError: for an id that is not 1-32 of A-Z a-z 0-9 _ . -, a handedness
                or age range not offered, or a results folder whose files have another
                schema.
        """
        subject = subject.strip()
        if not SUBJECT_ID.match(subject):
            raise ConfigError("the subject id must be 1-32 letters, digits, '_', '.' or '-'")
        if handedness not in HANDEDNESS:
            raise ConfigError(f"handedness must be one of {', '.join(HANDEDNESS)}")
        if age_range not in AGE_RANGES:
            raise ConfigError(f"the age range must be one of {', '.join(AGE_RANGES)}")
        self.folder.mkdir(parents=True, exist_ok=True)
        check_results(self.folder, "trials.csv", TRIAL_COLUMNS)
        check_results(self.folder, "practice.csv", TRIAL_COLUMNS)
        check_results(self.folder, "samples.csv", SAMPLE_COLUMNS)
        check_results(self.folder, "subjects.csv", SUBJECT_COLUMNS)
        with self.console.lock:
            self.subject = subject
            seed = (self.study.seed * 1_000_003 + zlib.crc32(subject.encode())) % (2**31 - 1)
            self.plan = self._practice_plan(seed) + plan_trials(self.study, seed=seed)
            _append(self.folder / "subjects.csv", SUBJECT_COLUMNS, [{
                "subject": subject, "handedness": handedness, "age_range": age_range,
                "started_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "trials": self.study.trials, "practice": self.practice,
                "modes": "".join(self.study.modes), "seed": self.study.seed,
            }])  # fmt: skip
            self.index = -1
            self._next()

    def _practice_plan(self, seed: int) -> list[TrialSpec]:
        """The practice trials: mode D, the second (and every other after it) with the
        bell, on cups of their own (a seed apart from the real trials')."""
        if self.practice == 0:
            return []
        specs = plan_trials(replace(self.study, distractor_probability=1.0), seed=seed + 1,
                            trials=self.practice)  # fmt: skip
        out = []
        for k, sp in enumerate(specs):
            bell = k % 2 == 1
            out.append(replace(sp, trial=k + 1, mode=Mode.TELEOPERATION, distractor=bell,
                               distraction=sp.distraction if bell else None))  # fmt: skip
        return out

    def _next(self) -> None:
        self.index += 1
        if self.index >= len(self.plan):
            self.state = "done"
            self._show()
            return
        self.state = "ready"
        self._show()
        if self.simulated:
            self.begin()

    def begin(self) -> None:
        """Start the current trial: a new cup, the hidden mode, the clock at 0."""
        spec = self.spec
        if spec is None or self.state != "ready":
            return
        with self.console.lock:
            self.operator = spec.operator() if self.simulated else None
            self._reset_trial()
            self.state = "running"
            self.console.reset(seed=spec.seed, mode=spec.mode)
            if self.simulated:  # a simulated operator holds the tracking button
                self.console.input.tracking = True
            self._show()

    def _reset_trial(self) -> None:
        spec = self.spec
        bell = spec.distraction.bell_s if spec is not None and spec.distraction else None
        self.meter = TrialMeter(self.study.alpha_threshold, bell)
        self.rung_at: float | None = None
        self.answer: str = ""
        self.answered_at: float | None = None
        self.ended_at: float | None = None
        self.success = False

    def _distracted(self, t: float) -> bool:
        if self.simulated and self.operator is not None:
            interval = self.operator.distraction_interval()
            return interval is not None and interval[0] <= t < interval[1]
        return self.rung_at is not None and t >= self.rung_at and self.answered_at is None

    def _on_sample(self, sample: Sample, command: Command) -> None:
        if self.state == "running":
            t = self.console.episode_time
            self.meter.on_sample(t, command, self.console.robot, self._distracted(t))

    def _on_tick(self, t: float, tcp: Any) -> None:
        if self.state == "running":
            self.meter.on_tick(t, tcp, self._distracted(t))

    def poll(self) -> None:
        """Ring the bell, end the trial (success or time limit); called by the loop."""
        console = self.console
        t = console.episode_time
        if self.state != "running":
            return
        spec = self.spec
        assert spec is not None
        d = spec.distraction
        if d is not None and self.rung_at is None and t >= d.bell_s:
            self.rung_at = t
            self._distractor(d.position, COLOUR_RGB.get(d.colour, (255, 0, 0)))
            self._ring += 1
            self._show()
        if self.simulated and d is not None and self.answered_at is None:
            interval = self.operator.distraction_interval()
            if interval is not None and t >= interval[1]:  # the operator "says" it
                self.answer, self.answered_at = d.colour, t
                self._distractor(None, None)
        if console.cell.success():
            self._end(t, True)
        elif t >= self.study.time_limit_s:
            self._end(t, False)

    def _end(self, t: float, success: bool) -> None:
        self.ended_at, self.success = t, success
        self.console.input.tracking = False
        self._distractor(None, None)
        if self.simulated:
            self._write(q1="", q2="")
            return
        self.state = "questions"
        self._show()

    def answer_colour(self, colour: str) -> None:
        """The subject names the sphere's colour (ends the distraction)."""
        if colour not in COLOURS:
            raise ConfigError(f"unknown colour {colour!r}")
        with self.console.lock:
            if self.rung_at is None or self.answered_at is not None:
                return
            self.answer = colour
            self.answered_at = (
                self.console.episode_time if self.state == "running" else self.ended_at
            )
            self._distractor(None, None)
            self._show()

    def submit(self, q1: int, q2: int) -> None:
        """The two Likert answers (1-5); writes the trial and moves on.

        Raises:
            ConfigError: for answers outside 1-5, or a distractor trial whose colour is
                not answered yet.
        """
        if not (1 <= int(q1) <= 5 and 1 <= int(q2) <= 5):
            raise ConfigError("answer both questions with 1-5")
        with self.console.lock:
            if self.state != "questions":
                return
            if self.rung_at is not None and self.answered_at is None:
                raise ConfigError("first say the sphere's colour")
            self._write(q1=int(q1), q2=int(q2))

    def _write(self, q1: Any, q2: Any) -> None:
        spec = self.spec
        assert spec is not None and self.ended_at is not None
        row = trial_row(
            spec, "console", self.console.config.operator, self.subject, self.success,
            self.ended_at, self.study.time_limit_s, self.meter,
        )  # fmt: skip
        row.update(q1_ease=q1, q2_quality=q2)
        d = spec.distraction
        if d is not None:
            start = self.rung_at if self.rung_at is not None else d.bell_s
            if self.simulated and self.operator is not None:
                interval = self.operator.distraction_interval()
                if interval is not None:
                    start = interval[0]
            end = self.answered_at if self.answered_at is not None else self.ended_at
            row.update(distraction_start_s=start, distraction_end_s=end, colour_answer=self.answer)
        if self.in_practice:  # its own file: never mixed with the real trials
            _append(self.folder / "practice.csv", TRIAL_COLUMNS, [row])
            self._next()
            return
        self.rows.append(row)
        _append(self.folder / "trials.csv", TRIAL_COLUMNS, [row])
        head = {
            "variant": "console",
            "subject": self.subject,
            "trial": spec.trial,
            "condition": spec.condition,
        }
        _append(
            self.folder / "samples.csv", SAMPLE_COLUMNS, sample_rows(self.meter.trace(), **head)
        )
        self._next()

    def _distractor(self, position: Any, rgb: Any) -> None:
        view = self.console.view
        self.console.distractor_state = None if position is None else (position, rgb)
        self.console.post(lambda: view.show_distractor(position, rgb))

    # -- GUI --------------------------------------------------------------------------

    def attach(self, client: Any) -> Any:
        """Build the subject's controls in ``client``'s GUI."""
        from .experiment_ui import ExperimentUI

        self.ui = ExperimentUI(self, client)
        self._show()
        return self.ui

    def _show(self) -> None:
        ui = self.ui
        if ui is not None:
            self.console.post(ui.show)

    def bell(self) -> str:
        """The bell's HTML for the current ring."""
        return bell_html(self._ring)
