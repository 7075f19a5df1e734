"""Joining a sample's parts: by stamp whichever comes first, unstamped parts by their
companion, from several threads."""

from __future__ import annotations

import threading

import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.graph.join import Join


def _collect(parts, companions=None, queue=200):
    got: list[tuple] = []
    join = Join(parts, lambda st, p: got.append((st, dict(p))), companions, queue)
    return join, got


def test_parts_join_by_equal_stamps_whichever_comes_first():
    join, got = _collect(("head", "proxy"), queue=3)
    join.offer("head", 1, "h1")
    assert got == []
    join.offer("proxy", 1, "p1")
    join.offer("proxy", 2, "p2")
    join.offer("head", 2, "h2")
    assert got == [(1, {"head": "h1", "proxy": "p1"}), (2, {"head": "h2", "proxy": "p2"})]
    assert join.waiting() == 0
    join.offer("head", 3, "h3")
    join.offer("proxy", 4, "p4")  # other stamps never join
    assert join.waiting() == 2 and len(got) == 2
    join.offer("head", 4, "h4")  # 4 completes; 3 still waits (its proxy may be late)
    assert got[-1] == (4, {"head": "h4", "proxy": "p4"})
    join.offer("proxy", 3, "p3")
    assert got[-1] == (3, {"head": "h3", "proxy": "p3"}) and join.waiting() == 0
    for k in range(5, 10):  # at most `queue` samples wait, the oldest given up first
        join.offer("head", k, k)
    assert join.waiting() == 3 and join.dropped == 2


def test_an_unstamped_part_belongs_to_its_companion_one_for_one():
    join, got = _collect(("target", "alpha", "proxy"), {"alpha": "target"})
    join.offer("alpha", None, 0.1)  # before its companion: waits for it
    join.offer("proxy", 1.0, "p1")
    join.offer("proxy", 2.0, "p2")
    join.offer("target", 1.0, "t1")
    assert got == [(1.0, {"alpha": 0.1, "proxy": "p1", "target": "t1"})]
    join.offer("target", 2.0, "t2")  # its alpha after it
    join.offer("alpha", None, 0.2)
    assert got[-1] == (2.0, {"alpha": 0.2, "proxy": "p2", "target": "t2"})
    join.clear()
    join.offer("alpha", None, 9.0)  # an unstamped part without a companion rule: dropped
    join2, got2 = _collect(("a", "b"))
    join2.offer("a", None, 1.0)
    assert join2.dropped == 1 and got2 == []


def test_a_bad_join_is_a_clear_error():
    with pytest.raises(ConfigError, match="companions"):
        Join(("a", "b"), lambda st, p: None, {"c": "a"})
    with pytest.raises(ConfigError):
        Join(("a",), lambda st, p: None, queue=0)


def test_parts_from_three_threads_join_every_sample_once():
    join, got = _collect(("a", "b", "c"), {"c": "b"}, queue=10_000)
    n = 3000

    def feed(part, stamped):
        for k in range(n):
            join.offer(part, k if stamped else None, (part, k))

    threads = [
        threading.Thread(target=feed, args=("a", True)),
        threading.Thread(target=feed, args=("b", True)),
        threading.Thread(target=feed, args=("c", False)),
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    # Each thread offers in order, so samples complete in order: none is given up.
    assert [st for st, _ in got] == list(range(n)) and join.dropped == 0 and not join.waiting()
    assert all(p["a"][1] == p["b"][1] == p["c"][1] == st for st, p in got)
