from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy import infer_batch
from adaptive_autonomy.errors import DataFormatError
from adaptive_autonomy.samples_io import (
    ESTIMATE_COLUMNS,
    SAMPLE_COLUMNS,
    read_estimates,
    read_samples,
    status_text,
    write_estimates,
    write_samples,
)
from adaptive_autonomy.status import Status
from adaptive_autonomy.synthetic import synthetic_session


def test_samples_round_trip_exactly(tmp_path):
    s = synthetic_session(seed=0, focused_s=1.0, distracted_s=0.5).samples
    path = tmp_path / "s.csv"
    write_samples(path, s)
    back = read_samples(path)
    np.testing.assert_array_equal(back.to_matrix(), s.to_matrix())
    assert path.read_text().splitlines()[0] == ",".join(SAMPLE_COLUMNS)


def test_columns_in_any_order_and_extras_ignored(tmp_path):
    cols = [*reversed(SAMPLE_COLUMNS), "note"]
    row = {c: str(i) for i, c in enumerate(SAMPLE_COLUMNS)}
    row["note"] = "hello"
    path = tmp_path / "s.csv"
    path.write_text(",".join(cols) + "\n" + ",".join(row[c] for c in cols) + "\n\n")
    back = read_samples(path)
    np.testing.assert_array_equal(back.to_matrix()[0], np.arange(15.0))


def test_nan_cells_are_read_for_the_inference_to_reject(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text(",".join(SAMPLE_COLUMNS) + "\n" + ",".join(["nan"] + ["1"] * 14) + "\n")
    assert np.isnan(read_samples(path).t[0])


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("", "line 1: the file is empty"),
        ("t,head_x\n1,2\n", "line 1: missing columns"),
        ("HEADER\n", "missing columns"),
        (",".join(SAMPLE_COLUMNS) + "\n", "no data rows"),
        (
            ",".join(SAMPLE_COLUMNS)
            + "\n"
            + ",".join(["1"] * 15)
            + "\n"
            + ",".join(["1"] * 5 + ["x"] + ["1"] * 9)
            + "\n",
            "line 3, column 'head_qx': cannot read 'x' as a number",
        ),
        (
            ",".join(SAMPLE_COLUMNS) + "\n" + ",".join(["1"] * 14) + "\n",
            "line 2: expected 15 fields, found 14",
        ),
    ],
)
def test_malformed_files_name_line_and_column(tmp_path, body, match):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(DataFormatError, match=match):
        read_samples(path)


def test_estimates_round_trip(tmp_path):
    s = synthetic_session(seed=0, focused_s=1.0, distracted_s=0.5).samples
    est = infer_batch(s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    path = tmp_path / "e.csv"
    write_estimates(path, est)
    back = read_estimates(path)
    assert list(back) == list(ESTIMATE_COLUMNS)
    np.testing.assert_array_equal(back["alpha"], est.alpha)
    np.testing.assert_array_equal(back["rubber_qw"], est.rubber_wxyz[:, 0])
    np.testing.assert_array_equal(back["status"], est.status)


def test_status_text():
    assert status_text(0) == "OK"
    assert status_text(int(Status.BEHIND_HEAD | Status.BEHIND_PROXY)) == "BEHIND_HEAD|BEHIND_PROXY"
