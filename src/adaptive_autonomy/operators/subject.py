"""Per-subject parameters of the simulated operators, drawn from a seeded population."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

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

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(
                    f"subject parameter {name} must be finite and >= 0, got {value!r}"
                )
        if self.reach_s <= 0 or self.turn_s <= 0:
            raise ConfigError("reach_s and turn_s must be > 0")


def draw_subject(rng: np.random.Generator) -> SubjectParams:
    """A subject from the simulated population (uniform ranges around typical values)."""
    return SubjectParams(
        reach_s=float(rng.uniform(2.5, 4.0)),
        head_noise_rad=math.radians(float(rng.uniform(0.3, 1.0))),
        hand_noise_m=float(rng.uniform(0.001, 0.004)),
        aim_noise_rad=math.radians(float(rng.uniform(0.8, 2.5))),
        reaction_s=float(rng.uniform(0.25, 0.6)),
        turn_s=float(rng.uniform(0.25, 0.45)),
        dwell_s=float(rng.uniform(1.5, 3.0)),
        drift_mps=float(rng.uniform(0.02, 0.08)),
        wander_m=float(rng.uniform(0.01, 0.03)),
    )
