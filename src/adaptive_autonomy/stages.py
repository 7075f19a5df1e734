"""The pipeline's three stages as objects: the user inference, the autonomy and the
arbitration. :class:`~adaptive_autonomy.pipeline.Pipeline` composes them in-process, and
each node of the thesis's graph hosts exactly one of them (``transport/nodes.py``), so a
rule (which target is nominal, which orientation, when an episode starts, when the arm
holds) exists once.

Each stage takes only what its node receives on the wire: poses as seven floats or
:class:`~adaptive_autonomy.geometry.Pose`, alphas as floats, the robot state. That is what
makes the graph give the in-process numbers (tests/integration/test_chain_*.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy.typing as npt

from .arbitration import SpeedPolicy, blend
from .autonomy import AutonomyConfig, AutonomyEstimate, AutonomyInference, Goal, cup_goal
from .config import InferenceConfig
from .geometry import Pose
from .inference import HeadHandInference, UserEstimate
from .modes import Mode
from .quaternion import unit_quaternion

PoseValues = Sequence[float]
"""A pose as seven floats ``(px, py, pz, w, x, y, z)``."""


class UserStage:
    """The user inference (/aa_user_inference): head and proxy in, the user estimate
    (alpha, the inferred and the rubber target) out.

    Args:
        config: Options of the head-hand inference.
    """

    def __init__(self, config: InferenceConfig | None = None):
        self.inference = HeadHandInference(config)

    @property
    def config(self) -> InferenceConfig:
        """The inference's options."""
        return self.inference.config

    @property
    def last(self) -> UserEstimate:
        """The latest valid estimate."""
        return self.inference.last

    def reset(self) -> None:
        """Forget every sample (a new episode)."""
        self.inference.reset()

    def step(
        self,
        t: Any,
        head: PoseValues,
        proxy: PoseValues,
        gripper: Sequence[float] | None = None,
    ) -> UserEstimate:
        """The estimate for one head/proxy pair stamped ``t`` [s], with the gripper's
        latest position (x, y, z) [m] if known (``gaze_gripper``); bad input is
        rejected with a status and alpha 0, never raised (so ``t`` is ``Any``, as in
        :meth:`~.inference.HeadHandInference.update`)."""
        return self.inference.update_values(t, head, proxy, gripper)

    def step_poses(
        self, t: Any, head: Pose, proxy: Pose, gripper: Sequence[float] | None = None
    ) -> UserEstimate:
        """:meth:`step` for poses."""
        return self.inference.update(t, head, proxy, gripper)


def goals_of(cups: Sequence[Pose]) -> list[Goal]:
    """The autonomy's goals of a scene: one per valid cup, named cup1, cup2, ..."""
    return [cup_goal(f"cup{i + 1}", c) for i, c in enumerate(cups) if c.is_valid()]


class AutonomyStage:
    """The autonomy side (/aa_auto_inference): goal prediction from the proxy's motion,
    fused with the user's inferred target, and the autonomy's confidence.

    Rules, in this one place:
    - An episode starts at the first step after :meth:`reset` whose robot state has
      cups: those are its goals, the proxy's position its start. Until then there is no
      estimate. The goals then follow their cups (a cup the arm pushed is still the
      goal, where it now is).
    - The nominal target is the user's *inferred* (window-mean) target, weighted by the
      user's alpha; with alpha 0 (a rejected sample, or no confidence) there is none.
    - A goal that may be approached from any side (a cup is round) is reached with the
      proxy's orientation; otherwise with the goal's grasp orientation.

    Args:
        config: The autonomy's options.
        compare: Also run both predictors (memory-based and amnesic) on the same inputs,
            beside the one that drives, and keep their picks in :attr:`compared`.
    """

    def __init__(self, config: AutonomyConfig | None = None, compare: bool = False):
        self.config = config if config is not None else AutonomyConfig()
        self.inference = AutonomyInference(self.config)
        #: The predictors compared, in the order :attr:`compared` lists them; None
        #: stands for the one that drives (its pick is the estimate's, not computed twice).
        self.others: dict[str, AutonomyInference | None] = (
            {
                n: None
                if n == self.config.predictor
                else AutonomyInference(replace(self.config, predictor=n))
                for n in ("memory", "amnesic")
            }
            if compare
            else {}
        )
        self.compared: dict[str, int] = {}
        self._started = False

    def reset(self) -> None:
        """Start a new episode at the next step."""
        self._started = False
        self.compared = {}

    @property
    def goals(self) -> list[Goal]:
        """The episode's goals (empty before it starts)."""
        return self.inference.goals if self._started else []

    def _follow(self, cups: Sequence[Pose]) -> None:
        """Goals follow their cups (a cup the arm pushed is still the goal)."""
        now = self.inference.goals
        valid = [c for c in cups if c.is_valid()]
        if len(valid) != len(now):
            return  # another scene: the episode's goals stand until a reset
        if all(c.position.tolist() == g.position.tolist() for c, g in zip(valid, now, strict=True)):
            return  # (the common case, without building the goals anew)
        goals = goals_of(cups)
        for inf in self._inferences():
            inf.move_goals(goals)

    def _inferences(self) -> list[AutonomyInference]:
        """The one that drives and the others compared."""
        return [self.inference, *(i for i in self.others.values() if i is not None)]

    def step(
        self,
        t: float,
        proxy: PoseValues,
        inferred: npt.ArrayLike,
        user_alpha: float,
        gripper: npt.ArrayLike | None,
        cups: Sequence[Pose] = (),
    ) -> AutonomyEstimate | None:
        """The autonomy's estimate for one sample, or None (no goals yet, or a non-finite
        input).

        Args:
            t: The sample's stamp, [s].
            proxy: The interaction proxy, seven floats.
            inferred: The user's inferred target, [m].
            user_alpha: The user's confidence.
            gripper: The gripper's position [m], or None while unknown.
            cups: The scene's cups (the goals, taken when an episode starts).
        """
        if not self._started:
            if gripper is None or not cups:
                return None
            goals = goals_of(cups)
            for inf in self._inferences():
                inf.reset(goals, proxy[:3])
            self._started = True
        elif cups:
            self._follow(cups)
        if gripper is None:
            return None
        ua = float(user_alpha) if math.isfinite(user_alpha) else 0.0
        nominal = inferred if ua > 0.0 else None
        args = (t, proxy[:3], gripper)
        picks: dict[str, int | None] = {}
        for name, other_inf in self.others.items():
            other = None
            if other_inf is not None:
                other = other_inf.update(*args, nominal=nominal, user_alpha=ua)
            picks[name] = None if other is None else other.goal
        est = self.inference.update(*args, nominal=nominal, user_alpha=ua)
        for name, pick in picks.items():
            if name == self.config.predictor:
                pick = None if est is None else est.goal
            if pick is not None:
                self.compared[name] = pick
        if est is None:
            return None
        if self.inference.goals[est.goal].any_approach:
            q = unit_quaternion(*proxy[3:7])
            if q is not None:  # (dataclasses.replace, without its cost)
                est = AutonomyEstimate(
                    est.t, est.probabilities, est.goal, Pose(est.target.position, q),
                    est.conf_in, est.conf_au, est.alpha,
                )  # fmt: skip
        return est


@dataclass(frozen=True)
class Decision:
    """What the arbitration decides for one sample.

    Attributes:
        target: The gripper's target.
        speed: Speed scale in [0, 1]; 0 holds.
        hold_reason: Why the arm holds, or None.
        blend_alpha: The autonomy's share in the blend (mode S), else 0.
    """

    target: Pose
    speed: float
    hold_reason: str | None
    blend_alpha: float = 0.0


def clean_pose(pose: Pose | None) -> Pose | None:
    """The pose with a unit quaternion, or None if it is not valid."""
    if pose is None:
        return None
    x, y, z = pose.position.tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return None
    q = unit_quaternion(*pose.wxyz.tolist())
    return None if q is None else Pose._of((x, y, z), q)


class ArbitrationStage:
    """The arbitration (/aa_shared): the robot's target and speed from the mode, the
    proxy, the user's estimate and the autonomy's.

    Rules, in this one place:
    - D: the proxy, at full speed. I: the rubber target, at speed alpha (or the
      ``inference_policy`` of alpha). S: the blend
      ``(1 - a) rubber + a autonomy`` by the autonomy's alpha a, at the speed the
      :class:`~adaptive_autonomy.arbitration.SpeedPolicy` gives the *user's* alpha.
    - The arm holds (speed 0, the last target it was given) when tracking is off, the
      target is invalid, or the speed is 0. Before any target, it holds where the
      gripper is.

    Args:
        policy: The speed policy of mode S.
        inference_policy: Mode I's speed rule: None, speed = alpha (the thesis); or a
            speed policy of alpha (the recommended preset: full speed for a confident
            operator, so that the arm does not trail the proxy).
    """

    def __init__(
        self, policy: SpeedPolicy | None = None, inference_policy: SpeedPolicy | None = None
    ):
        self.policy = policy if policy is not None else SpeedPolicy()
        self.inference_policy = inference_policy
        self._last: Pose | None = None

    def reset(self) -> None:
        """Forget the last target (a new episode)."""
        self._last = None

    def step(
        self,
        mode: Mode,
        proxy: Pose,
        rubber: Pose,
        user_alpha: float,
        auto_target: Pose | None = None,
        auto_alpha: float = 0.0,
        gripper: Pose | None = None,
        tracking: bool = True,
    ) -> Decision:
        """The decision for one sample (the arguments as :class:`Decision` explains)."""
        ua = float(user_alpha) if math.isfinite(user_alpha) else 0.0
        a = 0.0
        reason: str | None = None
        if mode is Mode.TELEOPERATION:
            target, speed = clean_pose(proxy), 1.0
            if target is None:
                reason = "invalid proxy pose"
        elif mode is Mode.INFERENCE:
            target = clean_pose(rubber)
            speed = ua if self.inference_policy is None else self.inference_policy.speed(ua)
        else:
            speed = self.policy.speed(ua)
            x = rubber
            if auto_target is not None and math.isfinite(auto_alpha):
                a = min(max(float(auto_alpha), 0.0), 1.0)
                x = blend(rubber, auto_target, a)
            target = clean_pose(x)
        speed = min(max(speed, 0.0), 1.0)
        if target is None:
            reason = reason or "invalid target"
        if not tracking:
            reason = "tracking off"
        elif reason is None and speed == 0.0:
            reason = "no confidence"
        if reason is not None or target is None:
            return Decision(self._hold(gripper), 0.0, reason, a)
        self._last = target
        return Decision(target, speed, None, a)

    def _hold(self, gripper: Pose | None) -> Pose:
        if self._last is not None:
            return self._last
        held = clean_pose(gripper)
        return held if held is not None else Pose.identity()


__all__ = [
    "ArbitrationStage",
    "AutonomyEstimate",
    "AutonomyStage",
    "Decision",
    "UserStage",
    "clean_pose",
    "goals_of",
]
