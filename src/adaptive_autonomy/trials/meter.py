"""Measuring a trial, and the schema of trials.csv and samples.csv, in one place: the
simulated study (``study/runner.py``) and the console's experiment mode feed the same
:class:`TrialMeter`, per sample and per tick, and write the same rows."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from ..arbitration import friendliness, helpfulness
from ..pipeline import Command, RobotState
from .protocol import TrialSpec

FloatArray = npt.NDArray[np.float64]

#: The columns of trials.csv that only mode-S trials fill (the autonomy side).
SHARED_COLUMNS = (
    "mean_auto_alpha",
    "mean_helpfulness",
    "mean_friendliness",
    "prediction_accuracy",
    "prediction_settle_s",
    "prediction_accuracy_memory",
    "prediction_accuracy_amnesic",
)
#: The columns of trials.csv, one row per trial. The console's experiment mode writes the
#: same schema for real people (with the Likert answers filled in).
TRIAL_COLUMNS = (
    "variant",
    "operator",
    "operator_kind",
    "subject",
    "trial",
    "condition",
    "distractor",
    "mode",
    "seed",
    "success",
    "completion_time_s",
    "mean_alpha",
    "false_alarm_share",
    "distracted_path_m",
    "distracted_peak_speed_mps",
    "floor_path_m",
    "bell_s",
    "distraction_start_s",
    "distraction_end_s",
    "bell_to_alpha_drop_s",
    "distractor_colour",
    "q1_ease",
    "q2_quality",
    "colour_answer",
    *SHARED_COLUMNS,
)
#: The columns of samples.csv: per delivered sample, for the ROC analysis of alpha.
SAMPLE_COLUMNS = ("variant", "subject", "trial", "condition", "t", "alpha", "distance",
                  "sigma_n", "distracted")  # fmt: skip


@dataclass(frozen=True)
class SampleTrace:
    """Per delivered sample of a trial; every field has shape (N,). NaN where not
    computed (the autonomy's fields outside mode S).

    Attributes:
        t: The sample's time, [s].
        alpha: The user's confidence.
        distance: The line distance d, [m].
        sigma_n: The nominal variance, [m].
        distracted: 1 while the operator looked away, else 0.
        auto_alpha: The autonomy's alpha (mode S).
        helpfulness: The autonomy's helpfulness toward the true goal (the first cup).
        friendliness: Cosine between the user's and the final command.
        predicted_goal: Index of the most probable cup.
        predicted_goal_memory: The memory-based predictor's pick (when compared).
        predicted_goal_amnesic: The amnesic predictor's pick (when compared).
    """

    t: FloatArray
    alpha: FloatArray
    distance: FloatArray
    sigma_n: FloatArray
    distracted: FloatArray
    auto_alpha: FloatArray
    helpfulness: FloatArray
    friendliness: FloatArray
    predicted_goal: FloatArray
    predicted_goal_memory: FloatArray
    predicted_goal_amnesic: FloatArray

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def table(self) -> FloatArray:
        """t, alpha, distance, sigma_n, distracted as columns, shape (N, 5)."""
        return np.column_stack([self.t, self.alpha, self.distance, self.sigma_n, self.distracted])


_N = len(fields(SampleTrace))
_NO_SHARED = (math.nan,) * 6


def shared_sample_metrics(command: Command, robot: RobotState | None) -> tuple[float, ...]:
    """auto_alpha, helpfulness, friendliness, the predicted goal, and the goals the two
    compared predictors pick, of a mode-S command (the true goal is the first cup); NaN
    where not computed."""
    step = command.shared
    if step is None or step.auto is None or robot is None or not robot.cups:
        return _NO_SHARED
    grip = robot.gripper.position
    auto = step.auto
    help_ = helpfulness(auto.alpha, auto.target.position, grip, robot.cups[0].position)
    friend = friendliness(command.user.rubber.position, command.target.position, grip)
    c = step.compared
    return (
        auto.alpha, help_, friend, float(auto.goal),
        float(c.get("memory", math.nan)), float(c.get("amnesic", math.nan)),
    )  # fmt: skip


class TrialMeter:
    """Measures one trial as it runs. Call :meth:`on_sample` after each pipeline step
    and :meth:`on_tick` after each control tick, each with whether the operator is
    looking away then; :meth:`row` gives the trial's trials.csv fields.

    Args:
        alpha_threshold: alpha below this after the bell counts as detected.
        bell_s: When the bell rings, [s] (None: no distractor).
    """

    def __init__(self, alpha_threshold: float = 0.5, bell_s: float | None = None):
        self.alpha_threshold = alpha_threshold
        self.bell_s = bell_s
        self._rows: list[tuple[float, ...]] = []
        self._alpha_sum = 0.0
        self._low = 0
        self._path = 0.0
        self._peak = 0.0
        self._inside = 0
        self._prev: list[float] | None = None
        self._prev_t = 0.0
        self.alpha_drop_s: float | None = None

    def on_sample(
        self, t: float, command: Command, robot: RobotState | None, distracted: bool
    ) -> None:
        """One pipeline step at time ``t`` [s]. A step whose sample the pipeline dropped
        (a duplicate or late stamp: ``command.dropped``) is not measured: the command
        before it stands, so its rejected estimate's alpha of 0 is no alarm, and counting
        it would read a link's duplicates as false alarms."""
        if command.dropped:
            return
        t = float(t)  # (an operator of one's own may stamp with numpy's floats)
        u = command.user
        self._rows.append(
            (t, u.alpha, u.distance, u.sigma_n, float(distracted),
             *shared_sample_metrics(command, robot))
        )  # fmt: skip
        self._alpha_sum += u.alpha
        self._low += u.alpha < self.alpha_threshold
        bell = self.bell_s
        if (
            bell is not None
            and self.alpha_drop_s is None
            and t >= bell
            and u.alpha < self.alpha_threshold
        ):
            self.alpha_drop_s = t - bell

    def on_tick(self, t: float, tcp: Any, distracted: bool) -> None:
        """One control tick ending at time ``t`` [s] with the gripper at ``tcp`` [m]:
        the path and peak speed while distracted count the steps into distracted ticks."""
        here = tcp.tolist() if isinstance(tcp, np.ndarray) else [float(v) for v in tcp]
        if distracted and self._prev is not None:
            step = math.dist(here, self._prev)
            self._path += step
            self._peak = max(self._peak, step / (t - self._prev_t))
        self._inside += int(distracted)
        self._prev, self._prev_t = here, t

    def attach(self, rollout: Any, distracted: Callable[[float], bool]) -> None:
        """Listen to a :class:`~.rollout.Rollout`'s samples and ticks, with
        ``distracted(t)`` saying whether the operator looks away at time t [s]."""
        rollout.sample_listeners.append(lambda s, c, r: self.on_sample(s.t, c, r, distracted(s.t)))
        rollout.tick_listeners.append(lambda t, tcp: self.on_tick(t, tcp, distracted(t)))

    @property
    def samples(self) -> int:
        """Samples measured."""
        return len(self._rows)

    @property
    def mean_alpha(self) -> float:
        """The mean user alpha over the samples (0 before any)."""
        return self._alpha_sum / len(self._rows) if self._rows else 0.0

    @property
    def low_alpha_share(self) -> float:
        """The share of the samples with alpha below the threshold (0 before any)."""
        return self._low / len(self._rows) if self._rows else 0.0

    def trace(self) -> SampleTrace:
        """Every sample's figures."""
        arr = np.array(self._rows, dtype=np.float64).reshape(-1, _N)
        return SampleTrace(*(arr[:, i].copy() for i in range(_N)))

    def distracted_motion(self) -> tuple[float, float]:
        """(path [m], peak speed [m/s]) of the gripper while distracted (0 with fewer
        than two distracted ticks)."""
        if self._inside < 2:
            return 0.0, 0.0
        return self._path, self._peak

    def row(self, spec: TrialSpec, **identity: Any) -> dict[str, Any]:
        """The trial's trials.csv fields that the meter knows (mean alpha, the false
        alarms of a trial without the distractor, distracted motion, bell to alpha drop,
        the autonomy's figures), over ``identity`` (variant,
        operator, subject, ...; see :func:`trial_row`)."""
        row = dict(identity)
        row["mean_alpha"] = self.mean_alpha
        given: Any = spec  # (a recording's spec: its distraction has blank fields)
        distraction = given.distraction
        if distraction is None:  # the operator never looks away: every low alpha is false
            row["false_alarm_share"] = self.low_alpha_share
        else:
            path, peak = self.distracted_motion()
            row.update(
                distracted_path_m=path,
                distracted_peak_speed_mps=peak,
                bell_s=distraction.bell_s,
                distractor_colour=distraction.colour,
                bell_to_alpha_drop_s="" if self.alpha_drop_s is None else self.alpha_drop_s,
            )
        if spec.mode == "S":
            row.update(shared_metrics(self.trace()))
        return row


def trial_row(
    spec: TrialSpec,
    variant: str,
    operator: str,
    subject: Any,
    success: bool,
    time_s: float,
    time_limit_s: float,
    meter: TrialMeter,
) -> dict[str, Any]:
    """A trials.csv row: the fields every trial has (a failed trial counts as the time
    limit), then what the meter measured; the rest empty."""
    row: dict[str, Any] = {c: "" for c in TRIAL_COLUMNS}
    row.update(
        variant=variant,
        operator=operator,
        subject=subject,
        trial=spec.trial,
        operator_kind=spec.kind,
        condition=spec.condition,
        distractor=int(spec.distractor),
        mode=spec.mode,
        seed=spec.seed,
        success=int(success),
        completion_time_s=round(time_s if success else time_limit_s, 6),
    )
    row.update(meter.row(spec))
    return row


def sample_rows(trace: SampleTrace, **head: Any) -> list[dict[str, Any]]:
    """The trial's rows of samples.csv: ``head`` (variant, subject, trial, condition) and
    each sample's figures."""
    return [
        {**head, "t": t, "alpha": a, "distance": d, "sigma_n": s, "distracted": int(x)}
        for t, a, d, s, x in trace.table().tolist()
    ]


def cell_text(v: Any) -> str:
    """A value as a CSV cell: floats exactly (``repr``), NaN and inf as empty."""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def shared_metrics(trace: SampleTrace) -> dict[str, float | str]:
    """Per-trial means of a mode-S trace: autonomy alpha, helpfulness, friendliness; the
    fraction of samples whose most probable goal is the true one (the first cup), and
    the time from which the prediction stays on it ("" if it never settles)."""
    goal = trace.predicted_goal
    ok = np.isfinite(goal)
    if not ok.any():
        return {}
    right = goal[ok] == 0
    t = trace.t[ok]
    wrong = np.flatnonzero(~right)
    if wrong.size == 0:
        settle: float | str = float(t[0] - trace.t[0])
    elif wrong[-1] + 1 < right.size:
        settle = float(t[wrong[-1] + 1] - trace.t[0])
    else:
        settle = ""
    out: dict[str, float | str] = {
        "mean_auto_alpha": float(np.nanmean(trace.auto_alpha)),
        "mean_helpfulness": float(np.nanmean(trace.helpfulness)),
        "mean_friendliness": float(np.nanmean(trace.friendliness)),
        "prediction_accuracy": float(right.mean()),
        "prediction_settle_s": settle,
    }
    for name in ("memory", "amnesic"):
        g = getattr(trace, f"predicted_goal_{name}")
        if np.isfinite(g).any():
            out[f"prediction_accuracy_{name}"] = float(np.mean(g[np.isfinite(g)] == 0))
    return out
