"""A built-in synthetic operator session: a focused reach, then a distracted stretch.

It is the demo's input and a realistic test signal. The full simulated operators of the
study (with latency, subjects and the bell) live in ``adaptive_autonomy.operators``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import ConfigError
from .geometry import moving_mean
from .quaternion import look_rotation, quat_from_axis_angle, quat_multiply
from .samples_io import SampleArrays

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SyntheticSession:
    """Samples plus the ground truth of which ones were distracted.

    Attributes:
        samples: The operator samples.
        distracted: Shape (N,), True while the operator looks away.
        cup: The reach target, shape (3,), [m].
        distractor: Where the distractor sphere is, shape (3,), [m].
    """

    samples: SampleArrays
    distracted: npt.NDArray[np.bool_]
    cup: FloatArray
    distractor: FloatArray


def _min_jerk(s: FloatArray) -> FloatArray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _jitter(rng: np.random.Generator, q: FloatArray, sd_rad: float) -> FloatArray:
    """Rotate each quaternion by a small random rotation of about ``sd_rad``."""
    axes = rng.normal(size=(q.shape[0], 3))
    angles = rng.normal(scale=sd_rad, size=q.shape[0])
    return quat_multiply(quat_from_axis_angle(axes, angles), q)


def _smooth_noise(rng: np.random.Generator, n: int, sd: float, width: int) -> FloatArray:
    """Low-pass filtered Gaussian noise, shape (n, 3), standard deviation about ``sd``."""
    raw = rng.normal(size=(n + width, 3))
    return moving_mean(raw, width, n) * (sd * np.sqrt(width))


def synthetic_session(
    seed: int = 0, focused_s: float = 6.0, distracted_s: float = 6.0, rate_hz: float = 90.0
) -> SyntheticSession:
    """Make a session: ``focused_s`` of a focused reach toward a cup, then
    ``distracted_s`` of looking at a distractor and around while the hand drifts.

    Raises:
        ConfigError: for non-positive durations or rate.
    """
    if not (focused_s > 0 and distracted_s >= 0 and rate_hz > 0):
        raise ConfigError("focused_s and rate_hz must be > 0 and distracted_s >= 0")
    rng = np.random.default_rng(seed)
    n = round((focused_s + distracted_s) * rate_hz)
    t = np.arange(n) / rate_hz
    distracted = t >= focused_s
    cup = np.array([0.75, 0.30, 0.85])
    distractor = np.array([-0.4, 1.3, 1.7])

    head = np.array([-0.35, -0.15, 1.55]) + _smooth_noise(rng, n, 0.004, 30)
    start = np.array([0.05, -0.35, 1.00])
    stop = cup + np.array([-0.10, -0.04, 0.06])
    reach = _min_jerk(t / (0.85 * focused_s))[:, None]
    proxy = start + reach * (stop - start) + _smooth_noise(rng, n, 0.002, 20)

    # Focused gaze leads the hand along the route and settles on the cup.
    lead = _min_jerk(t / (0.6 * focused_s))[:, None]
    gaze = start + lead * (cup - start) + _smooth_noise(rng, n, 0.01, 20)
    # Distracted: saccades between the distractor and random points around the room.
    idx = np.flatnonzero(distracted)
    if idx.size:
        hops = np.maximum(1, int(distracted_s * 2.5))
        anchors = distractor + rng.normal(scale=0.9, size=(hops, 3))
        anchors[::2] = distractor
        which = np.minimum((np.arange(idx.size) * hops) // idx.size, hops - 1)
        gaze[idx] = anchors[which] + _smooth_noise(rng, idx.size, 0.05, 10)
        drift = np.cumsum(rng.normal(scale=0.002, size=(idx.size, 3)), axis=0)
        toward = (distractor - proxy[idx[0]]) * np.linspace(0.0, 0.15, idx.size)[:, None]
        proxy[idx] = proxy[idx[0]] + drift + toward
    head_q = _jitter(rng, look_rotation(gaze - head), np.deg2rad(0.5))
    aim = cup - proxy
    proxy_q = _jitter(rng, look_rotation(aim), np.deg2rad(1.0))
    samples = SampleArrays(t, head, head_q, proxy, proxy_q)
    return SyntheticSession(samples, distracted, cup, distractor)
