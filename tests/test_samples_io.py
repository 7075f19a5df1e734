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


def _samples(n: int = 500, seed: int = 2):
    from adaptive_autonomy.samples_io import SampleArrays

    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, 15))
    m[:, 0] = np.arange(n) / 90.0
    m[3, 5] = np.nan  # the inference rejects it; the files keep it
    m[4, 2] = np.inf
    return SampleArrays.from_matrix(m)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_fast_engine_and_parquet_give_the_careful_readers_arrays(tmp_path, monkeypatch, suffix):
    pytest.importorskip("pyarrow")
    from adaptive_autonomy.samples_io import read_samples, write_samples

    s = _samples()
    path = tmp_path / f"s{suffix}"
    write_samples(path, s)
    fast = read_samples(path).to_matrix()
    np.testing.assert_array_equal(fast, s.to_matrix())  # exact, NaN and inf included
    if suffix == ".csv":
        monkeypatch.setenv("AA_IO", "python")  # today's reader and writer alone
        careful = read_samples(path).to_matrix()
        np.testing.assert_array_equal(careful, fast)
        write_samples(tmp_path / "c.csv", s)
        np.testing.assert_array_equal(read_samples(tmp_path / "c.csv").to_matrix(), fast)


def test_aa_infer_reads_and_writes_parquet(tmp_path):
    pytest.importorskip("pyarrow")
    from adaptive_autonomy import InferenceConfig, infer_batch
    from adaptive_autonomy.cli import main
    from adaptive_autonomy.samples_io import read_estimates, write_samples

    s = _samples(2000)
    write_samples(tmp_path / "s.parquet", s)
    assert main(["infer", str(tmp_path / "s.parquet"), "-o", str(tmp_path / "e.parquet")]) == 0
    assert main(["infer", str(tmp_path / "s.parquet"), "-o", str(tmp_path / "e.csv")]) == 0
    want = infer_batch(s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz,
                       InferenceConfig.preset("recommended"))  # fmt: skip
    for name in ("e.parquet", "e.csv"):
        got = read_estimates(tmp_path / name)
        np.testing.assert_array_equal(got["alpha"], want.alpha)
        np.testing.assert_array_equal(got["status"], want.status)
        assert got["status_text"][3] != "OK"  # the NaN sample, rejected and named


def test_bad_parquet_files_are_one_clear_error(tmp_path):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    from adaptive_autonomy.errors import DataFormatError
    from adaptive_autonomy.samples_io import SAMPLE_COLUMNS, read_samples

    (tmp_path / "x.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(DataFormatError, match="not a Parquet file"):
        read_samples(tmp_path / "x.parquet")
    cols = {c: pa.array([0.0, 1.0]) for c in SAMPLE_COLUMNS[:-1]}
    pq.write_table(pa.table(cols), tmp_path / "m.parquet")
    with pytest.raises(DataFormatError, match="missing columns"):
        read_samples(tmp_path / "m.parquet")
    cols = {c: pa.array([0.0, 1.0]) for c in SAMPLE_COLUMNS}
    cols["head_qx"] = pa.array([0.0, None], type=pa.float64())
    pq.write_table(pa.table(cols), tmp_path / "n.parquet")
    with pytest.raises(DataFormatError, match="empty values in column 'head_qx'"):
        read_samples(tmp_path / "n.parquet")
    cols["head_qx"] = pa.array(["a", "b"])
    pq.write_table(pa.table(cols), tmp_path / "s.parquet")
    with pytest.raises(DataFormatError, match="as numbers"):
        read_samples(tmp_path / "s.parquet")


@pytest.mark.parametrize("writer", ["polars", "pyarrow"])
def test_either_csv_writer_reads_back_the_same_floats_in_either_reader(
    tmp_path, monkeypatch, writer
):
    """polars and pyarrow spell values differently (0.0 / 0, NaN / nan, 1e-06 /
    0.000001); both readers read what either wrote as the floats written, bit for bit."""
    pytest.importorskip("pyarrow")
    if writer == "polars":
        pytest.importorskip("polars")
    else:
        monkeypatch.setenv("AA_CSV", "pyarrow")
    from adaptive_autonomy.samples_io import SampleArrays

    m = _samples().to_matrix()
    m[:8, 3] = [0.0, -0.0, 1e-6, -1e-300, 1.5e20, 123456789.0, 2.0**-1074, 7.0]
    path = tmp_path / "s.csv"
    write_samples(path, SampleArrays.from_matrix(np.ascontiguousarray(m)))
    rows = [line.split(",") for line in path.read_text().splitlines()[1:]]
    assert rows[3][5] == ("NaN" if writer == "polars" else "nan")
    assert rows[0][3] == ("0.0" if writer == "polars" else "0")
    got = read_samples(path).to_matrix()
    np.testing.assert_array_equal(got, m)
    assert np.signbit(got[1, 3])  # -0.0 stays negative
    monkeypatch.setenv("AA_IO", "python")  # the careful reader
    np.testing.assert_array_equal(read_samples(path).to_matrix(), m)
