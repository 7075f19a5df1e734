"""The latency of the link between the operator and the pipeline."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: The thesis's measured ping over its VPN: mean 140.9 ms, sd 70.2 ms.
THESIS_MEAN_S = 0.1409
THESIS_SD_S = 0.0702


@dataclass(frozen=True)
class LatencyModel:
    """Delays of the operator's samples, delivered in order.

    The delay is log-normal with the given mean and standard deviation: never negative,
    right-skewed as network delays are, and with exactly the thesis's two moments (a
    normal clipped at 0 would shift both). ``sd_s = 0`` gives a constant delay and
    ``mean_s = 0`` none at all.

    Attributes:
        mean_s: Mean delay, [s]. Default: the thesis's ping.
        sd_s: Standard deviation of the delay, [s].
    """

    mean_s: float = THESIS_MEAN_S
    sd_s: float = THESIS_SD_S

    def __post_init__(self) -> None:
        for name in ("mean_s", "sd_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {v!r}")
        if self.mean_s == 0 and self.sd_s > 0:
            raise ConfigError("a latency with mean 0 must have sd 0")

    def delays(self, n: int, rng: np.random.Generator) -> FloatArray:
        """n independent delays, shape (n,), [s]."""
        if self.mean_s == 0:
            return np.zeros(n)
        if self.sd_s == 0:
            return np.full(n, self.mean_s)
        s2 = math.log1p((self.sd_s / self.mean_s) ** 2)
        mu = math.log(self.mean_s) - 0.5 * s2
        return rng.lognormal(mu, math.sqrt(s2), size=n)

    def arrivals(self, send_times: npt.ArrayLike, rng: np.random.Generator) -> FloatArray:
        """When samples sent at ``send_times`` (sorted, [s]) arrive: each after its delay,
        but never before the one sent before it (the link keeps the order)."""
        sent = np.asarray(send_times, dtype=np.float64)
        return np.maximum.accumulate(sent + self.delays(sent.shape[0], rng))


@dataclass(frozen=True)
class LinkFaults:
    """Faults the operator link injects, on top of its delays (docs/sim.md, "Link
    faults"). All off by default; each draws from the session's own fault stream, so
    turning one on changes nothing else of the episode.

    Attributes:
        loss: Probability that a sample is lost.
        duplicate: Probability that a sample arrives twice (the copy 0-5 ms later).
        reorder: Probability that a sample is held back by 1-3 sample periods, so that
            later samples overtake it.
        burst: Fraction of the time the link is in an outage that loses every sample;
            outages last ``burst_s`` on average (exponential).
        burst_s: Mean length of an outage, [s].
        cut_s: From this time on, no sample arrives (the link is cut), [s]; None: never.
    """

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    burst: float = 0.0
    burst_s: float = 0.3
    cut_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder", "burst"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 1.0:
                raise ConfigError(f"link fault {name} must be a probability in [0, 1), got {v!r}")
        if not (isinstance(self.burst_s, (int, float)) and math.isfinite(self.burst_s)
                and self.burst_s > 0):  # fmt: skip
            raise ConfigError(f"burst_s must be finite and > 0, got {self.burst_s!r}")
        if self.cut_s is not None and not (
            isinstance(self.cut_s, (int, float)) and math.isfinite(self.cut_s) and self.cut_s >= 0
        ):
            raise ConfigError(f"cut_s must be None or a time >= 0, got {self.cut_s!r}")

    @property
    def any(self) -> bool:
        """True when some fault is on."""
        return bool(self.loss or self.duplicate or self.reorder or self.burst) or (
            self.cut_s is not None
        )

    def schedule(
        self, sends: FloatArray, arrivals: FloatArray, period: float, rng: np.random.Generator
    ) -> list[tuple[float, int]]:
        """The deliveries of the samples sent at ``sends`` that would arrive at
        ``arrivals`` on a faultless link: ``(arrival, sample index)``, in arrival order
        (a duplicated sample appears twice, a lost one not at all)."""
        n = sends.shape[0]
        keep: npt.NDArray[np.bool_] = rng.random((n,)) >= self.loss
        if self.burst > 0.0 and n:
            # Outages as a two-state process: mean outage burst_s, mean gap between
            # them burst_s * (1 - burst) / burst.
            end = float(sends[-1]) + 1.0
            gap_s = self.burst_s * (1.0 - self.burst) / self.burst
            t = float(rng.exponential(gap_s))
            while t < end:
                length = float(rng.exponential(self.burst_s))
                keep &= ~((sends >= t) & (sends < t + length))
                t += length + float(rng.exponential(gap_s))
        held = rng.random((n,)) < self.reorder
        at: FloatArray = arrivals + np.where(held, rng.integers(1, 4, n) * period, 0.0)
        copies: npt.NDArray[np.bool_] = rng.random((n,)) < self.duplicate
        extra: FloatArray = rng.uniform(0.0, 0.005, (n,))
        kept = np.flatnonzero(keep)
        twice = kept[copies[kept]]
        out = list(zip(at[kept].tolist(), kept.tolist(), strict=True))
        out += zip((at[twice] + extra[twice]).tolist(), twice.tolist(), strict=True)
        if self.cut_s is not None:
            out = [(a, i) for a, i in out if a < self.cut_s]
        out.sort()
        return out
