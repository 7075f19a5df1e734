"""The operator console in the browser (extra ``[console]``: viser).

``aa console`` serves the simulated cell, the pipeline and the controls on
http://127.0.0.1:8080: the browser's camera is the operator's head, a gizmo is the
interaction proxy. See docs/console.md.
"""

from __future__ import annotations

from .app import Console, ConsoleConfig, LatencyRecord

__all__ = ["Console", "ConsoleConfig", "LatencyRecord"]
