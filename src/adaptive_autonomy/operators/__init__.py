"""Simulated operators and the model of the operator link (latency)."""

from __future__ import annotations

from .latency import LatencyModel

__all__ = ["LatencyModel"]
