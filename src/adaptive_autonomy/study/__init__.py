"""The thesis's study in silico: the runner (trials in worker processes), statistics,
the analysis and the report. The protocol, its configuration and the per-trial meter
are the ``trials`` room's, shared with the console's experiment mode."""

from __future__ import annotations

from ..trials.config import StudyConfig, load_config
from ..trials.protocol import TrialSpec, plan_trials

__all__ = ["StudyConfig", "TrialSpec", "load_config", "plan_trials"]
