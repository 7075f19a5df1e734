"""Every built-in operator kind with a head tracker's white jitter on its head, for
``population_check.py --white-jitter DEG``: a camera's head-pose estimate rather than a
headset's (the kinds' own head noise is smooth, a moving mean over 0.12 s, which
``gaze_lead_adapt`` does not read as jitter; many operator models written elsewhere add
noise to each sample alone). Each wrapped kind runs the built-in one as it is, its own
parameters at their defaults, and turns its head by white noise of ``JITTER["deg"]`` a
sample on its yaw and pitch, drawn from a generator seeded per trial and sample time.
Local worker processes are forked, so they see the module's setting."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import register_kind
from adaptive_autonomy.operators.kinds import KINDS
from adaptive_autonomy.operators.models import DistractedOperator, FocusedOperator
from adaptive_autonomy.pipeline import Sample
from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply
from adaptive_autonomy.trials.config import DEFAULT_OPERATORS

#: The jitter every wrapped kind's head gets, [deg a sample].
JITTER = {"deg": 0.0}


class _White:
    """A built-in kind (``kind``) whose head samples jitter."""

    kind = "standard"

    def __init__(self, subject: Any, distraction: Any = None, **params: float):
        if self.kind != "standard":
            self.inner = KINDS[self.kind](subject=subject, distraction=distraction, **params)
        elif distraction is not None:
            self.inner = DistractedOperator(subject=subject, distraction=distraction)
        else:
            self.inner = FocusedOperator(subject=subject)
        self._seed = 0

    def reset(self, robot: Any, rng: np.random.Generator) -> None:
        self.inner.reset(robot, rng)
        self._seed = int(rng.integers(2**62))

    def sample(self, t: float, robot: Any) -> Sample:
        s = self.inner.sample(t, robot)
        sd = math.radians(JITTER["deg"])
        rng = np.random.default_rng((self._seed, round(float(t) * 1e6)))
        yaw = quat_from_axis_angle((0.0, 0.0, 1.0), sd * rng.normal())
        pitch = quat_from_axis_angle((0.0, 1.0, 0.0), sd * rng.normal())
        head = Pose(s.head.position, quat_multiply(quat_multiply(yaw, s.head.wxyz), pitch))
        return Sample(s.t, head, s.proxy, s.tracking, s.gripper_closed)

    def distraction_interval(self) -> tuple[float, float] | None:
        return self.inner.distraction_interval()


def register(deg: float) -> tuple[str, ...]:
    """Set the jitter and register ``<kind>_white`` for each kind of the default study;
    their names, in its order."""
    JITTER["deg"] = float(deg)
    names = []
    for kind in DEFAULT_OPERATORS:
        cls = type(f"White_{kind}", (_White,), {"kind": kind, "__module__": __name__})
        globals()[cls.__name__] = cls  # (pickled by name, to the workers)
        register_kind(f"{kind}_white", cls, replace=True)
        names.append(f"{kind}_white")
    return tuple(names)
