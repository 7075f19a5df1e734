"""The autonomy side: which known goal the operator is going for, and how far the robot
can be trusted to take them there (the thesis's /aa_auto_inference).

Two goal predictors behind one interface (:class:`GoalPredictor`), each returning a
probability per goal, and :class:`AutonomyInference`, which turns a prediction into the
autonomy's target (the grasp pose of the most probable goal) and its confidence
``alpha = conf_in * conf_au``. docs/method.md ("The autonomy side") states every equation
and where it comes from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .errors import ConfigError
from .geometry import Pose, floats3
from .quaternion import look_rotation

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Goal:
    """A known object the operator may be reaching for.

    Attributes:
        name: A label ("cup1").
        grasp: The gripper pose that grasps it (its position is the grasp point).
        any_approach: The object is round: any approach grasps it, so the autonomy keeps
            the operator's orientation and only chooses where to go (``grasp``'s
            orientation is then a suggestion, unused by the blend).
    """

    name: str
    grasp: Pose
    any_approach: bool = False

    @property
    def position(self) -> FloatArray:
        """The grasp point, shape (3,), [m]."""
        return self.grasp.position


def cup_goal(name: str, cup: Pose, base: npt.ArrayLike = (0.0, 0.0, 0.0)) -> Goal:
    """A cup's goal: its grasp point. A cup is round, so any approach grasps it
    (``any_approach``): the blend keeps the operator's orientation. (Blending toward a
    fixed approach, horizontal from the base, swung the gripper into the cup in the
    simulator and knocked it off the table in 2 of 6 scripted reaches.) The suggested
    orientation is horizontal, away from the base."""
    p = np.asarray(cup.position, dtype=np.float64)
    away = p - np.asarray(base, dtype=np.float64)
    away[2] = 0.0
    if not np.all(np.isfinite(away)) or float(np.hypot(away[0], away[1])) < 1e-9:
        away = np.array([1.0, 0.0, 0.0])
    return Goal(name, Pose(p.copy(), look_rotation(away)), any_approach=True)


@dataclass(frozen=True)
class AutonomyConfig:
    """Options of the autonomy side (docs/method.md, "The autonomy side").

    Attributes:
        predictor: "memory" (maximum-entropy, from the path so far) or "amnesic" (from
            the current position only).
        rationality: beta, how rational the operator is assumed to be, [1/m]: the
            memory-based posterior weighs the progress made toward each goal by it.
        cost: The cost-to-go V_g: "linear" (straight-line distance) or "huber"
            (quadratic near the goal, linear far: Javdani et al.'s public code).
        huber_delta: Where "huber" turns from quadratic to linear, [m].
        amnesic_scale: The amnesic predictor's softness: probabilities are a softmax of
            ``-distance / amnesic_scale``, [m].
        max_probability: No goal's probability exceeds this (the public code clips the
            top goal at 0.99), so the posterior can still change its mind.
        fuse_head_hand: Multiply in the head-hand inferred target as evidence: a
            Gaussian likelihood of it around each goal, weighted by the user's alpha.
        fusion_sigma: The standard deviation of that likelihood, [m].
        intent_distance: conf_in's scale: how near the nominal (inferred) target must
            be to the goal for full intent confidence, [m].
        autonomy_distance: conf_au's scale: how near the gripper must come to the goal
            before the autonomy hands over, [m].
    """

    predictor: str = "memory"
    rationality: float = 10.0
    cost: str = "linear"
    huber_delta: float = 0.1
    amnesic_scale: float = 0.1
    max_probability: float = 0.99
    fuse_head_hand: bool = True
    fusion_sigma: float = 0.15
    intent_distance: float = 0.25
    autonomy_distance: float = 0.08

    def __post_init__(self) -> None:
        if self.predictor not in ("memory", "amnesic"):
            raise ConfigError(f"predictor must be 'memory' or 'amnesic', got {self.predictor!r}")
        if self.cost not in ("linear", "huber"):
            raise ConfigError(f"cost must be 'linear' or 'huber', got {self.cost!r}")
        for name in (
            "rationality",
            "huber_delta",
            "amnesic_scale",
            "fusion_sigma",
            "intent_distance",
            "autonomy_distance",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {v!r}")
        if not (0.5 < self.max_probability < 1.0):
            raise ConfigError(f"max_probability must be in (0.5, 1), got {self.max_probability}")


def cost_to_go(distance: FloatArray, config: AutonomyConfig) -> FloatArray:
    """V_g for distances to the goals [m] (linear, or Huber: ``d^2 / (2 delta)`` within
    delta, ``d - delta / 2`` beyond)."""
    d = np.asarray(distance, dtype=np.float64)
    if config.cost == "linear":
        return d
    delta = config.huber_delta
    return np.where(d <= delta, d * d / (2 * delta), d - delta / 2)


def _normalise_clipped(logp: FloatArray, cap: float) -> FloatArray:
    """Probabilities from log-probabilities, the top one clipped at ``cap`` and the rest
    rescaled to fill ``1 - cap`` (none reaches 0). The array form: the predictors run
    :func:`_normalise_clipped_floats`, which is tested to give its numbers exactly."""
    p = np.exp(logp - logp.max())
    p /= p.sum()
    n = p.size
    if n == 1:
        return np.ones(1)
    floor = (1.0 - cap) / (n - 1) * 1e-3  # bounded away from 0
    p = np.maximum(p, floor)
    p /= p.sum()
    top = int(np.argmax(p))
    if p[top] > cap:
        rest = 1.0 - p[top]
        p = p * ((1.0 - cap) / rest)
        p[top] = cap
    return p


def _normalise_clipped_floats(logp: list[float], cap: float) -> list[float]:
    """:func:`_normalise_clipped` for a few goals in plain floats (per sample, numpy's
    call overhead outweighs its arithmetic): the same operations in the same order, so
    the same numbers bit for bit (tested)."""
    n = len(logp)
    if n == 1:
        return [1.0]
    top = max(logp)
    p = [math.exp(v - top) for v in logp]
    p = _divided(p)
    floor = (1.0 - cap) / (n - 1) * 1e-3  # bounded away from 0
    p = _divided([v if v > floor else floor for v in p])
    k = _argmax(p)
    if p[k] > cap:
        scale = (1.0 - cap) / (1.0 - p[k])
        p = [v * scale for v in p]
        p[k] = cap
    return p


def _divided(p: list[float]) -> list[float]:
    """``p / p.sum()``, summed left to right as numpy sums a few values (not by
    ``sum()``, which compensates from Python 3.12 on)."""
    total = 0.0
    for v in p:
        total += v
    return [v / total for v in p]


def _argmax(p: list[float]) -> int:
    """The index of the largest value, the first of equals (``np.argmax``)."""
    k, best = 0, p[0]
    for i in range(1, len(p)):
        if p[i] > best:
            k, best = i, p[i]
    return k


def _distances(goals: list[tuple[float, float, float]], x: Sequence[float]) -> list[float]:
    """``np.linalg.norm(goals - x, axis=1)``, in the same order of operations."""
    px, py, pz = x
    out = []
    for gx, gy, gz in goals:
        dx, dy, dz = gx - px, gy - py, gz - pz
        out.append(math.sqrt(dx * dx + dy * dy + dz * dz))
    return out


def _costs(distance: list[float], config: AutonomyConfig) -> list[float]:
    """:func:`cost_to_go` in plain floats."""
    if config.cost == "linear":
        return distance
    delta = config.huber_delta
    return [d * d / (2 * delta) if d <= delta else d - delta / 2 for d in distance]


class GoalPredictor(Protocol):
    """Predicts which goal the operator is going for, sample by sample."""

    def reset(self, goals: list[Goal], start: FloatArray) -> None:
        """Start an episode: the goals and the operator's start position [m]."""
        ...

    def move_goals(self, goals: list[Goal]) -> None:
        """The same goals, at new positions."""
        ...

    def update(self, position: FloatArray) -> FloatArray:
        """The operator's new position [m] -> the probability of each goal, shape (n,)."""
        ...

    def update_floats(self, position: Sequence[float]) -> list[float]:
        """:meth:`update` in plain floats: three floats in, one probability a goal out."""
        ...


@dataclass
class AmnesicPredictor:
    """From the current position only: a softmax of ``-|x - g| / amnesic_scale``."""

    config: AutonomyConfig = field(default_factory=AutonomyConfig)

    def reset(self, goals: list[Goal], start: FloatArray) -> None:
        self.move_goals(goals)

    def move_goals(self, goals: list[Goal]) -> None:
        self._g = [floats3(g.position) for g in goals]

    def update(self, position: FloatArray) -> FloatArray:
        return np.array(self.update_floats(floats3(position)))

    def update_floats(self, position: Sequence[float]) -> list[float]:
        scale = self.config.amnesic_scale
        logits = [-d / scale for d in _distances(self._g, position)]
        return _normalise_clipped_floats(logits, self.config.max_probability)


@dataclass
class MemoryPredictor:
    """From the path so far, in the maximum-entropy form of Dragan and Srinivasa:
    ``P(g | S->U) ∝ P(g) exp(-C(S->U) - V_g(U)) / exp(-V_g(S))``, costs scaled by the
    rationality beta. Updated per sample as Javdani et al.'s public code does:
    ``log b_g += -beta * (c(x, x') + V_g(x') - V_g(x))``, then normalised with the top
    goal clipped (which is what makes the running update differ from the closed form
    once a goal has been certain)."""

    config: AutonomyConfig = field(default_factory=AutonomyConfig)

    def reset(self, goals: list[Goal], start: FloatArray) -> None:
        self._g = [floats3(g.position) for g in goals]
        n = len(self._g)
        self._logb = [-math.log(n)] * n  # uniform prior P(g)
        self._x = floats3(start)
        self._v = _costs(_distances(self._g, self._x), self.config)

    def move_goals(self, goals: list[Goal]) -> None:
        """The goals moved (a cup pushed): their costs-to-go from here start anew, so that
        the move itself is no evidence for or against a goal."""
        self._g = [floats3(g.position) for g in goals]
        self._v = _costs(_distances(self._g, self._x), self.config)

    def update(self, position: FloatArray) -> FloatArray:
        return np.array(self.update_floats(floats3(position)))

    def update_floats(self, position: Sequence[float]) -> list[float]:
        cfg = self.config
        x = floats3(position)
        v = _costs(_distances(self._g, x), cfg)
        (ax, ay, az), (bx, by, bz) = x, self._x
        dx, dy, dz = ax - bx, ay - by, az - bz
        step = math.sqrt(dx * dx + dy * dy + dz * dz)  # c(x, x'): the same for every goal
        beta = cfg.rationality
        logb = [
            b - beta * (step + vi - v0) for b, vi, v0 in zip(self._logb, v, self._v, strict=True)
        ]
        p = _normalise_clipped_floats(logb, cfg.max_probability)
        self._logb = [math.log(pi) for pi in p]
        self._x, self._v = x, v
        return p


def _floats3(v: npt.ArrayLike) -> tuple[float, float, float] | None:
    """Three finite floats of a position, or None (not finite, or not three)."""
    arr = v.tolist() if isinstance(v, np.ndarray) else v
    try:
        a, b, c = arr  # type: ignore[misc, str-unpack]
        x, y, z = float(a), float(b), float(c)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return None
    return x, y, z


def make_predictor(config: AutonomyConfig) -> GoalPredictor:
    """The predictor the configuration names."""
    if config.predictor == "amnesic":
        return AmnesicPredictor(config)
    return MemoryPredictor(config)


@dataclass(frozen=True)
class AutonomyEstimate:
    """What the autonomy side says about one sample (/aa_auto_inference).

    Attributes:
        t: The sample's time, [s].
        probabilities: One per goal, in the goals' order; they sum to 1.
        goal: Index of the most probable goal (-1 without goals).
        target: The autonomy's target: the grasp pose of that goal.
        conf_in: Intent confidence in [0, 1].
        conf_au: Autonomy confidence in [0, 1].
        alpha: ``conf_in * conf_au``: the autonomy's share in the blend.
    """

    t: float
    probabilities: FloatArray
    goal: int
    target: Pose
    conf_in: float
    conf_au: float
    alpha: float


class AutonomyInference:
    """Goal prediction and the autonomy's confidence, sample by sample.

    Args:
        config: Options.
    """

    def __init__(self, config: AutonomyConfig | None = None):
        self.config = config if config is not None else AutonomyConfig()
        self.predictor = make_predictor(self.config)
        self.goals: list[Goal] = []
        self.last: AutonomyEstimate | None = None

    def reset(self, goals: list[Goal], start: npt.ArrayLike) -> None:
        """Start an episode with these goals, the operator starting at ``start`` [m]."""
        self.goals = list(goals)
        self.predictor.reset(self.goals, np.asarray(start, dtype=np.float64))
        self.last = None

    def move_goals(self, goals: list[Goal]) -> None:
        """The episode's goals, where they are now (the same goals, in the same order)."""
        self.goals = list(goals)
        self.predictor.move_goals(self.goals)

    def update(
        self,
        t: float,
        operator: npt.ArrayLike,
        gripper: npt.ArrayLike,
        nominal: npt.ArrayLike | None = None,
        user_alpha: float = 0.0,
    ) -> AutonomyEstimate | None:
        """One sample. None without goals, or when ``operator`` or ``gripper`` is not
        finite (the estimate is then left as it was).

        Args:
            t: Time, [s].
            operator: The operator's position (the interaction proxy), [m].
            gripper: The gripper's position, [m].
            nominal: The head-hand inferred target (the nominal target), [m], or None.
            user_alpha: The head-hand confidence in [0, 1]: the weight of ``nominal``.
        """
        if not self.goals:
            return None
        # In plain floats: a few goals a sample, where numpy's call overhead outweighs its
        # arithmetic (the same operations in the same order: the same numbers).
        x = _floats3(operator)
        grip = _floats3(gripper)
        if x is None or grip is None:
            return None
        cfg = self.config
        p = self.predictor.update_floats(x)
        nom = None if nominal is None else _floats3(nominal)
        ua = float(user_alpha) if math.isfinite(user_alpha) else 0.0
        if cfg.fuse_head_hand and nom is not None and ua > 0.0 and len(p) > 1:
            nx, ny, nz = nom
            spread = 2.0 * cfg.fusion_sigma**2
            logp = []
            for pi, goal in zip(p, self.goals, strict=True):
                gx, gy, gz = goal.position.tolist()
                dx, dy, dz = gx - nx, gy - ny, gz - nz
                d2 = dx * dx + dy * dy + dz * dz
                logp.append(math.log(pi) + -ua * d2 / spread)
            p = _normalise_clipped_floats(logp, cfg.max_probability)
        k = _argmax(p)
        goal = self.goals[k]
        n = len(p)
        concentration = 1.0 if n == 1 else float((p[k] - 1.0 / n) / (cfg.max_probability - 1.0 / n))
        concentration = min(max(concentration, 0.0), 1.0)
        gx, gy, gz = goal.position.tolist()
        rx, ry, rz = nom if nom is not None else x
        dx, dy, dz = rx - gx, ry - gy, rz - gz
        d_in = math.sqrt(dx * dx + dy * dy + dz * dz)
        near = math.exp(-0.5 * (d_in / cfg.intent_distance) ** 2)
        conf_in = concentration * near
        dx, dy, dz = grip[0] - gx, grip[1] - gy, grip[2] - gz
        d_au = math.sqrt(dx * dx + dy * dy + dz * dz)
        conf_au = 1.0 - math.exp(-0.5 * (d_au / cfg.autonomy_distance) ** 2)
        est = AutonomyEstimate(
            t=float(t),
            probabilities=np.array(p),
            goal=k,
            target=goal.grasp,
            conf_in=conf_in,
            conf_au=conf_au,
            alpha=conf_in * conf_au,
        )
        self.last = est
        return est
