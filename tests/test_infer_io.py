"""aa infer's chunked path (infer_io.infer_file: pyarrow reading, the compiled engine
chunk by chunk, formatting on worker threads) writes the very estimates the whole-array
path writes: the same CSV bytes, the same Parquet values, for CSV and Parquet input,
across many chunks, with rejected samples; bad files still get the careful reader's
errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")
pytest.importorskip("pyarrow")

import pyarrow.parquet as pq

from adaptive_autonomy import infer_io
from adaptive_autonomy.batch import infer_batch
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import DataFormatError
from adaptive_autonomy.samples_io import SampleArrays, read_samples, write_estimates, write_samples
from adaptive_autonomy.synthetic import synthetic_session


@pytest.fixture
def samples(tmp_path: Path) -> tuple[Path, Path]:
    s = synthetic_session(seed=5, focused_s=15.0, distracted_s=15.0).samples
    m = s.to_matrix()
    m[100:110, 4:8] = 0.0  # a head quaternion of zeros: rejected
    m[500, 0] = m[499, 0]  # a repeated stamp
    arrays = SampleArrays.from_matrix(np.ascontiguousarray(m))
    csv, parquet = tmp_path / "s.csv", tmp_path / "s.parquet"
    write_samples(csv, arrays)
    write_samples(parquet, arrays)
    return csv, parquet


@pytest.mark.parametrize("source", ["csv", "parquet"])
@pytest.mark.parametrize("out", ["csv", "parquet"])
def test_the_chunked_path_writes_what_the_whole_array_path_writes(
    samples: tuple[Path, Path], tmp_path: Path, source: str, out: str,
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    monkeypatch.setattr(infer_io, "CHUNK_ROWS", 333)  # many chunks, edges anywhere
    src = samples[0] if source == "csv" else samples[1]
    cfg = InferenceConfig.preset("recommended")
    got = tmp_path / f"got.{out}"
    done = infer_io.infer_file(src, got, cfg, engine="compiled")
    assert done.chunked and done.samples == 2700 and done.rejected >= 10
    s = read_samples(src)
    est = infer_batch(s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz, config=cfg,
                      engine="compiled")  # fmt: skip
    want = tmp_path / f"want.{out}"
    write_estimates(want, est)
    if out == "csv":
        assert got.read_bytes() == want.read_bytes()
    else:
        assert pq.read_table(got).to_pylist() == pq.read_table(want).to_pylist()
    assert done.mean_alpha == pytest.approx(float(est.alpha.mean()), rel=1e-12)


def test_a_short_file_with_engine_auto_goes_the_whole_array_way(
    samples: tuple[Path, Path], tmp_path: Path
) -> None:
    done = infer_io.infer_file(samples[0], tmp_path / "e.csv", InferenceConfig(), engine="auto")
    assert not done.chunked and done.samples == 2700


def test_a_bad_csv_still_gets_the_careful_readers_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,head_x\n0.0,abc\n")
    with pytest.raises(DataFormatError, match="missing columns"):
        infer_io.infer_file(bad, tmp_path / "e.csv", InferenceConfig(), engine="compiled")
