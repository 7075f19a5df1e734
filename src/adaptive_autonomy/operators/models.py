"""The simulated operators of the study: focused and distracted.

Both are open loop in the hand (they do not watch the arm, so they cannot know the
condition: D or I is hidden from them, as from the thesis's subjects) and close the
gripper once the reach is done. The distracted one hears a bell, turns to a distractor
sphere, reads its colour and turns back, while its hand drifts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..geometry import Pose, floats3, moving_mean, norm3
from ..native import mypyc_attr
from ..pipeline import RobotState, Sample
from ..quaternion import (
    Quat,
    look_rotation,
    look_rotation_floats,
    quat_from_axis_angle_floats,
    quat_multiply_floats,
)
from .scripted import min_jerk
from .subject import SubjectParams

FloatArray = npt.NDArray[np.float64]

#: Where the operator's head is: standing beside the table, eyes ~0.85 m above it.
HEAD_POSITION = (-0.3, -0.7, 0.85)
#: Fractions of the route on which the gaze anchors, ahead of the hand (Land & Hayhoe:
#: the eyes lead the hand to intermediate points, then to the target).
GAZE_ANCHORS = (0.35, 0.7, 1.0)
#: The most the eyes stay turned in the head at the end of a gaze shift, [deg]: the
#: head makes up the rest (Guitton and Volle, 1987; Freedman and Sparks, 1997).
EYE_RANGE_DEG = 25.0
#: The operator corrects the reach while the gripper it sees is farther than this from
#: the cup, [m].
ON_TARGET_M = 0.015
#: When the cup it sees has moved since its last correction (the gripper pushes it), the
#: operator's next correction aims this far above the cup, [m], and comes down after.
BACK_OFF_M = 0.06


@dataclass(frozen=True)
class Distraction:
    """The bell and the distractor of one trial (chosen by the protocol).

    Attributes:
        bell_s: When the bell rings, from the start of the trial, [s].
        position: Where the distractor sphere appears, shape (3,), [m].
        colour: Its colour (the subject says it), for the record.
    """

    bell_s: float
    position: tuple[float, float, float]
    colour: str = "red"


Vec3 = tuple[float, float, float]


def _length(v: Sequence[float]) -> float:
    x, y, z = v
    return math.sqrt(x * x + y * y + z * z)


def _lerp3(a: Sequence[float], b: Sequence[float], w: float) -> Vec3:
    """``a + w * (b - a)`` in plain floats (numpy's element operations, in its order)."""
    return a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])


def _wobbled(q: Sequence[float], noise: Sequence[float], scale: float) -> Quat:
    """``q`` turned by a small rotation: the axis-angle vector ``noise * scale``."""
    wx, wy, wz = noise[0] * scale, noise[1] * scale, noise[2] * scale
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle > 0:
        return quat_multiply_floats(quat_from_axis_angle_floats(wx, wy, wz, angle), q)
    w, x, y, z = q
    return w, x, y, z


# The pre-drawn noise arrays of a plan, and how many rows of them are made floats at once.
_NOISE = ("hand_noise", "gaze_noise", "aim_noise", "wander")
_ROW_BLOCK = 128


def _smooth_noise(rng: np.random.Generator, n: int, sd: float, width: int) -> FloatArray:
    raw = rng.normal(size=(n + width, 3))
    return moving_mean(raw, width, n) * (sd * math.sqrt(width))


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class FocusedOperator:
    """Looks ahead along the route to the cup and moves the proxy there with a
    minimum-jerk profile, its forward axis pointing along the way; closes the gripper
    at the cup.

    Attributes:
        subject: How this person moves.
        horizon_s: Length of the pre-drawn noise, [s] (longer trials repeat it).
        close_after_s: Close the gripper this long after the reach ends, [s].
    """

    subject: SubjectParams = field(default_factory=SubjectParams)
    horizon_s: float = 30.0
    close_after_s: float = 0.3
    _plan: dict | None = field(default=None, init=False, repr=False)

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        """Plan the episode: the route from the gripper to the first cup, and the noise."""
        if not robot.cups:
            raise ConfigError(f"{type(self).__name__} needs a cup in the robot state")
        start = robot.gripper.position.copy()
        goal = robot.cups[0].position.copy()
        n = int(self.horizon_s * 100) + 1  # noise at 100 Hz, indexed by time
        s = self.subject
        self._plan = {
            "start": start,
            "goal": goal,
            "head": np.asarray(HEAD_POSITION, dtype=np.float64),
            "aim": look_rotation(goal - start)
            if norm3(goal - start) > 1e-6
            else robot.gripper.wxyz,
            "hand_noise": _smooth_noise(rng, n, s.hand_noise_m, 25),
            "gaze_noise": _smooth_noise(rng, n, 1.0, 12),
            "aim_noise": _smooth_noise(rng, n, 1.0, 25),
            "rng": rng,
            "reach_s": s.reach_s,
        }
        self._plan_floats()
        self._extra_reset(rng)
        self._plan_motor_variability(rng)

    def _plan_floats(self) -> None:
        """The plan's vectors as plain floats and its noise as lists of rows, for the
        per-sample work (for one 3-vector numpy's call overhead outweighs its
        arithmetic). The same numbers: numpy's element operations on float64 are the
        plain float ones."""
        p = self._plan
        assert p is not None
        p["start_f"], p["goal_f"] = floats3(p["start"]), floats3(p["goal"])
        p["head_f"] = floats3(p["head"])
        p["aim_f"] = tuple(p["aim"].tolist())
        p["body_f"] = floats3(p["start"] - p["head"])
        # The noise rows are made as floats when a sample first reaches them: a trial
        # that succeeds in 5 s uses a sixth of the 30 s drawn.
        p["rows"], p["filled"] = len(p["hand_noise"]), 0
        for name in _NOISE:
            p[name + "_f"] = []

    def _fill_rows(self, i: int) -> None:
        """Extend the noise rows as floats (``*_f``) to cover row ``i`` and a block beyond."""
        p = self._plan
        assert p is not None
        lo, hi = p["filled"], min(p["rows"], i + _ROW_BLOCK)
        for name in _NOISE:
            if name in p:
                p[name + "_f"].extend(p[name][lo:hi].tolist())
        p["filled"] = hi

    def _plan_motor_variability(self, rng: np.random.Generator) -> None:
        """This trial's reach duration (a mean-preserving log-normal factor of
        ``reach_cv``) and the primary reach's endpoint error: it falls ``undershoot`` of
        the route short of the cup and ``endpoint_sd_m`` off per axis. Corrections
        follow (:meth:`_correct`)."""
        s, p = self.subject, self._plan
        assert p is not None
        if s.reach_cv > 0:
            sigma = math.sqrt(math.log1p(s.reach_cv**2))
            p["reach_s"] = s.reach_s * math.exp(float(rng.normal(0.0, sigma)) - sigma**2 / 2)
        route = p["goal"] - p["start"]
        error = -s.undershoot * route + rng.normal(0.0, 1.0, size=3) * s.endpoint_sd_m
        p["primary_error"] = error
        p["primary_error_f"] = floats3(error)
        p["offset_from"] = p["offset_to"] = error
        p["corr_t0"] = -math.inf
        p["next_look"] = None
        p["seen"] = None
        p["on_target"] = False
        p["cup_seen"] = None

    def _correct(self, t: float, robot: RobotState) -> None:
        """Corrective submovements (Meyer et al., 1988), closed loop on the gripper the
        operator sees (through the link) and move-and-wait (Ferrell, 1965): once the
        primary reach is done, every ``correction_gap_s`` the operator looks; if the
        gripper it sees has settled and is more than ``ON_TARGET_M`` off the cup, the
        hand moves the proxy by that error over ``correction_s`` (from above, if the cup
        moved since its last correction: ``BACK_OFF_M``)."""
        p = self._plan
        assert p is not None
        s = self.subject
        if not robot.cups or not robot.cups[0].is_valid() or not robot.gripper.is_valid():
            return
        done = self.reach_done_s()
        if t < done:
            return
        if p["next_look"] is None:
            p["next_look"] = done + s.correction_gap_s
        if t < p["next_look"]:
            return
        seen = robot.gripper.position.copy()
        moved = math.inf if p["seen"] is None else norm3(seen - p["seen"])
        p["seen"] = seen
        error = robot.cups[0].position - seen
        if moved > ON_TARGET_M / 2 or norm3(error) <= ON_TARGET_M:
            p["on_target"] = p["on_target"] or moved <= ON_TARGET_M / 2
            p["next_look"] = t + s.correction_gap_s  # still moving, or on the cup: wait
            return
        now = np.array(self._endpoint(t))
        cup = robot.cups[0].position
        pushed = p.get("cup_seen") is not None and norm3(cup - p["cup_seen"]) > 0.01
        p["cup_seen"] = cup.copy()
        if pushed:  # the gripper pushes the cup: back off above it, then come down again
            error = error + np.array([0.0, 0.0, BACK_OFF_M])
        p["offset_from"], p["offset_to"], p["corr_t0"] = now, now + error, t
        p["next_look"] = t + s.correction_s + s.correction_gap_s
        p["seen"] = None

    def _closes(self, t: float) -> bool:
        """Close the gripper once the reach is done and the gripper seen is on the cup
        (then keep it closed)."""
        p = self._plan
        assert p is not None
        return bool(p["on_target"]) and t >= self.reach_done_s() + self.close_after_s

    def _endpoint(self, t: float) -> Vec3:
        """The hand's offset from its planned route at time t: the primary reach's
        error grows with the reach; each correction then moves it by what it saw."""
        p = self._plan
        assert p is not None
        done = self.reach_done_s()
        if t < done:
            w = min_jerk(t / done)
            ex, ey, ez = p["primary_error_f"]
            return ex * w, ey * w, ez * w
        w = min_jerk((t - p["corr_t0"]) / self.subject.correction_s)
        return _lerp3(p["offset_from"].tolist(), p["offset_to"].tolist(), w)

    def reach_done_s(self) -> float:
        """When the primary reach arrives at the cup, [s]."""
        p = self._plan
        assert p is not None
        return float(p["reach_s"])

    def _extra_reset(self, rng: np.random.Generator) -> None:
        """Hook for subclasses."""

    def _index(self, t: float) -> int:
        """The noise row of time ``t`` (100 Hz), its float rows made up to it."""
        p = self._plan
        assert p is not None
        i = int(t * 100) % p["rows"]
        if i >= p["filled"]:
            self._fill_rows(i)
        return i

    def _gaze_point(self, progress: float) -> Vec3:
        p = self._plan
        assert p is not None
        ahead = 1.0
        for a in GAZE_ANCHORS:
            if a > progress + 0.05:
                ahead = a
                break
        return _lerp3(p["start_f"], p["goal_f"], ahead)

    # The head and the proxy are made per sample in plain floats: for one 3-vector
    # numpy's call overhead outweighs its arithmetic. The same operations in the same
    # order as the array forms, so the same numbers.

    def _head(self, t: float, gaze: Sequence[float] | FloatArray) -> Pose:
        p = self._plan
        assert p is not None
        i = self._index(t)
        hx, hy, hz = head = p["head_f"]
        gx, gy, gz = floats3(gaze)
        base = look_rotation_floats(*self._head_direction((gx - hx, gy - hy, gz - hz)))
        q = _wobbled(base, p["gaze_noise_f"][i], self.subject.head_noise_rad)
        return Pose._of(head, q)

    def _head_direction(self, look: tuple[float, float, float]) -> tuple[float, float, float]:
        """Where the head points when the eyes look along ``look``: turned from the
        direction the body faces (toward the arm's start) by ``head_gain`` of the gaze
        shift, the eyes in the head never more than ``EYE_RANGE_DEG`` off."""
        gain = self.subject.head_gain
        if gain >= 1.0:
            return look
        p = self._plan
        assert p is not None
        body = p["body_f"]
        nb, ng = _length(body), _length(look)
        b0, b1, b2 = body[0] / nb, body[1] / nb, body[2] / nb
        g0, g1, g2 = look[0] / ng, look[1] / ng, look[2] / ng
        angle = math.acos(min(1.0, max(-1.0, b0 * g0 + b1 * g1 + b2 * g2)))
        if angle < 1e-9:
            return g0, g1, g2
        eyes = min((1.0 - gain) * angle, math.radians(EYE_RANGE_DEG))
        w = (angle - eyes) / angle  # slerp from the body's direction to the gaze
        sin = math.sin(angle)
        sb, sg = math.sin((1 - w) * angle), math.sin(w * angle)
        return (sb * b0 + sg * g0) / sin, (sb * b1 + sg * g1) / sin, (sb * b2 + sg * g2) / sin

    def _proxy(self, t: float, position: Sequence[float]) -> Pose:
        p = self._plan
        assert p is not None
        i = self._index(t)
        q = _wobbled(p["aim_f"], p["aim_noise_f"][i], self.subject.aim_noise_rad)
        nx, ny, nz = p["hand_noise_f"][i]
        ex, ey, ez = self._endpoint(t)
        x, y, z = position
        return Pose._of(((x + nx) + ex, (y + ny) + ey, (z + nz) + ez), q)

    def _see(self, robot: RobotState) -> None:
        """Keep the goal on the cup where it is now: a person watches the cup (and aims
        again if the arm has pushed it), though never the arm's mode."""
        p = self._plan
        assert p is not None
        if robot.cups and robot.cups[0].is_valid():
            cup = robot.cups[0].position
            cx, cy, cz = cup.tolist()
            gx, gy, gz = p["goal_f"]
            dx, dy, dz = cx - gx, cy - gy, cz - gz
            if math.sqrt(dx * dx + dy * dy + dz * dz) > 1e-4:
                p["goal"] = cup.copy()
                p["goal_f"] = (cx, cy, cz)
                route = p["goal"] - p["start"]
                if norm3(route) > 1e-6:
                    p["aim"] = look_rotation(route)
                    p["aim_f"] = tuple(p["aim"].tolist())

    def progress(self, t: float) -> float:
        """Fraction of the route done at time t (minimum jerk), in [0, 1]."""
        assert self._plan is not None
        return min_jerk(t / self._plan["reach_s"])

    def sample(self, t: float, robot: RobotState) -> Sample:
        """The head looks ahead on the route; the proxy moves along it."""
        p = self._plan
        if p is None:
            raise ConfigError("call reset() before sample()")
        self._see(robot)
        s = self.progress(t)
        hand = _lerp3(p["start_f"], p["goal_f"], s)
        self._correct(t, robot)
        closed = self._closes(t)
        return Sample(t, self._head(t, self._gaze_point(s)), self._proxy(t, hand), True, closed)

    def distracted_at(self, t: float) -> bool:
        """Whether the operator is looking away at time t (never, for this one)."""
        return False

    def distraction_interval(self) -> tuple[float, float] | None:
        """When the operator looks away, [s], or None."""
        return None


@mypyc_attr(allow_interpreted_subclasses=True)
@dataclass
class DistractedOperator(FocusedOperator):
    """As :class:`FocusedOperator`, but a bell rings: after a reaction time the head
    turns to the distractor, dwells there (reading its colour) and turns back. While it
    is away the hand stops reaching, drifts toward where the head looks and wanders;
    afterwards it resumes the reach from where it drifted to.

    Attributes:
        distraction: The bell and the distractor, set by the protocol per trial.
    """

    distraction: Distraction | None = field(
        default_factory=lambda: Distraction(1.0, (-0.5, 1.2, 1.2))
    )

    def _extra_reset(self, rng: np.random.Generator) -> None:
        s, d = self.subject, self.distraction
        assert d is not None  # (a kind without one plans no look away)
        away = d.bell_s + s.reaction_s
        back = away + s.turn_s + s.dwell_s + s.turn_s
        assert self._plan is not None
        self._plan["away"] = away
        self._plan["back"] = back
        n = self._plan["hand_noise"].shape[0]
        self._plan["wander"] = _smooth_noise(rng, n, s.wander_m, 60)

    def drift_speed(self) -> float:
        """How fast the hand drifts toward where the head looks while away, [m/s]."""
        return self.subject.drift_mps

    def distraction_interval(self) -> tuple[float, float] | None:
        p = self._plan
        if p is None or not math.isfinite(p["away"]):
            return None
        return (p["away"], p["back"])

    def distracted_at(self, t: float) -> bool:
        interval = self.distraction_interval()
        return interval is not None and interval[0] <= t < interval[1]

    def _hand(self, t: float) -> Vec3:
        """Where the hand is at time t: reach, slow down (``away_pace``) and drift,
        resume."""
        p = self._plan
        assert p is not None
        start, goal, away, back = p["start_f"], p["goal_f"], p["away"], p["back"]
        if t < away:
            return _lerp3(start, goal, self.progress(t))
        drift_until = min(t, back)
        hx, hy, hz = _lerp3(start, goal, self.progress(self._clock(drift_until)))
        d = self.distraction
        assert d is not None
        dx, dy, dz = d.position
        tx, ty, tz = dx - hx, dy - hy, dz - hz
        n = max(math.sqrt(tx * tx + ty * ty + tz * tz), 1e-9)
        tx, ty, tz = tx / n, ty / n, tz / n
        v, dt = self.drift_speed(), drift_until - away
        wander = p["wander_f"]
        w1, w0 = wander[self._index(drift_until)], wander[self._index(away)]
        drifted = (
            ((hx + (tx * v) * dt) + w1[0]) - w0[0],
            ((hy + (ty * v) * dt) + w1[1]) - w0[1],
            ((hz + (tz * v) * dt) + w1[2]) - w0[2],
        )
        if t < back:
            return drifted
        # Resume: a new minimum-jerk reach from the drifted point, over the rest of the way.
        left = max(1.0 - self.progress(self._clock(back)), 0.2)
        dur = p["reach_s"] * left
        return _lerp3(drifted, goal, min_jerk((t - back) / dur))

    def sample(self, t: float, robot: RobotState) -> Sample:
        p = self._plan
        if p is None:
            raise ConfigError("call reset() before sample()")
        self._see(robot)
        s, d = self.subject, self.distraction
        assert d is not None
        away, back = p["away"], p["back"]
        hand = self._hand(t)
        route_gaze = self._gaze_point(self.progress(min(t, away)))
        gaze: Sequence[float]
        if t < away or t >= back:
            gaze = route_gaze if t < away else p["goal_f"]  # back on the cup
        else:
            # Turn toward the distractor, dwell, turn back.
            into = (t - away) / s.turn_s
            out = (back - t) / s.turn_s
            w = min(1.0, min_jerk(into), min_jerk(out))
            tx, ty, tz = d.position
            u = 1 - w
            gaze = (u * route_gaze[0] + w * tx, u * route_gaze[1] + w * ty,
                    u * route_gaze[2] + w * tz)  # fmt: skip
        self._correct(t, robot)
        closed = self._closes(t)
        return Sample(t, self._head(t, gaze), self._proxy(t, hand), True, closed)

    def reach_done_s(self) -> float:
        """When the hand arrives at the cup, [s]."""
        p = self._plan
        assert p is not None
        reach = float(p["reach_s"])
        if p["away"] >= reach:
            return reach
        left = max(1.0 - self.progress(self._clock(p["back"])), 0.2)
        return float(p["back"] + reach * left)

    def _clock(self, t: float) -> float:
        """The reach's own time at t: while the head is away the hand goes on at
        ``away_pace`` of its pace."""
        p = self._plan
        assert p is not None
        away = p["away"]
        return t if t <= away else away + self.subject.away_pace * (t - away)
