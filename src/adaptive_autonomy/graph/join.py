"""Joining the parts of one sample that arrive as separate messages, on separate
threads, in any order."""

from __future__ import annotations

import threading
from collections import OrderedDict, deque
from collections.abc import Callable, Hashable, Mapping, Sequence
from typing import Any

from ..errors import ConfigError

_MISSING = object()


class Join:
    """Calls ``on_sample(stamp, parts)`` once every part of a stamp has arrived.

    Stamped parts (PoseStamped) join by equal stamps, whichever comes first, as
    message_filters' ``TimeSynchronizer`` joins them. A part that comes without a stamp
    (a Float64 over ROS 1) names a *companion*: the stamped part that its publisher sends
    with it, one for one. The k-th unstamped message then belongs to the k-th companion,
    which is exact while the middleware loses nothing in between (ROS 1's TCP is
    reliable and ordered per topic).

    At most ``queue`` samples wait, the oldest given up first: a middleware may deliver
    one topic's messages on several threads, out of order, so a sample that completes
    says nothing of older ones. ``on_sample`` runs under the join's lock: a node sees one
    sample at a time, whatever thread delivered its last part.

    Args:
        parts: The part names.
        on_sample: Called with the stamp and a dict of part -> value.
        companions: For parts that may come unstamped: part -> its stamped companion.
        queue: How many incomplete samples (and unpaired unstamped parts) to keep.

    Raises:
        ConfigError: for a companion that is not a part, or a queue under 1.
    """

    def __init__(
        self,
        parts: Sequence[str],
        on_sample: Callable[[Hashable, dict[str, Any]], None],
        companions: Mapping[str, str] | None = None,
        queue: int = 200,
    ):
        self.parts = tuple(parts)
        self.companions = dict(companions or {})
        bad = {k: v for k, v in self.companions.items() if k not in parts or v not in parts}
        if bad or queue < 1:
            raise ConfigError(f"bad join: companions {bad} of parts {list(parts)}, queue {queue}")
        self.queue = queue
        self._on_sample = on_sample
        self._n = len(self.parts)
        self._pending: OrderedDict[Hashable, dict[str, Any]] = OrderedDict()
        self._values: dict[str, deque[Any]] = {p: deque(maxlen=queue) for p in self.companions}
        self._awaiting: dict[str, deque[Hashable]] = {
            p: deque(maxlen=queue) for p in self.companions
        }
        self._followers: dict[str, list[str]] = {}
        for p, companion in self.companions.items():
            self._followers.setdefault(companion, []).append(p)
        self._lock = threading.Lock()
        self.dropped = 0
        self._two: tuple[OrderedDict[Hashable, Any], OrderedDict[Hashable, Any]] | None = None
        if len(self.parts) == 2 and not self.companions:
            self._two = (OrderedDict(), OrderedDict())

    def offer(self, part: str, stamp: Hashable | None, value: Any) -> None:
        """Offer one message's value (``stamp`` None: an unstamped part)."""
        if self._two is not None and stamp is not None:
            self._offer_two(part, stamp, value)
            return
        with self._lock:
            if stamp is None:
                waiting = self._awaiting.get(part)
                if waiting is None:
                    self.dropped += 1  # no stamp and no companion: cannot be joined
                elif waiting:
                    self._put(waiting.popleft(), part, value)
                else:
                    self._values[part].append(value)
                return
            self._put(stamp, part, value)
            for p in self._followers.get(part, ()):
                values = self._values[p]
                if values:
                    self._put(stamp, p, values.popleft())
                else:
                    self._awaiting[p].append(stamp)

    def _offer_two(self, part: str, stamp: Hashable, value: Any) -> None:
        """Two stamped parts (head and proxy), the node's hot path: a waiting message of
        the other part with the same stamp completes the sample (as StampPairs did)."""
        two = self._two
        assert two is not None
        mine, other = two if part == self.parts[0] else (two[1], two[0])
        with self._lock:
            match = other.pop(stamp, _MISSING)
            if match is _MISSING:
                mine[stamp] = value
                if len(mine) > self.queue:
                    mine.popitem(last=False)
                    self.dropped += 1
                return
            parts = {
                part: value,
                (self.parts[1] if part == self.parts[0] else self.parts[0]): match,
            }
            self._on_sample(stamp, parts)

    def _put(self, stamp: Hashable, part: str, value: Any) -> None:
        pending = self._pending
        entry = pending.get(stamp)
        if entry is None:
            entry = pending[stamp] = {}
            if len(pending) > self.queue:
                pending.popitem(last=False)
                self.dropped += 1
        entry[part] = value
        if len(entry) < self._n:
            return
        del pending[stamp]
        self._on_sample(stamp, entry)

    def clear(self) -> None:
        """Forget everything waiting (a new episode)."""
        with self._lock:
            self._pending.clear()
            for side in self._two or ():
                side.clear()
            for d in (*self._values.values(), *self._awaiting.values()):
                d.clear()

    def waiting(self) -> int:
        """Samples waiting for a part."""
        return len(self._pending) + sum(len(side) for side in self._two or ())
