"""The simulated work cell (extra ``[sim]``: mujoco): a UR10 with a gripper in MuJoCo,
tracking the pipeline's command at a confidence-scaled speed.

Importing this room sets ``MUJOCO_GL=egl`` unless it is already set, so that offscreen
rendering works without a display. MuJoCo (and the compiled IK) load when the cell is
first asked for (``from adaptive_autonomy.sim import Cell``): the scene's constants
(``sim.scene``) and the ``aa`` command's start need neither.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

os.environ.setdefault("MUJOCO_GL", "egl")

from .scene import DT, SceneConfig

if TYPE_CHECKING:
    from .cell import Cell, CellConfig, CellState
    from .controller import ControllerConfig, ControlStatus, IKController
    from .render import write_png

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

_LAZY = {
    "Cell": "cell",
    "CellConfig": "cell",
    "CellState": "cell",
    "ControlStatus": "controller",
    "ControllerConfig": "controller",
    "IKController": "controller",
    "write_png": "render",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "adaptive_autonomy.sim needs MuJoCo: pip install 'adaptive-autonomy[sim]'"
        ) from exc
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
