"""``gaze_lead_adapt``'s capped running mean (:mod:`~adaptive_autonomy.attention`), in a
module of its own that stays Python: the compiled batch engine compiles this very
function with numba (one rule for both forms), which it can only do from its Python
source, and :mod:`~adaptive_autonomy.native` compiles ``attention`` with mypyc."""

from __future__ import annotations

import math

#: Each reading counts at most ``JITTER_CAP`` times the running mean, or ``JITTER_FLOOR``
#: [rad], if that is more (so that a turn's own curvature moves the mean little).
JITTER_CAP = 3.0
JITTER_FLOOR = math.radians(1.0)


def capped_mean(mean: float, n: int, s: float, decay: float) -> tuple[float, int]:
    """The running mean of ``gaze_lead_adapt``'s readings (the jitter, the wander) after
    one more, ``s``: it counts at most ``JITTER_CAP`` times the mean (or
    ``JITTER_FLOOR``, if that is more), with weight ``decay``, or 1/n while that is more
    (the mean of all so far). Returns (the mean, n)."""
    cap = JITTER_CAP * mean
    if cap < JITTER_FLOOR:
        cap = JITTER_FLOOR
    n += 1
    first = 1.0 / n
    return mean + ((s if s < cap else cap) - mean) * (decay if decay > first else first), n
