"""The modes of the pipeline: how the robot's target and speed are chosen."""

from __future__ import annotations

import enum

from .errors import ConfigError


class Mode(str, enum.Enum):
    """How the robot's target and speed are chosen (the thesis's conditions D and I)."""

    TELEOPERATION = "D"
    """The robot follows the interaction proxy at full speed."""
    INFERENCE = "I"
    """The robot follows the rubber target at speed alpha."""
    SHARED = "S"
    """User and autonomy blended by the arbitration (needs an autonomy source)."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)

    @classmethod
    def parse(cls, value: str | Mode) -> Mode:
        """Accept "D", "I", "S" or the names, any case.

        Raises:
            ConfigError: for anything else, listing the valid modes.
        """
        if isinstance(value, Mode):
            return value
        text = str(value).strip().upper()
        for mode in cls:
            if text in (mode.value, mode.name):
                return mode
        valid = ", ".join(f"{m.value} ({m.name.lower()})" for m in cls)
        raise ConfigError(f"unknown mode {value!r}; valid modes: {valid}")
