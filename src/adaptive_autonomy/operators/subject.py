"""Per-subject parameters of the simulated operators, drawn from a seeded population."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class SubjectParams:
    """How one simulated person moves.

    Attributes:
        reach_s: Duration of the reach to the cup (skill), [s].
        head_noise_rad: Standard deviation of the head's orientation noise, [rad].
        hand_noise_m: Standard deviation of the hand's (proxy's) position noise, [m].
        aim_noise_rad: Standard deviation of the proxy's pointing noise, [rad].
        reaction_s: Time from the bell until the head starts to turn, [s].
        turn_s: Duration of a head turn, [s].
        dwell_s: Time spent looking at the distractor (reading its colour), [s].
        drift_mps: Speed at which the hand drifts toward where the head looks while
            distracted, [m/s].
        wander_m: Size of the hand's random wander while distracted, [m].
        away_pace: While the head is away the hand goes on toward the cup at this
            fraction of its pace (0: it stops).
        practice: Exponent of the power law of practice: the k-th trial's reach takes
            ``reach_s * k ** -practice`` (``reach_s`` is the first trial's).
        reach_cv: Trial-to-trial variability of the reach's duration (coefficient of
            variation of a mean-preserving log-normal factor drawn per trial).
        undershoot: How far short of the cup the primary reach ends, as a fraction of
            the route.
        endpoint_sd_m: Standard deviation of the primary reach's endpoint error, per
            axis, [m]. Corrective submovements follow, closed loop on the gripper seen.
        correction_gap_s: Time from the end of one submovement to the next (seeing the
            error and planning the correction), [s].
        correction_s: Duration of a corrective submovement, [s].
        head_gain: The head's share of a gaze shift away from the direction the body
            faces (the eyes do the rest, at most ``EYE_RANGE_DEG`` in the head): 1
            points the head exactly where the operator looks.
    """

    reach_s: float = 3.0
    head_noise_rad: float = math.radians(0.6)
    hand_noise_m: float = 0.002
    aim_noise_rad: float = math.radians(1.5)
    reaction_s: float = 0.4
    turn_s: float = 0.35
    dwell_s: float = 2.0
    drift_mps: float = 0.05
    wander_m: float = 0.02
    away_pace: float = 0.0
    practice: float = 0.0
    reach_cv: float = 0.0
    undershoot: float = 0.0
    endpoint_sd_m: float = 0.0
    correction_gap_s: float = 0.3
    correction_s: float = 0.35
    head_gain: float = 1.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(
                    f"subject parameter {name} must be finite and >= 0, got {value!r}"
                )
        if self.reach_s <= 0 or self.turn_s <= 0 or self.correction_s <= 0:
            raise ConfigError("reach_s, turn_s and correction_s must be > 0")
        if max(self.head_gain, self.reach_cv, self.undershoot, self.away_pace) > 1:
            raise ConfigError("head_gain, reach_cv, undershoot and away_pace must be <= 1")


#: The population's ranges (uniform), each with where it comes from: docs/study.md,
#: "The simulated population", gives the sources.
POPULATION: dict[str, tuple[float, float]] = {
    "reach_s": (2.5, 6.0),
    "head_noise_rad": (math.radians(0.3), math.radians(1.0)),
    "hand_noise_m": (0.001, 0.004),
    "aim_noise_rad": (math.radians(0.8), math.radians(2.5)),
    "reaction_s": (0.25, 0.6),
    "turn_s": (0.25, 0.45),
    "dwell_s": (0.5, 1.5),
    "drift_mps": (0.005, 0.02),
    "wander_m": (0.005, 0.015),
    "away_pace": (0.0, 0.6),
    "practice": (0.05, 0.25),
    "reach_cv": (0.15, 0.35),
    "undershoot": (0.02, 0.08),
    "endpoint_sd_m": (0.002, 0.006),
    "correction_gap_s": (0.2, 0.35),
    "correction_s": (0.25, 0.45),
    "head_gain": (0.6, 0.9),
}


def on_trial(params: SubjectParams, trial: int) -> SubjectParams:
    """The subject as it is on its ``trial``-th trial (from 1): practised."""
    if params.practice == 0 or trial <= 1:
        return params
    return replace(params, reach_s=params.reach_s * trial**-params.practice)


def draw_subject(
    rng: np.random.Generator, ranges: dict[str, tuple[float, float]] | None = None
) -> SubjectParams:
    """A subject from the simulated population, each parameter uniform in its range:
    ``ranges`` (by parameter name) over :data:`POPULATION`, drawn in POPULATION's order
    (one draw each whatever the ranges)."""
    ranges = ranges or {}
    return SubjectParams(
        **{k: float(rng.uniform(*ranges.get(k, lo_hi))) for k, lo_hi in POPULATION.items()}
    )
