"""The input watchdog (a deadman): when the operator's input stops arriving, the arm
comes to a controlled stop (docs/method.md, "Input age and the controlled stop").

Every driver that executes commands runs one: the simulated session, the console, the
ROS 1 and the Zenoh robot side. Each measures the age of the newest fresh input on *its
own* clock (the receiver's, never a stamp the sender wrote, which could be anything)
and applies the same rule:

- while the newest input is at most ``max_age_s`` old, the command's speed stands;
- past that, the speed ramps down to 0 at ``1 / stop_s`` per second (full speed to 0
  in ``stop_s``), along the target the arm was last given: a category-2 stop, never an
  instant jump, which would make the joints overshoot their new limit;
- the stop ends only when fresh input arrives (a dropped sample is not fresh: see
  :attr:`~adaptive_autonomy.pipeline.Command.dropped`).

Before the first input the arm holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ConfigError

#: The input age limit's default, [s]: five samples at 25 Hz, ~18 at 90 Hz; above the
#: thesis's link (mean 141 ms, sd 70 ms) most of the time.
MAX_AGE_S = 0.2
#: The default time for the controlled stop from full speed, [s]: the UR10's slowest
#: joints brake from 120°/s at 90 % of their 4 rad/s² limit in 0.58 s.
STOP_S = 0.6


@dataclass(frozen=True)
class WatchdogConfig:
    """Options of :class:`Watchdog`.

    Attributes:
        max_age_s: The input age limit on the receiver's clock, [s].
        stop_s: The controlled stop's ramp: from full speed to 0 in this time, [s].
    """

    max_age_s: float = MAX_AGE_S
    stop_s: float = STOP_S

    def __post_init__(self) -> None:
        for name in ("max_age_s", "stop_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"watchdog {name} must be a number, got {v!r}")
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"watchdog {name} must be finite and > 0, got {v!r}")


class Watchdog:
    """The age of one input stream and the speed it allows.

    Example:
        >>> w = Watchdog(WatchdogConfig(max_age_s=0.2, stop_s=0.5))
        >>> w.feed(0.0)
        >>> w.speed(0.1, 1.0), w.speed(0.2, 1.0)      # fresh
        (1.0, 1.0)
        >>> round(w.speed(0.3, 1.0), 3), w.stale       # stale: ramping down
        (0.8, True)
        >>> w.speed(1.0, 1.0)                          # stopped
        0.0
    """

    __slots__ = ("_applied", "_fed", "_t", "config", "stale")

    def __init__(self, config: WatchdogConfig | None = None):
        self.config = config if config is not None else WatchdogConfig()
        self.reset()

    def reset(self) -> None:
        """No input yet: the arm holds."""
        self._fed = -math.inf
        self._t = -math.inf
        self._applied = 0.0
        self.stale = True

    def feed(self, now: float) -> None:
        """Fresh input arrived at ``now`` (the receiver's clock, [s])."""
        if now > self._fed:
            self._fed = now

    def age(self, now: float) -> float:
        """How old the newest fresh input is at ``now``, [s] (inf before any)."""
        return now - self._fed

    def speed(self, now: float, commanded: float, moving: float | None = None) -> float:
        """The speed scale to apply at ``now``: the command's while the input is fresh,
        else ramping down to 0 from the speed last applied, or from ``moving`` (how fast
        the arm actually moves, as a speed scale) if that is lower: the ramp then bites
        at once, as a brake does."""
        if now - self._fed <= self.config.max_age_s:
            applied = commanded
            self.stale = False
        else:
            if not self.stale and moving is not None and moving < self._applied:
                self._applied = moving
            self.stale = True
            since = max(self._t, self._fed + self.config.max_age_s)  # the ramp from here
            dt = now - since if now > since else 0.0
            ramp = self._applied - dt / self.config.stop_s
            applied = min(commanded, ramp) if ramp > 0.0 else 0.0
        self._applied, self._t = applied, now
        return applied
