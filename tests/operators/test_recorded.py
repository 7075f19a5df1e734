"""The recorded operator without the cell: what it plays when, its look away, and the
recordings it refuses (read by ``study.recorded.read_recording``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError, DataFormatError
from adaptive_autonomy.operators.recorded import (
    RecordedOperator,
    cup_from,
    from_arrays,
    invalid_poses,
    repeated_times,
)
from adaptive_autonomy.samples_io import SAMPLE_COLUMNS


def _arrays(n: int = 5, t0: float = 3.0) -> dict:
    t = t0 + np.arange(n) * 0.1
    head = np.column_stack([np.zeros(n), np.zeros(n), 1.6 + np.arange(n)])
    proxy = np.column_stack([0.5 + np.arange(n), np.full(n, 0.1), np.full(n, 0.2)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return dict(t=t, head_pos=head, head_wxyz=q, proxy_pos=proxy, proxy_wxyz=q.copy())


def test_it_plays_the_latest_sample_at_or_before_t_from_zero() -> None:
    rec = from_arrays(**_arrays())
    assert rec.t[0] == 0.0 and rec.duration == pytest.approx(0.4)
    op = RecordedOperator(rec)
    op.reset(None, np.random.default_rng(0))  # type: ignore[arg-type]
    for t, row in ((0.0, 0), (0.05, 0), (0.1, 1), (0.1999, 1), (0.35, 3), (0.4, 4), (9.0, 4),
                   (-1.0, 0)):  # fmt: skip
        s = op.sample(t, None)  # type: ignore[arg-type]
        assert s.t == t and s.tracking and not s.gripper_closed
        assert s.head.position[2] == 1.6 + row and s.proxy.position[0] == 0.5 + row, t
    assert op.distraction_interval() is None


def test_the_look_away_is_the_labels_first() -> None:
    a = _arrays(8)
    away = np.array([0, 0, 1, 1, 0, 1, 1, 1], bool)
    rec = from_arrays(**a, away=away)
    assert rec.interval() == (pytest.approx(0.2), pytest.approx(0.4))
    assert rec.looks_away() == 2
    assert RecordedOperator(rec).distraction_interval() == rec.interval()
    ends = from_arrays(**a, away=np.array([0, 0, 0, 0, 0, 1, 1, 1], bool))
    assert ends.interval() == (pytest.approx(0.5), math.inf)  # away to the end
    assert from_arrays(**a, away=np.zeros(8, bool)).interval() is None


def test_rows_without_a_time_are_left_out_with_their_labels() -> None:
    a = _arrays(5)
    a["t"][1] = math.nan
    rec = from_arrays(**a, away=np.array([0, 1, 0, 1, 1], bool))
    assert rec.t.shape == (4,) and rec.away is not None and rec.away.tolist() == [0, 0, 1, 1]
    assert rec.proxy_pos[1, 0] == 2.5  # the third row


def test_bad_poses_are_kept_for_the_pipeline_to_reject() -> None:
    a = _arrays(3)
    a["head_pos"][1] = math.nan
    op = RecordedOperator(from_arrays(**a))
    assert not op.sample(0.1, None).head.is_valid()  # type: ignore[arg-type]
    a["proxy_wxyz"][:] = 0.0  # no orientation at all
    a["proxy_wxyz"][2, 0] = math.inf
    rec = from_arrays(**a)
    assert invalid_poses(rec) == (1, 3)
    ops = RecordedOperator(rec)
    assert [ops.sample(t, None).proxy.is_valid() for t in (0.0, 0.1, 0.2)] == [False] * 3  # type: ignore[arg-type]
    assert invalid_poses(from_arrays(**_arrays(3))) == (0, 0)


@pytest.mark.parametrize(
    ("change", "said"),
    [
        (lambda a: a["t"].__setitem__(3, a["t"][1]), "sample 4 (t = 3.1"),
        (lambda a: a["t"].__setitem__(slice(1, None), math.nan), "2 samples or more"),
        (lambda a: a["t"].__setitem__(slice(None), 1.0), "at 2 times or more"),
    ],
    ids=["back", "one-sample", "one-time"],
)
def test_a_recording_out_of_order_or_too_short_is_refused_with_the_row(change, said) -> None:
    a = _arrays(5)
    change(a)
    with pytest.raises(DataFormatError) as e:
        from_arrays(**a, source="r.csv")
    assert said in str(e.value) and "r.csv" in str(e.value)


def test_a_repeated_time_plays_its_last_sample() -> None:
    """A recorder whose clock is coarser than its rate repeats times: sample and hold plays
    the last row of each repeated time (before, such a recording was refused)."""
    a = _arrays(5)
    a["t"][2] = a["t"][1]  # rows 1 and 2 at 0.1 s
    rec = from_arrays(**a)
    assert repeated_times(rec) == 1 and repeated_times(from_arrays(**_arrays(5))) == 0
    op = RecordedOperator(rec)
    assert op.sample(0.1, None).head.position[2] == 1.6 + 2  # type: ignore[arg-type]
    assert op.sample(0.15, None).head.position[2] == 1.6 + 2  # type: ignore[arg-type]
    assert op.sample(0.05, None).head.position[2] == 1.6  # type: ignore[arg-type]


def test_the_cup_is_the_recordings_else_where_the_proxy_ends() -> None:
    a = _arrays(4)
    assert cup_from(from_arrays(**a)) == (3.5, 0.1)
    a["proxy_pos"][3] = math.nan  # the last finite one counts
    assert cup_from(from_arrays(**a)) == (2.5, 0.1)
    assert cup_from(from_arrays(**a, cup=np.array([0.7, -0.2, 0.06]))) == (0.7, -0.2)
    a["proxy_pos"][:] = math.nan
    with pytest.raises(DataFormatError, match="no finite proxy position"):
        cup_from(from_arrays(**a))


def test_a_samples_file_with_a_label_and_a_frame(tmp_path) -> None:
    from adaptive_autonomy.frames import from_threejs
    from adaptive_autonomy.study.recorded import read_recording

    path = tmp_path / "rec.csv"
    rows = [
        ",".join([*SAMPLE_COLUMNS, "looked_away"]),
        "0.0,0,1.6,0,1,0,0,0,0.4,1.0,-0.5,1,0,0,0,0",
        "0.011,0,1.6,0,1,0,0,0,0.4,1.0,-0.5,1,0,0,0,true",
        "0.022,0,1.6,0,1,0,0,0,0.4,1.0,-0.5,1,0,0,0,0",
    ]
    path.write_text("\n".join(rows) + "\n")
    rec = read_recording(path, "looked_away", "threejs")
    assert rec.away is not None and rec.away.tolist() == [False, True, False]
    want = from_threejs(np.array([0.4, 1.0, -0.5]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert np.allclose(rec.proxy_pos[0], want.position)
    with pytest.raises(DataFormatError, match="no column 'nope'"):
        read_recording(path, "nope")
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "missing.csv")
    bag = tmp_path / "bag"
    bag.mkdir()
    with pytest.raises(ConfigError, match="a bag has no label column"):
        read_recording(bag, "looked_away")
