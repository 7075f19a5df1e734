"""The thesis's study in silico: the 2x2 protocol, the runner, statistics and the report."""

from __future__ import annotations

from .config import StudyConfig, load_config
from .protocol import TrialSpec, plan_trials

__all__ = ["StudyConfig", "TrialSpec", "load_config", "plan_trials"]
