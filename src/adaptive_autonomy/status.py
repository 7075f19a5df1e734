"""Status flags attached to every closest-point solution and every estimate."""

from __future__ import annotations

import enum


class Status(enum.IntFlag):
    """What happened to one sample. Flags combine; ``Status.OK`` (0) means nothing odd.

    Geometry flags (the sample was used):
        PARALLEL: the head and proxy lines are parallel (sin^2 of their angle below
            ``parallel_tol``); the closest points are taken at the proxy position.
        BEHIND_HEAD: the closest point on the head line lies behind the head (t < 0).
        BEHIND_PROXY: the closest point on the proxy line lies behind the proxy (u < 0).

    Rejection flags (the sample was not used; the estimate keeps its last valid
    values and alpha = 0):
        INVALID_HEAD: head position not finite, or head quaternion zero or not finite.
        INVALID_PROXY: the same for the proxy.
        BAD_TIME: timestamp not finite, repeated, or going backwards.
    """

    OK = 0
    PARALLEL = 1
    BEHIND_HEAD = 2
    BEHIND_PROXY = 4
    INVALID_HEAD = 8
    INVALID_PROXY = 16
    BAD_TIME = 32

    @classmethod
    def rejected_mask(cls) -> int:
        """The flags that mean the sample was rejected."""
        return int(cls.INVALID_HEAD | cls.INVALID_PROXY | cls.BAD_TIME)

    @property
    def rejected(self) -> bool:
        """True if this status means the sample was not used."""
        return bool(int(self) & _REJECTED)  # (an int: enum arithmetic is slow per sample)


REJECTED = Status.rejected_mask()
_REJECTED = int(REJECTED)
