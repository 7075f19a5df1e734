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
