"""What the autonomy-side nodes compute, apart from any transport: the ROS 1 nodes and
the Zenoh nodes feed these the decoded messages and publish what they return."""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arbitration import SpeedPolicy, blend
from ..autonomy import AutonomyConfig, AutonomyInference, cup_goal
from ..geometry import Pose


def _finite(a: float) -> float:
    return float(a) if math.isfinite(a) else 0.0


class StampPairs:
    """Pairs head and proxy messages of equal stamps, whichever arrives first, and calls
    ``on_pair(head, proxy)`` for each pair: what message_filters' ``TimeSynchronizer``
    does for two topics, at a small part of its cost per message (no sets, no sorting: a
    node's per-message cost is most of what it adds to the latency). Up to ``queue``
    unpaired messages of each side are kept, the oldest dropped first.

    Thread-safe: a node's two subscriptions call back on different threads, and
    ``on_pair`` runs under the same lock as the pairing (as message_filters calls back
    under its own), so the inference too sees one pair at a time.
    """

    def __init__(self, on_pair: Callable[[Any, Any], None], queue: int = 200):
        if queue < 1:
            raise ValueError("queue must be at least 1")
        self.queue = queue
        self._on_pair = on_pair
        self._sides: tuple[OrderedDict[Hashable, Any], OrderedDict[Hashable, Any]] = (
            OrderedDict(),
            OrderedDict(),
        )
        self._lock = threading.Lock()

    def _add(self, side: int, stamp: Hashable, item: Any) -> None:
        with self._lock:
            match = self._sides[1 - side].pop(stamp, None)
            if match is None:
                mine = self._sides[side]
                mine[stamp] = item
                if len(mine) > self.queue:
                    mine.popitem(last=False)
            elif side == 0:
                self._on_pair(item, match)
            else:
                self._on_pair(match, item)

    def head(self, stamp: Hashable, head: Any) -> None:
        """Offer a head: paired at once with a waiting proxy of the same stamp."""
        self._add(0, stamp, head)

    def proxy(self, stamp: Hashable, proxy: Any) -> None:
        """Offer a proxy: paired at once with a waiting head of the same stamp."""
        self._add(1, stamp, proxy)

    def waiting(self) -> tuple[int, int]:
        """(heads, proxies) waiting for their pair."""
        return len(self._sides[0]), len(self._sides[1])


@dataclass
class AutoInferenceLogic:
    """/aa_auto_inference: keeps the latest gripper, cups and user side; on each proxy
    returns the autonomy's target (the most probable cup's grasp point with the proxy's
    orientation: a cup is round) and alpha. A cup that moves farther than
    ``reset_distance`` [m] starts a new episode (a new trial).
    """

    config: AutonomyConfig = field(default_factory=AutonomyConfig)
    reset_distance: float = 0.2

    def __post_init__(self) -> None:
        self.inference = AutonomyInference(self.config)
        self.gripper: Pose | None = None
        self.cups: dict[int, Pose] = {}
        self.user_target: Pose | None = None
        self.user_alpha = 0.0
        self._started: np.ndarray | None = None

    def on_cup(self, index: int, pose: Pose) -> None:
        self.cups[index] = pose

    def on_user_alpha(self, a: float) -> None:
        self.user_alpha = _finite(a)

    def on_proxy(self, t: float, proxy: Pose) -> tuple[Pose, float] | None:
        """The autonomy's (target, alpha) for this proxy sample, or None while the
        gripper or the cups are unknown."""
        if self.gripper is None or not self.cups:
            return None
        cups = [self.cups[k] for k in sorted(self.cups)]
        where = np.array([c.position for c in cups])
        start = self._started
        if (
            start is None
            or start.shape != where.shape
            or np.max(np.linalg.norm(where - start, axis=1)) > self.reset_distance
        ):
            goals = [cup_goal(f"cup{i + 1}", c) for i, c in enumerate(cups)]
            self.inference.reset(goals, proxy.position)
            self._started = where
        nominal = self.user_target
        est = self.inference.update(
            t,
            proxy.position,
            self.gripper.position,
            nominal=None if nominal is None else nominal.position,
            user_alpha=self.user_alpha,
        )
        if est is None:
            return None
        return Pose(est.target.position, proxy.wxyz), est.alpha


@dataclass
class SharedLogic:
    """/aa_shared: the blend of the latest user target with the latest autonomy target
    by the latest autonomy alpha (the user's target alone until the autonomy speaks),
    and the speed policy of the user's alpha alone."""

    policy: SpeedPolicy = field(default_factory=SpeedPolicy)

    def __post_init__(self) -> None:
        self.auto_target: Pose | None = None
        self.auto_alpha = 0.0

    def on_auto_alpha(self, a: float) -> None:
        self.auto_alpha = min(max(_finite(a), 0.0), 1.0)

    def confidence(self, user_alpha: float) -> float:
        """The shared confidence (the speed scale) for a user alpha."""
        return self.policy.speed(_finite(user_alpha))

    def target(self, user_target: Pose) -> Pose:
        """The shared target for a user target."""
        y = self.auto_target
        return user_target if y is None else blend(user_target, y, self.auto_alpha)
