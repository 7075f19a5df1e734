"""The simulated work cell (extra ``[sim]``: mujoco): a UR10 with a gripper in MuJoCo,
tracking the pipeline's command at a confidence-scaled speed.

Importing this room sets ``MUJOCO_GL=egl`` unless it is already set, so that offscreen
rendering works without a display.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

try:
    import mujoco  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "adaptive_autonomy.sim needs MuJoCo: pip install 'adaptive-autonomy[sim]'"
    ) from exc

from .cell import Cell, CellConfig, CellState
from .controller import ControllerConfig, ControlStatus, IKController
from .render import write_png
from .scene import DT, SceneConfig

__all__ = [
    "DT",
    "Cell",
    "CellConfig",
    "CellState",
    "ControlStatus",
    "ControllerConfig",
    "IKController",
    "SceneConfig",
    "write_png",
]
