"""The operator console in the browser (extra ``[console]``: viser).

``aa console`` serves the simulated cell, the pipeline and the controls on
http://127.0.0.1:8080: the browser's camera is the operator's head, a gizmo is the
interaction proxy. See docs/console.md.

Importing it sets ``MUJOCO_GL=egl`` unless it is already set, as
:mod:`adaptive_autonomy.sim` does, before anything here loads MuJoCo: MuJoCo reads it once,
when first imported, and without a display only EGL renders.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from .app import Console
from .config import ConsoleConfig, LatencyRecord

__all__ = ["Console", "ConsoleConfig", "LatencyRecord"]
