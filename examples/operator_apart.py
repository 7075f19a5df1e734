"""An operator kind written apart from ``operators/models.py``, on other assumptions, to
check that a preset is not tuned to our own simulated operators alone (docs/study.md,
"An operator written apart"). It is not the held-out check: the same people wrote it.

What it assumes, where ours assume otherwise:

- the head sways (1 cm at 0.2-0.3 Hz) and its aim wanders as an AR(1) process (1 deg,
  0.3 s), not as smoothed white noise;
- the head points a constant offset away from where the eyes look (yaw N(0, offset_deg),
  pitch |N(0, offset_deg)| below: the eyes make the rest), drawn per trial;
- the reach's duration follows Fitts' law, with a velocity profile skewed early
  (0.5 (1 - cos(pi u^0.85))), not minimum jerk;
- the proxy is held at a fixed aim, from the start toward a point 0.15 m below the cup
  and pitched ``tilt_deg`` further down (a controller's grip pose lies off its pointing
  ray), not pointed at the cup;
- head turns follow the main sequence (0.1 s + 2.5 ms per degree), and while the head
  is away the hand goes on at ``pace_away`` of its pace;
- it closes the gripper once the gripper it sees is within 2.5 cm of the cup, and opens
  it again after 0.3 s of missing by more than 3.5 cm.

The kind ``apart_above`` is the same operator mirrored: the head points above where the
eyes look, and the proxy is held toward a point 0.15 m above the cup, pitched
``above_tilt_deg`` further up (its parameters are the ``above_`` ones, drawn alike).

    aa experiment --import examples/operator_apart.py --config examples/operator-apart.toml
    aa experiment --import examples/operator_apart.py --config examples/operator-apart-above.toml
"""

from __future__ import annotations

import math

import numpy as np

from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import register_kind
from adaptive_autonomy.pipeline import RobotState, Sample

HEAD = np.array([-0.35, -0.75, 0.9])


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip


def _look(d: np.ndarray) -> np.ndarray:
    """The quaternion (w, x, y, z) whose +x axis points along ``d`` (yaw, then pitch)."""
    d = d / np.linalg.norm(d)
    yaw, pitch = math.atan2(d[1], d[0]), -math.asin(max(-1.0, min(1.0, d[2])))
    return _mul(
        np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]),
        np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]),
    )


def _turned(d: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """The direction ``d`` turned by ``yaw`` about the vertical and ``pitch`` up."""
    d = d / np.linalg.norm(d)
    az = math.atan2(d[1], d[0]) + yaw
    el = math.asin(max(-1.0, min(1.0, d[2]))) + pitch
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _smooth(u: float) -> float:
    return u * u * (3.0 - 2.0 * u)


class ApartOperator:
    """The operator described above (the ``Operator`` protocol of operators/base.py)."""

    above = False  # the mirror (AboveOperator): head and proxy above, not below

    def __init__(
        self,
        subject: object = None,
        distraction: object = None,
        pace_away: float = 0.5,
        offset_deg: float = 8.0,
        tilt_deg: float = 15.0,
    ):
        self.subject, self.distraction = subject, distraction
        self.pace_away, self.offset_deg, self.tilt_deg = pace_away, offset_deg, tilt_deg

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        self.rng = rng
        self.start = robot.gripper.position.copy()
        self.cup = robot.cups[0].position.copy()
        self.head0 = HEAD + rng.normal(0.0, 0.03, 3)
        dist = float(np.linalg.norm(self.cup - self.start))
        self.reach_s = 0.9 + 0.25 * math.log2(2 * dist / 0.04) + rng.normal(0.0, 0.15)
        off = math.radians(self.offset_deg)
        yaw, pitch = rng.normal(0.0, off), abs(rng.normal(0.0, off))
        tilt, low = math.radians(self.tilt_deg), 0.15
        if not self.above:  # the head below where the eyes look, the proxy held low
            pitch, tilt, low = -pitch, -tilt, -low
        self.offset = (yaw, pitch)
        self.aim = _turned(self.cup - self.start + np.array([0.0, 0.0, low]), 0.0, tilt)
        self.wander = np.zeros(2)
        self.last_t, self.progress = 0.0, 0.0
        self.closed, self.missing_since = False, None
        self.away: tuple[float, float] | None = None
        if self.distraction is not None:
            to_d = np.asarray(self.distraction.position) - self.head0
            to_c = self.cup - self.head0
            cos = to_d @ to_c / np.linalg.norm(to_d) / np.linalg.norm(to_c)
            amplitude = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
            self.turn_s = 0.1 + 0.0025 * amplitude + rng.uniform(0.0, 0.08)
            self.dwell_s = rng.uniform(0.8, 1.8)
            start = self.distraction.bell_s + rng.uniform(0.2, 0.45)
            self.away = (start, start + 2 * self.turn_s + self.dwell_s)

    def distraction_interval(self) -> tuple[float, float] | None:
        return self.away

    def _away_share(self, t: float) -> float:
        """How far the gaze has turned to the distractor, 0 to 1."""
        if self.away is None or not self.away[0] <= t < self.away[1]:
            return 0.0
        x = t - self.away[0]
        if x < self.turn_s:
            return _smooth(x / self.turn_s)
        if x < self.turn_s + self.dwell_s:
            return 1.0
        return 1.0 - _smooth((x - self.turn_s - self.dwell_s) / self.turn_s)

    def sample(self, t: float, robot: RobotState) -> Sample:
        dt = max(t - self.last_t, 1e-3)
        self.last_t = t
        keep = math.exp(-dt / 0.3)
        self.wander = keep * self.wander + math.sqrt(1.0 - keep * keep) * self.rng.normal(
            0.0, math.radians(1.0), 2
        )
        head = self.head0 + 0.01 * np.array(
            [math.sin(2 * math.pi * 0.3 * t), math.cos(2 * math.pi * 0.23 * t), 0.0]
        )
        w = self._away_share(t)
        pace = self.pace_away if w > 0.0 else 1.0
        self.progress = min(1.0, self.progress + pace * dt / self.reach_s)
        u = self.progress
        hand = self.start + 0.5 * (1.0 - math.cos(math.pi * u**0.85)) * (self.cup - self.start)
        if u >= 1.0:  # the finish, closed loop: where the gripper and the cup are now
            cup, grip = robot.cups[0].position, robot.gripper.position
            hand = hand + (cup - self.cup) + 0.5 * (cup - grip)
            miss = float(np.linalg.norm(cup - grip))
            if miss < 0.025:
                self.closed, self.missing_since = True, None
            elif self.closed and miss > 0.035:
                if self.missing_since is None:
                    self.missing_since = t
                elif t - self.missing_since > 0.3:
                    self.closed, self.missing_since = False, None
        hand = hand + self.rng.normal(0.0, 0.0015, 3)
        yaw, pitch = self.offset[0] + self.wander[0], self.offset[1] + self.wander[1]
        look = _turned(hand + 0.3 * (self.cup - hand) - head, yaw, pitch)
        if w > 0.0:
            there = np.asarray(self.distraction.position) - head
            look = (1.0 - w) * look + w * _turned(there, self.wander[0], self.wander[1])
        aim = _turned(self.aim, self.rng.normal(0.0, 0.02), self.rng.normal(0.0, 0.02))
        return Sample(t, Pose(head, _look(look)), Pose(hand, _look(aim)), True, self.closed)


class AboveOperator(ApartOperator):
    """The same operator mirrored: the head points above where the eyes look and the
    proxy is held above its aim. Its parameters are apart's, named ``above_`` (two kinds
    may not share a parameter's name)."""

    above = True

    def __init__(self, subject: object = None, distraction: object = None, **params: float):
        super().__init__(
            subject, distraction, **{k.removeprefix("above_"): v for k, v in params.items()}
        )


RANGES = {"pace_away": (0.0, 1.0), "offset_deg": (4.0, 12.0), "tilt_deg": (10.0, 25.0)}
register_kind("apart", ApartOperator, RANGES)
register_kind("apart_above", AboveOperator, {f"above_{k}": v for k, v in RANGES.items()})
