"""The protocol: subjects x trials, conditions drawn at random per trial and hidden from
the operator model, a random cup per trial."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..modes import Mode
from ..operators import (
    KINDS,
    DistractedOperator,
    Distraction,
    FocusedOperator,
    Operator,
    SubjectParams,
    draw_kind_params,
    draw_subject,
)
from ..operators.models import HEAD_POSITION
from ..operators.subject import on_trial
from .config import StudyConfig

#: The conditions: distractor (0, 1) x mode (D, I, S), in the report's order.
CONDITIONS = ("0D", "0I", "0S", "1D", "1I", "1S")
#: Colours of the distractor sphere (the subject says which).
COLOURS = ("red", "green", "blue", "yellow", "magenta", "cyan", "white", "orange")
#: How each colour is shown (8-bit RGB).
COLOUR_RGB = {
    "red": (230, 30, 30),
    "green": (30, 190, 60),
    "blue": (40, 80, 240),
    "yellow": (245, 220, 30),
    "magenta": (220, 40, 220),
    "cyan": (30, 220, 230),
    "white": (250, 250, 250),
    "orange": (250, 140, 20),
}


@dataclass(frozen=True)
class TrialSpec:
    """One planned trial.

    Attributes:
        subject: Subject number, from 1.
        trial: Trial number within the subject, from 1.
        distractor: Whether the bell rings (condition 1) or not (0).
        mode: The robot mode (D, I or S): hidden from the operator.
        seed: Seeds the trial's cup, noise and latency.
        params: The subject's movement parameters on this trial (practised).
        distraction: The bell and the distractor (None without a distractor).
        kind: The subject's kind of operator ("standard" or one of
            ``operators.KINDS``).
        kind_params: The subject's parameters of its kind.
        kind_cls: The kind's class, carried with the spec so that a worker that never
            ran ``operators.register_kind`` builds it too (pickled by reference: on a
            Ray worker its module must be importable); None looks the kind up by name.
    """

    subject: int
    trial: int
    distractor: bool
    mode: Mode
    seed: int
    params: SubjectParams
    distraction: Distraction | None
    kind: str = "standard"
    kind_params: tuple[tuple[str, float], ...] = ()
    kind_cls: type | None = field(default=None, repr=False, compare=False)

    @property
    def condition(self) -> str:
        """The thesis's label: "0D", "0I", "1D", "1I"."""
        return f"{int(self.distractor)}{self.mode}"

    def operator(self) -> Operator:
        """The operator model for this trial. It gets the subject and, when there is one,
        the distraction: never the mode (the condition is hidden from it)."""
        if self.kind != "standard":
            cls = self.kind_cls or KINDS[self.kind]
            op: Operator = cls(
                subject=self.params, distraction=self.distraction, **dict(self.kind_params)
            )
            return op
        if self.distraction is not None:
            return DistractedOperator(subject=self.params, distraction=self.distraction)
        return FocusedOperator(subject=self.params)


def _distractor_position(
    rng: np.random.Generator, azimuth_deg: tuple[float, float]
) -> tuple[float, float, float]:
    """Somewhere around the operator, at a bearing from the head in ``azimuth_deg``
    (counted from the table, which lies toward +x: ``StudyConfig.distractor_azimuth_deg``)."""
    head = np.asarray(HEAD_POSITION)
    azimuth = rng.uniform(math.radians(azimuth_deg[0]), math.radians(azimuth_deg[1]))
    dist = rng.uniform(1.5, 2.5)
    height = rng.uniform(-0.3, 0.8)
    p = head + np.array([dist * math.cos(azimuth), dist * math.sin(azimuth), height])
    return (float(p[0]), float(p[1]), float(p[2]))


def plan_trials(
    config: StudyConfig,
    seed: int | None = None,
    subjects: int | None = None,
    trials: int | None = None,
) -> list[TrialSpec]:
    """Every trial of the study, in order. The same seed gives the same plan.

    Args:
        config: The study.
        seed: Overrides ``config.seed`` (the calibration run uses its own).
        subjects: Overrides ``config.subjects``.
        trials: Overrides ``config.trials``.
    """
    root = np.random.SeedSequence(config.seed if seed is None else seed)
    out: list[TrialSpec] = []
    n_subjects = config.subjects if subjects is None else subjects
    n_trials = config.trials if trials is None else trials
    # Kinds in turn, in an order of the seed's own (a stream apart: the subjects' and
    # the trials' draws stay what they are with any mix).
    kinds_rng = np.random.default_rng([config.seed if seed is None else seed, 7919])
    order = [config.operators[int(i)] for i in kinds_rng.permutation(len(config.operators))]
    for s, child in enumerate(root.spawn(n_subjects), start=1):
        rng = np.random.default_rng(child)
        params = draw_subject(rng, config.population)
        kind = order[(s - 1) % len(order)]
        kind_params = tuple(sorted(draw_kind_params(kind, kinds_rng, config.population).items()))
        for k in range(1, n_trials + 1):
            distractor = bool(rng.random() < config.distractor_probability)
            mode = Mode.parse(config.modes[int(rng.integers(len(config.modes)))])
            trial_seed = int(rng.integers(0, 2**31 - 1))
            bell = float(rng.uniform(*config.bell_range_s))
            place = _distractor_position(rng, config.distractor_azimuth_deg)
            colour = str(COLOURS[int(rng.integers(len(COLOURS)))])
            distraction = Distraction(bell, place, colour) if distractor else None
            spec = TrialSpec(
                s, k, distractor, mode, trial_seed, on_trial(params, k), distraction, kind,
                kind_params, KINDS.get(kind),
            )  # fmt: skip
            out.append(spec)
    return out
