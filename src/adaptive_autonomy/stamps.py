"""The timestamp rules of a stream: which stamps a sample may carry (docs/method.md,
"Timestamps").

A sample is accepted when its stamp is finite and later than the newest accepted one,
by at most ``max_jump_s``. Otherwise it is dropped:

- a repeated or earlier stamp (a duplicate, a reordered sample);
- a stamp more than ``max_jump_s`` past the newest accepted one (a glitch, or a peer
  that sends far-future stamps). Dropping it keeps one such stamp from latching every
  later sample as "going backwards", as it would if it were accepted.

A source that restarts its clock, or resumes after a pause longer than ``max_jump_s``,
is followed again: once ``resync_samples`` stamps in a row have each jumped more than
``max_jump_s`` from the newest accepted stamp (forward or backward) while increasing
among themselves by at most ``max_jump_s`` each, the last of them is accepted as the
stream's new time base (a *resync*). A single glitch, or a short burst, never moves the
time base; a reordered sample is late by less than ``max_jump_s`` and is simply dropped.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

#: What :meth:`StampGate.accept` says of a stamp.
DROP, ACCEPT, RESYNC = 0, 1, 2


class StampGate:
    """The timestamp rules for one stream.

    Args:
        max_jump_s: The largest step past the newest accepted stamp that is accepted,
            [s]; ``inf``: no bound.
        resync_samples: Jumped stamps in a row that make a new time base (>= 1).
    """

    __slots__ = ("_run", "_run_last", "last", "max_jump_s", "resync_samples", "resyncs")

    def __init__(self, max_jump_s: float = math.inf, resync_samples: int = 3):
        self.max_jump_s = float(max_jump_s)
        self.resync_samples = int(resync_samples)
        self.reset()

    def reset(self) -> None:
        """Forget the stream."""
        self.last = -math.inf
        self.resyncs = 0
        self._run = 0
        self._run_last = math.nan

    def accept(self, t: float) -> int:
        """DROP, ACCEPT or RESYNC (accepted as a new time base) for a stamp [s]; a
        non-finite stamp is dropped."""
        if not (t - t == 0.0):
            return DROP
        last = self.last
        step = t - last
        jump = self.max_jump_s
        if 0.0 < step <= jump or last == -math.inf:
            self.last = t
            self._run = 0
            return ACCEPT
        if step > 0.0 or -step > jump:  # too far ahead, or far behind: a new clock?
            run_last = self._run_last
            if self._run and 0.0 < t - run_last <= jump:
                self._run += 1
            else:
                self._run = 1
            self._run_last = t
            if self._run >= self.resync_samples:
                self.last = t
                self._run = 0
                self.resyncs += 1
                return RESYNC
        return DROP


def stamp_mask(
    ts: npt.NDArray[np.float64], max_jump_s: float = math.inf, resync_samples: int = 3
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.intp]]:
    """The rules of :class:`StampGate` over a whole stream: (which stamps are accepted,
    the indices of the resyncs). Vectorised while no stamp jumps, as in a recording
    without faults; else one pass of the gate."""
    ts = np.asarray(ts, dtype=np.float64)
    n = ts.shape[0]
    finite = np.isfinite(ts)
    prev = np.empty(n)
    if n:
        prev[0] = -np.inf
        np.maximum.accumulate(np.where(finite, ts, -np.inf)[:-1], out=prev[1:])
    good = finite & (ts > prev)
    step = ts - prev
    far_back = finite & (prev - ts > max_jump_s)
    if not ((good & (step > max_jump_s) & np.isfinite(prev)).any() or far_back.any()):
        return good, np.zeros(0, dtype=np.intp)
    gate = StampGate(max_jump_s, resync_samples)
    verdict = np.fromiter((gate.accept(t) for t in ts.tolist()), dtype=np.int8, count=n)
    return verdict != DROP, np.flatnonzero(verdict == RESYNC)
