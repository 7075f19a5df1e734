"""adaptive-autonomy: shared-autonomy teleoperation of robot arms.

Head-hand coordination inference (where the operator's head and hand point), the
confidence alpha, the rubber target, and one :class:`Pipeline` that every driver calls.
"""

from __future__ import annotations

# First: a stale build of the compiled modules is set aside before any is imported.
from . import native as _native  # noqa: F401
from .batch import BatchEstimate, infer_batch
from .config import InferenceConfig
from .errors import (
    AdaptiveAutonomyError,
    ConfigError,
    DataFormatError,
    InputShapeError,
    InvalidPoseError,
)
from .geometry import ClosestPoints, Pose, closest_points
from .inference import HeadHandInference, UserEstimate
from .pipeline import Command, Mode, Pipeline, RobotState, Sample
from .status import Status

__version__ = "0.1.0"

__all__ = [
    "AdaptiveAutonomyError",
    "BatchEstimate",
    "ClosestPoints",
    "Command",
    "ConfigError",
    "DataFormatError",
    "HeadHandInference",
    "InferenceConfig",
    "InputShapeError",
    "InvalidPoseError",
    "Mode",
    "Pipeline",
    "Pose",
    "RobotState",
    "Sample",
    "Status",
    "UserEstimate",
    "__version__",
    "closest_points",
    "infer_batch",
]
