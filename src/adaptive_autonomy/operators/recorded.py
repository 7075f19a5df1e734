"""A recorded operator: the head and proxy poses of a recording, played into the simulated
cell as they were recorded, whatever the arm does (open loop).

What it answers: what the arm would have done, in each mode, with this operator's
motion, look away included. A recording made of a person or of an operator model written
elsewhere is measured the way the study measures its own operators: the gripper's path
while the operator looks away (the ``distracted`` label), against teleoperation's and
against the floor of an oracle that stops the arm the instant the look away begins
(``aa sim --trace``, docs/sim.md). Open loop: the person in the recording saw the arm of
the recording, not this one, so a mode that moves the arm otherwise does not get the
corrections the person would then have made. The path while the operator looks away is
the figure that means the same either way (the operator is not watching); completion
times are of the recorded hand, which may not have waited for a slower arm.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import DataFormatError
from ..geometry import Pose
from ..pipeline import RobotState, Sample

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Recording:
    """An operator's recorded samples, time from the first one.

    Attributes:
        t: Shape (N,), not decreasing, ``t[0] == 0``, [s].
        head_pos, head_wxyz, proxy_pos, proxy_wxyz: Shapes (N, 3), (N, 4), (N, 3),
            (N, 4); quaternions (w, x, y, z). Bad poses (NaN, zeros) are kept: the
            pipeline rejects them and the arm holds, as it would live.
        away: Shape (N,): True while the operator looked away (a label of the
            recording), or None when it has none.
        cup: The goal cup's position as the recording knows it (a bag's first
            ``Cup1Pose``), or None.
        source: Where it came from (for messages).
    """

    t: FloatArray
    head_pos: FloatArray
    head_wxyz: FloatArray
    proxy_pos: FloatArray
    proxy_wxyz: FloatArray
    away: npt.NDArray[np.bool_] | None = None
    cup: FloatArray | None = None
    source: str = "recording"

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if n < 2:
            raise DataFormatError(f"{self.source}: a recording needs 2 samples or more, got {n}")
        for name, arr, width in (("head position", self.head_pos, 3),
                                 ("head orientation", self.head_wxyz, 4),
                                 ("proxy position", self.proxy_pos, 3),
                                 ("proxy orientation", self.proxy_wxyz, 4)):  # fmt: skip
            if arr.shape != (n, width):
                raise DataFormatError(
                    f"{self.source}: {name} has shape {arr.shape}, not {(n, width)}"
                )
        if self.away is not None and self.away.shape != (n,):
            raise DataFormatError(
                f"{self.source}: the label has {self.away.shape[0]} rows and the samples {n}"
            )

    @property
    def duration(self) -> float:
        """From the first sample to the last, [s]."""
        return float(self.t[-1])

    def interval(self) -> tuple[float, float] | None:
        """The first look away of the label, ``[start, end)`` [s]: from its first labelled
        sample to the first sample after it that is not (the end of the recording if
        none); None without a label or a labelled sample."""
        if self.away is None or not self.away.any():
            return None
        first = int(np.argmax(self.away))
        back = np.flatnonzero(~self.away[first:])
        end = float(self.t[first + back[0]]) if back.size else math.inf
        return float(self.t[first]), end

    def looks_away(self) -> int:
        """How many separate looks away the label has."""
        if self.away is None:
            return 0
        a = self.away.astype(np.int8)
        return int(np.count_nonzero(np.diff(a, prepend=0) == 1))


def from_arrays(
    t: FloatArray,
    head_pos: FloatArray,
    head_wxyz: FloatArray,
    proxy_pos: FloatArray,
    proxy_wxyz: FloatArray,
    away: npt.NDArray[np.bool_] | None = None,
    cup: FloatArray | None = None,
    source: str = "recording",
) -> Recording:
    """A :class:`Recording` from samples in the order they were recorded: rows without a
    finite time are left out (with their labels); the times must then not go back. A
    time may repeat (a recorder whose clock is coarser than its rate, or stamps rounded to
    10 ms at 120 Hz): sample and hold then plays the last row of each repeated time
    (:func:`repeated_times` counts them, for a warning).

    Raises:
        DataFormatError: for times that go back (naming the row), or fewer than two
            samples with a time.
    """
    t = np.asarray(t, dtype=np.float64)
    keep = np.isfinite(t)
    rows = np.flatnonzero(keep)
    t = t[keep]
    steps = np.diff(t)
    if steps.size and not np.all(steps >= 0.0):
        k = int(np.argmax(steps < 0.0)) + 1
        raise DataFormatError(
            f"{source}: sample {int(rows[k]) + 1} (t = {float(t[k])!r} s) does not come after "
            f"the one before it (t = {float(t[k - 1])!r} s): a recording plays in the order of "
            "its times"
        )
    if t.size < 2 or t[-1] == t[0]:
        raise DataFormatError(
            f"{source}: a recording needs 2 samples or more with a finite t, at 2 times or more"
        )
    return Recording(
        t - t[0],
        np.asarray(head_pos, dtype=np.float64)[keep],
        np.asarray(head_wxyz, dtype=np.float64)[keep],
        np.asarray(proxy_pos, dtype=np.float64)[keep],
        np.asarray(proxy_wxyz, dtype=np.float64)[keep],
        None if away is None else np.asarray(away, dtype=bool)[keep],
        cup,
        source,
    )


def repeated_times(recording: Recording) -> int:
    """How many samples have the same time as the one before them: only the last of each
    repeated time is played."""
    return int(np.count_nonzero(np.diff(recording.t) == 0.0))


def invalid_poses(recording: Recording) -> tuple[int, int]:
    """How many samples' head and proxy poses the pipeline rejects (as
    :meth:`~adaptive_autonomy.geometry.Pose.is_valid`: a position or quaternion not
    finite, or a zero quaternion): the arm holds while it gets them."""

    def bad(pos: FloatArray, wxyz: FloatArray) -> int:
        ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(wxyz), axis=1)
        ok &= np.any(wxyz != 0.0, axis=1)
        return int(np.count_nonzero(~ok))

    r = recording
    return bad(r.head_pos, r.head_wxyz), bad(r.proxy_pos, r.proxy_wxyz)


class RecordedOperator:
    """Plays a :class:`Recording` as an operator (the ``Operator`` protocol): at time t
    the latest recorded sample at or before t (sample and hold: no pose is made up
    between samples), its tracking button held throughout, its gripper button never
    pressed (a recording's buttons are not on the thesis's topics; the cell's success is
    the gripper at the cup). Before the first sample the first, after the last the last:
    the hand rests where the recording ends. The look away is the label's first."""

    def __init__(self, recording: Recording):
        self.recording = recording
        self._t = recording.t.tolist()
        r = recording
        self._heads = [Pose(p, q) for p, q in zip(r.head_pos, r.head_wxyz, strict=True)]
        self._proxies = [Pose(p, q) for p, q in zip(r.proxy_pos, r.proxy_wxyz, strict=True)]
        self._interval = r.interval()

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        """Nothing to draw: the recording is what it is."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        i = max(bisect.bisect_right(self._t, t + 1e-9) - 1, 0)
        return Sample(t, self._heads[i], self._proxies[i], tracking=True, gripper_closed=False)

    def distraction_interval(self) -> tuple[float, float] | None:
        return self._interval


def cup_from(recording: Recording) -> tuple[float, float]:
    """Where the goal cup stands, (x, y) [m], when none is given: the recording's own
    (a bag's), else where the proxy is at its last valid sample (a reach ends at its
    cup).

    Raises:
        DataFormatError: when no proxy position is finite.
    """
    if recording.cup is not None and np.all(np.isfinite(recording.cup)):
        return float(recording.cup[0]), float(recording.cup[1])
    ok = np.flatnonzero(np.all(np.isfinite(recording.proxy_pos), axis=1))
    if ok.size == 0:
        raise DataFormatError(f"{recording.source}: no finite proxy position to place the cup at")
    x, y, _ = recording.proxy_pos[ok[-1]].tolist()
    return float(x), float(y)
