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
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .errors import ConfigError
from .geometry import Pose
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
    rescaled to fill ``1 - cap`` (none reaches 0)."""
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


@dataclass
class AmnesicPredictor:
    """From the current position only: a softmax of ``-|x - g| / amnesic_scale``."""

    config: AutonomyConfig = field(default_factory=AutonomyConfig)

    def reset(self, goals: list[Goal], start: FloatArray) -> None:
        self._g = np.array([g.position for g in goals], dtype=np.float64).reshape(-1, 3)

    def move_goals(self, goals: list[Goal]) -> None:
        self._g = np.array([g.position for g in goals], dtype=np.float64).reshape(-1, 3)

    def update(self, position: FloatArray) -> FloatArray:
        d = np.linalg.norm(self._g - position, axis=1)
        return _normalise_clipped(-d / self.config.amnesic_scale, self.config.max_probability)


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
        self._g = np.array([g.position for g in goals], dtype=np.float64).reshape(-1, 3)
        n = len(self._g)
        self._logb = np.full(n, -math.log(n)) if n else np.zeros(0)  # uniform prior P(g)
        self._x = np.asarray(start, dtype=np.float64).copy()
        self._v = cost_to_go(np.linalg.norm(self._g - self._x, axis=1), self.config)

    def move_goals(self, goals: list[Goal]) -> None:
        """The goals moved (a cup pushed): their costs-to-go from here start anew, so that
        the move itself is no evidence for or against a goal."""
        self._g = np.array([g.position for g in goals], dtype=np.float64).reshape(-1, 3)
        self._v = cost_to_go(np.linalg.norm(self._g - self._x, axis=1), self.config)

    def update(self, position: FloatArray) -> FloatArray:
        cfg = self.config
        x = np.asarray(position, dtype=np.float64)
        v = cost_to_go(np.linalg.norm(self._g - x, axis=1), cfg)
        step = float(np.linalg.norm(x - self._x))  # c(x, x'): the same for every goal
        self._logb = self._logb - cfg.rationality * (step + v - self._v)
        p = _normalise_clipped(self._logb, cfg.max_probability)
        self._logb = np.log(p)
        self._x, self._v = x.copy(), v
        return p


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
        x = np.asarray(operator, dtype=np.float64)
        grip = np.asarray(gripper, dtype=np.float64)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(grip))):
            return None
        cfg = self.config
        p = self.predictor.update(x)
        nom = None if nominal is None else np.asarray(nominal, dtype=np.float64)
        ua = float(user_alpha) if math.isfinite(user_alpha) else 0.0
        if nom is not None and not np.all(np.isfinite(nom)):
            nom = None
        if cfg.fuse_head_hand and nom is not None and ua > 0.0 and len(p) > 1:
            g = np.array([goal.position for goal in self.goals])
            d2 = np.sum((g - nom) ** 2, axis=1)
            logl = -ua * d2 / (2.0 * cfg.fusion_sigma**2)
            p = _normalise_clipped(np.log(p) + logl, cfg.max_probability)
        k = int(np.argmax(p))
        goal = self.goals[k]
        n = len(p)
        concentration = 1.0 if n == 1 else float((p[k] - 1.0 / n) / (cfg.max_probability - 1.0 / n))
        concentration = min(max(concentration, 0.0), 1.0)
        ref = nom if nom is not None else x
        d_in = float(np.linalg.norm(ref - goal.position))
        near = math.exp(-0.5 * (d_in / cfg.intent_distance) ** 2)
        conf_in = concentration * near
        d_au = float(np.linalg.norm(grip - goal.position))
        conf_au = 1.0 - math.exp(-0.5 * (d_au / cfg.autonomy_distance) ** 2)
        est = AutonomyEstimate(
            t=float(t),
            probabilities=p,
            goal=k,
            target=goal.grasp,
            conf_in=conf_in,
            conf_au=conf_au,
            alpha=conf_in * conf_au,
        )
        self.last = est
        return est
