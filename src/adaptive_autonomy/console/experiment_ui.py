"""The subject's controls in experiment mode (one client: the one in control)."""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from ..trials.protocol import COLOURS
from .experiment import AGE_RANGES, HANDEDNESS, LIKERT, Q1, Q2, Experiment


def outcome(e: Experiment) -> str:
    """How the trial ended, in plain words."""
    if e.ended_at is None:
        return ""
    if e.success:
        return f"you reached the cup in {e.ended_at:.1f} s."
    return f"time is up ({e.study.time_limit_s:g} s)."


class ExperimentUI:
    """Subject id, start, the trial's status, the bell, the colour, Q1, Q2.

    Args:
        experiment: The protocol's state.
        client: viser's client handle.
    """

    def __init__(self, experiment: Experiment, client: Any):
        self.experiment = experiment
        self.client = client
        gui = client.gui
        self.info = gui.add_markdown("")
        self.subject = gui.add_text("Subject id", initial_value="")
        self.handedness = gui.add_dropdown("Handedness", options=HANDEDNESS)
        self.age = gui.add_dropdown("Age range", options=AGE_RANGES)
        self.start = gui.add_button("Start experiment")
        self.begin = gui.add_button("Start trial", visible=False)
        self.clock = gui.add_progress_bar(0.0, visible=False, color="blue")
        self.bell = gui.add_html("", visible=False)
        self.colour = gui.add_button_group("Sphere colour", options=COLOURS, visible=False)
        # The questions in full as text; the dropdowns' own labels stay short (a long
        # label wraps over six lines beside its control).
        self.q1_text = gui.add_markdown(f"**{Q1}**", visible=False)
        self.q1 = gui.add_dropdown("Q1 (1-5)", options=LIKERT, initial_value="-", visible=False)
        self.q2_text = gui.add_markdown(f"**{Q2}**", visible=False)
        self.q2 = gui.add_dropdown("Q2 (1-5)", options=LIKERT, initial_value="-", visible=False)
        self.submit = gui.add_button("Submit answers", visible=False)
        self._rung = -1
        self._state = ""

        @self.start.on_click
        def _(event: Any) -> None:
            try:
                experiment.start(
                    str(self.subject.value), str(self.handedness.value), str(self.age.value)
                )
            except ConfigError as e:
                self._tell(str(e))

        @self.begin.on_click
        def _(event: Any) -> None:
            experiment.begin()

        @self.colour.on_click
        def _(event: Any) -> None:
            value = str(event.target.value)
            try:
                experiment.answer_colour(value)
            except ConfigError as e:
                self._tell(str(e))

        @self.submit.on_click
        def _(event: Any) -> None:
            q1, q2 = str(self.q1.value), str(self.q2.value)
            if q1 not in LIKERT[1:] or q2 not in LIKERT[1:]:
                self._tell("answer both questions (1-5) first")
                return
            try:
                experiment.submit(int(q1), int(q2))
            except ConfigError as e:
                self._tell(str(e))

    def tick(self) -> None:
        """Move the time bar (the share of the trial's time limit used)."""
        e = self.experiment
        if e.state == "running":
            used = e.console.episode_time / e.study.time_limit_s
            self.clock.value = float(min(100.0, max(0.0, 100.0 * used)))

    def _tell(self, text: str) -> None:
        self.client.add_notification("Experiment", text, auto_close_seconds=5.0, color="yellow")

    def show(self) -> None:
        """Show the controls that fit the protocol's state (never the condition)."""
        e = self.experiment
        state = e.state
        label, k, n = e.numbering()
        idle = state == "idle"
        self.subject.visible = self.start.visible = idle
        self.handedness.visible = self.age.visible = idle
        self.begin.visible = state == "ready" and not e.simulated
        questions = state == "questions"
        self.q1.visible = self.q2.visible = self.submit.visible = questions
        self.q1_text.visible = self.q2_text.visible = questions
        self.clock.visible = state == "running"
        distracted = e.rung_at is not None
        self.colour.visible = distracted and e.answered_at is None and not e.simulated
        if distracted and state == "running" and e.answered_at is None and self._rung != e._ring:
            self._rung = e._ring
            self.bell.content = e.bell()
            self.bell.visible = True
            self.client.add_notification(
                "Bell!", "Find the sphere and name its colour.", auto_close_seconds=3.0
            )
        elif not distracted or e.answered_at is not None or state != "running":
            self.bell.visible = False
        if questions and self._state != "questions":  # a fresh form for each trial
            self.q1.value = self.q2.value = "-"
        self._state = state
        self.info.content = {
            "idle": "**Experiment.** Enter the subject id and press *Start experiment*.",
            "ready": f"**{label} {k} of {n}.** Press *Start trial*, then *Tracking*, and "
            "move the arm to the cup.",
            "running": f"**{label} {k} of {n}**: reach the cup.",
            "questions": f"**{label} {k} of {n}: {outcome(e)}** Please answer both questions.",
            "done": f"**All {n} trials done. Thank you!** Results: `{e.folder}/trials.csv`.",
        }[state]
