"""The options of the graph's nodes, defined once (ROS private parameters and the Zenoh
CLI's flags are read into it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from ..arbitration import SpeedPolicy
from ..autonomy import AutonomyConfig
from ..config import InferenceConfig
from ..errors import ConfigError
from ..modes import Mode
from ..presets import (
    DEFAULT_PRESET,
    default_inference,
    default_inference_speed,
    default_shared_speed,
    preset,
)
from ..transport import topics
from ..watchdog import MAX_AGE_S, STOP_S, WatchdogConfig

SYNCS = ("auto", "exact", "latest")

#: sync "auto" (and "exact", which only says so): how many messages of each of head and
#: proxy may come without one pair of equal stamps before the node takes the rig to stamp
#: them apart (0.11 s at a headset's 90 Hz). A rig of equal stamps pairs within its first
#: few messages even when the middleware reorders them (tests/graph/test_nodes.py holds
#: each back by up to three places), so ten is conclusive, and a rig that stamps apart
#: loses only its first ten before it is answered.
UNPAIRED_LIMIT = 10
#: How many samples in a row dropped for their stamps make the node say that the rig's
#: stamps do not increase (an unset header.stamp stays 0): a second at 90 Hz.
BAD_STAMP_STREAK = 90


@dataclass(frozen=True)
class NodeOptions:
    """The options of every node (each takes the ones it uses).

    Attributes:
        inference: aa_user_inference: the head-hand inference.
        autonomy: aa_auto_inference: the autonomy's options.
        policy: aa_shared: the speed policy of mode S.
        inference_policy: aa_shared: mode I's speed rule (None: speed = alpha).
        mode: aa_shared: the mode until a /aa_shared/mode message sets another.
        sync: aa_user_inference: pair head and proxy by equal stamps ("exact"), each
            proxy with the latest head ("latest", for a rig that stamps them apart), or
            ("auto", the default) by equal stamps until ``UNPAIRED_LIMIT`` messages of
            each have come without one pair, then as "latest", with a warning ("exact"
            warns and goes on waiting for equal stamps).
        cups: sim_ros_interface: cups in the scene (1-3).
        seed: sim_ros_interface and vr_rig: the first episode's seed (each new episode
            takes the next).
        state_rate_hz: sim_ros_interface: rate of the gripper and cup poses, [Hz].
        sample_rate_hz: vr_rig: the operator's sample rate, [Hz].
        input_timeout_s: sim_ros_interface: the input watchdog's age limit for
            /aa_shared's commands, on the node's own clock, [s].
        stop_s: sim_ros_interface: the controlled stop past it, full speed to 0, [s].
    """

    inference: InferenceConfig = field(default_factory=default_inference)
    autonomy: AutonomyConfig = field(default_factory=AutonomyConfig)
    policy: SpeedPolicy = field(default_factory=default_shared_speed)
    inference_policy: SpeedPolicy | None = field(default_factory=default_inference_speed)
    mode: Mode = Mode.INFERENCE
    sync: str = "auto"
    cups: int = 1
    seed: int = 0
    state_rate_hz: float = 50.0
    sample_rate_hz: float = 90.0
    input_timeout_s: float = MAX_AGE_S
    stop_s: float = STOP_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode.parse(self.mode))
        self.watchdog  # noqa: B018  (checks the two values)
        if self.sync not in SYNCS:
            raise ConfigError(f"sync must be one of {list(SYNCS)}, got {self.sync!r}")
        if not (isinstance(self.cups, int) and 1 <= self.cups <= len(topics.CUPS)):
            raise ConfigError(f"cups must be 1 to {len(topics.CUPS)}, got {self.cups!r}")
        for name in ("state_rate_hz", "sample_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= 500):
                raise ConfigError(f"{name} must be in (0, 500] Hz, got {v!r}")

    @property
    def watchdog(self) -> WatchdogConfig:
        """sim_ros_interface's input watchdog."""
        return WatchdogConfig(self.input_timeout_s, self.stop_s)

    @classmethod
    def from_params(cls, values: dict[str, Any]) -> NodeOptions:
        """Build from flat parameters (ROS private parameters, CLI flags): ``preset`` (the
        base: "recommended" unless named), the fields of :class:`InferenceConfig` and
        :class:`AutonomyConfig` by name over it, ``low`` and ``high`` of mode S's speed
        policy, and this class's own fields.

        Raises:
            ConfigError: for an unknown name (listing the valid ones) or a bad value.
        """
        groups = {
            "inference": {f.name for f in fields(InferenceConfig)},
            "autonomy": {f.name for f in fields(AutonomyConfig)},
            "policy": {"low", "high"},
        }
        own = {f.name for f in fields(cls)} - set(groups) - {"inference_policy"}
        values = dict(values)
        base = preset(str(values.pop("preset", DEFAULT_PRESET)))
        valid = own.union(*groups.values(), {"preset"})
        unknown = sorted(set(values) - valid)
        if unknown:
            raise ConfigError(f"unknown node parameters {unknown}; valid: {sorted(valid)}")
        kw: dict[str, Any] = {k: v for k, v in values.items() if k in own}
        pick = {g: {k: v for k, v in values.items() if k in names} for g, names in groups.items()}
        try:
            kw["inference"] = InferenceConfig.from_dict(
                {**base.inference.to_dict(), **pick["inference"]}
            )
            kw["autonomy"] = AutonomyConfig(**pick["autonomy"])
            speed = {k: float(v) for k, v in pick["policy"].items()}
            kw["policy"] = replace(base.shared_speed, **speed)
            kw["inference_policy"] = base.inference_speed
        except TypeError as exc:
            raise ConfigError(str(exc)) from None
        return cls(**kw)
