"""What one trial is, whoever runs it: the rollout loop on simulated time
(:class:`Session`), the thesis's protocol (conditions, trial plan), the study's
configuration, and the per-trial meter with the schema of trials.csv. The simulated
study (``study/``) and the console's experiment mode both build on it."""

from __future__ import annotations

from typing import Any

from .config import StudyConfig, load_config
from .meter import SAMPLE_COLUMNS, TRIAL_COLUMNS, SampleTrace, TrialMeter, trial_row
from .protocol import COLOURS, CONDITIONS, TrialSpec, plan_trials

__all__ = [
    "COLOURS",
    "CONDITIONS",
    "SAMPLE_COLUMNS",
    "TRIAL_COLUMNS",
    "SampleTrace",
    "Session",
    "SessionConfig",
    "SessionResult",
    "StudyConfig",
    "TrialMeter",
    "TrialSpec",
    "load_config",
    "plan_trials",
    "trial_row",
]


def __getattr__(name: str) -> Any:
    """The session's names load MuJoCo: only on first use."""
    if name in ("Session", "SessionConfig", "SessionResult"):
        from . import session

        return getattr(session, name)
    raise AttributeError(name)
