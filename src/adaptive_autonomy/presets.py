"""Presets: named whole behaviours. Every driver (the simulator, the console, the nodes,
the study) takes the same name and gets the same numbers: the inference's options and
the arbitration's speed rules together.

- ``thesis``: the thesis's method exactly (the erf product with 1 m scales, a 0.5 s
  window) and its speed rule for mode I (speed = alpha); mode S gated by the default
  speed policy (0.3 to 0.8).
- ``recommended``: the gaze on the hand's work with attack and release, the trusted
  target, and speed rules that give full speed to a confident operator (no lag behind
  the proxy in I) and stop at once when the operator looks away (I and S alike).
  docs/method.md, "Presets", gives each value and why.
"""

from __future__ import annotations

from dataclasses import dataclass

from .arbitration import SpeedPolicy
from .config import PRESETS, InferenceConfig
from .errors import ConfigError

#: The preset that drivers use unless told otherwise.
DEFAULT_PRESET = "recommended"


@dataclass(frozen=True)
class Preset:
    """A named behaviour.

    Attributes:
        name: Its name.
        inference: The head-hand inference's options.
        inference_speed: Mode I's speed rule: None (speed = alpha, the thesis) or a
            speed policy of alpha.
        shared_speed: Mode S's speed policy of the user's alpha.
    """

    name: str
    inference: InferenceConfig
    inference_speed: SpeedPolicy | None
    shared_speed: SpeedPolicy


_SPEEDS: dict[str, tuple[SpeedPolicy | None, SpeedPolicy]] = {
    "thesis": (None, SpeedPolicy()),
    "recommended": (SpeedPolicy(0.2, 0.6), SpeedPolicy(0.2, 0.6)),
}


def preset(name: str) -> Preset:
    """The preset of that name.

    Raises:
        ConfigError: for an unknown name, listing the presets.
    """
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {list(PRESETS)}")
    i_speed, s_speed = _SPEEDS[name]
    return Preset(name, InferenceConfig.preset(name), i_speed, s_speed)


def preset_names() -> tuple[str, ...]:
    """The presets' names."""
    return tuple(PRESETS)


def default_inference() -> InferenceConfig:
    """The default preset's inference (a dataclass field's default factory)."""
    return preset(DEFAULT_PRESET).inference


def default_shared_speed() -> SpeedPolicy:
    """The default preset's speed policy of mode S."""
    return preset(DEFAULT_PRESET).shared_speed


def default_inference_speed() -> SpeedPolicy | None:
    """The default preset's speed rule of mode I."""
    return preset(DEFAULT_PRESET).inference_speed
