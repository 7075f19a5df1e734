"""The subject's controls in experiment mode (one client: the one in control)."""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from ..trials.protocol import COLOURS
from .experiment import AGE_RANGES, HANDEDNESS, LIKERT, Q1, Q2, Experiment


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
        self.bell = gui.add_html("", visible=False)
        self.colour = gui.add_button_group("Sphere colour", options=COLOURS, visible=False)
        self.q1 = gui.add_dropdown(Q1, options=LIKERT, initial_value="-", visible=False)
        self.q2 = gui.add_dropdown(Q2, options=LIKERT, initial_value="-", visible=False)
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
            "questions": f"**{label} {k} of {n} done.** Please answer both questions.",
            "done": f"**All {n} trials done. Thank you!** Results: `{e.folder}/trials.csv`.",
        }[state]
