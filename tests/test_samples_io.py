from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from adaptive_autonomy import InferenceConfig, infer_batch
from adaptive_autonomy.batch import compiled_available
from adaptive_autonomy.errors import DataFormatError
from adaptive_autonomy.samples_io import (
    ESTIMATE_COLUMNS,
    GRIPPER_COLUMNS,
    SAMPLE_COLUMNS,
    SampleArrays,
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


def _with_gaps(tmp_path):
    """A recording whose tracker lost the head for 8 samples and the proxy for 3, written
    by pandas' convention (an empty cell), and the same with "nan" written out."""
    s = synthetic_session(seed=3, focused_s=2.0, distracted_s=1.0).samples
    m = s.to_matrix()
    m[40:48, 1:8] = np.nan
    m[70:73, 8:15] = np.nan
    lines = [",".join(SAMPLE_COLUMNS)]
    for row in m:
        lines.append(",".join("" if np.isnan(x) else repr(float(x)) for x in row))
    empty, spelled = tmp_path / "gaps.csv", tmp_path / "nans.csv"
    empty.write_text("\n".join(lines) + "\n")
    write_samples(spelled, type(s).from_matrix(m))
    return empty, spelled, m


@pytest.mark.parametrize("reader", ["pyarrow", "python"])
def test_empty_cells_are_missing_values_the_inference_rejects(tmp_path, monkeypatch, reader):
    """An empty cell (a tracker dropout as pandas writes it) is read as NaN, by either
    reader: those samples are rejected with the reason, the rest inferred as with "nan"
    spelled out, and nothing is refused or lost."""
    if reader == "pyarrow":
        pytest.importorskip("pyarrow")
    else:
        monkeypatch.setenv("AA_IO", "python")
    empty, spelled, m = _with_gaps(tmp_path)
    np.testing.assert_array_equal(read_samples(empty).to_matrix(), m)  # NaN where empty
    from adaptive_autonomy.cli import main

    for src in (empty, spelled):
        assert main(["infer", str(src), "-o", str(tmp_path / f"{src.stem}.est.csv")]) == 0
    got = read_estimates(tmp_path / "gaps.est.csv")
    want = read_estimates(tmp_path / "nans.est.csv")
    np.testing.assert_array_equal(got["alpha"], want["alpha"])
    assert len(got["alpha"]) == len(m)
    assert set(got["status_text"][40:48]) == {"INVALID_HEAD"}
    assert set(got["status_text"][70:73]) == {"INVALID_PROXY"}
    assert got["status_text"][48] == got["status_text"][60] == "OK"
    assert np.all(np.isfinite(got["alpha"]))


def test_empty_values_in_parquet_and_the_chunked_engine(tmp_path):
    """Nulls of a Parquet file are missing values too, whole or streamed a row group at
    a time into the compiled engine; a row of nothing but commas is skipped, as a blank
    line is."""
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    from adaptive_autonomy.infer_io import infer_file

    empty, _, m = _with_gaps(tmp_path)
    cols = {c: pa.array(m[:, j], mask=np.isnan(m[:, j])) for j, c in enumerate(SAMPLE_COLUMNS)}
    pq.write_table(pa.table(cols), tmp_path / "gaps.parquet")
    assert pa.table(cols).column("head_x").null_count == 8
    np.testing.assert_array_equal(read_samples(tmp_path / "gaps.parquet").to_matrix(), m)
    cfg = InferenceConfig.preset("recommended")
    want = infer_batch(m[:, 0], m[:, 1:4], m[:, 4:8], m[:, 8:11], m[:, 11:15], cfg)
    engines = ["numpy"] + (["compiled"] if compiled_available() else [])
    for src in (empty, tmp_path / "gaps.parquet"):
        for engine in engines:
            out = tmp_path / f"{src.suffix[1:]}-{engine}.csv"
            done = infer_file(src, out, cfg, engine=engine)
            assert done.samples == len(m) and done.rejected == 11
            np.testing.assert_allclose(read_estimates(out)["alpha"], want.alpha, atol=1e-12)
    body = empty.read_text().splitlines()
    empty.write_text("\n".join([*body[:10], "," * 14, *body[10:]]) + "\n")
    np.testing.assert_array_equal(read_samples(empty).to_matrix(), m)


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


def test_unit_hints_name_times_and_positions_in_other_units() -> None:
    from adaptive_autonomy.samples_io import unit_hints

    s = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples
    assert unit_hints(s.t, s.head_pos) == []  # seconds and metres, in order
    (ns,) = unit_hints(s.t * 1e9, s.head_pos)
    assert "apart in t" in ns and "convert t to seconds" in ns
    (mm,) = unit_hints(s.t, s.head_pos * 1000.0)
    assert "convert millimetres" in mm
    shuffled = np.random.default_rng(0).permutation(s.t)
    (order,) = unit_hints(shuffled, s.head_pos)  # the gaps then say nothing of the unit
    assert order.startswith(f"{np.count_nonzero(np.diff(shuffled) <= 0)} of {s.t.size}")
    t = s.t.copy()
    t[10] = t[9]  # one repeated stamp is not a pattern
    t[20:30] = np.nan  # nor are missing ones
    assert unit_hints(t, s.head_pos) == []


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_aa_infer_warns_of_nanosecond_stamps(tmp_path, capsys, engine) -> None:
    """Nanosecond stamps make every sample a jump past max_jump_s: all but one are
    rejected, and the warning says why (before, only "1799 rejected")."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main

    s = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples
    write_samples(tmp_path / "s.csv", type(s).from_matrix(s.to_matrix()))
    m = s.to_matrix()
    m[:, 0] = np.round(m[:, 0] * 1e9)
    write_samples(tmp_path / "ns.csv", type(s).from_matrix(m))
    assert main(["infer", str(tmp_path / "s.csv"), "-o", str(tmp_path / "a.csv"),
                 "--engine", engine]) == 0  # fmt: skip
    assert "warning" not in capsys.readouterr().err
    assert main(["infer", str(tmp_path / "ns.csv"), "-o", str(tmp_path / "b.csv"),
                 "--engine", engine]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "aa infer: warning: the samples are a median 1.11e+07 apart in t" in err


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_aa_infer_warns_when_the_targets_lie_under_the_presets_table(
    tmp_path, capsys, engine
) -> None:
    """The recommended preset's surface_z is 0, the table's top in docs/conventions.md. A
    trace whose frame puts everything 2 m lower (the origin at eye height, say) has its
    inferred targets under it: the pull toward them is gone, and aa infer says so and
    how to say where the table is; then it is quiet."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main

    m = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples.to_matrix()
    m[:, 3] -= 2.0  # head z
    m[:, 10] -= 2.0  # proxy z
    write_samples(tmp_path / "low.csv", SampleArrays.from_matrix(m))
    args = ["infer", str(tmp_path / "low.csv"), "-o", str(tmp_path / "a.csv"), "--engine", engine]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "aa infer: warning: 100 % of the inferred targets lie more than 0.1 m under" in err
    assert "--option surface_z=ITS_HEIGHT" in err
    assert main([*args, "--option", "surface_z=-1.3"]) == 0  # the table 2 m lower too
    assert "warning" not in capsys.readouterr().err
    assert main([*args, "--preset", "thesis"]) == 0  # no surface
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_aa_infer_says_gaze_gripper_does_nothing_on_a_samples_file(
    tmp_path, capsys, engine
) -> None:
    """A samples file carries no gripper: with gaze_gripper aa infer says the option does
    nothing there, and its estimates are those without it."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main

    write_samples(tmp_path / "s.csv", synthetic_session(seed=2, focused_s=2.0).samples)
    args = ["infer", str(tmp_path / "s.csv"), "--engine", engine]
    assert main([*args, "-o", str(tmp_path / "a.csv")]) == 0
    assert "gaze_gripper" not in capsys.readouterr().err
    assert main([*args, "-o", str(tmp_path / "b.csv"), "--option", "gaze_gripper=true"]) == 0
    err = capsys.readouterr().err
    assert "aa infer: warning: gaze_gripper needs the robot's gripper position" in err
    assert "no gripper_x, gripper_y, gripper_z columns" in err
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def _with_gripper(tmp_path, suffix=".csv"):
    """A samples file with gripper columns on the head's ray 0.6 m out (a look at the
    gripper all along: with gaze_gripper alpha stays up while the head is away), some
    rows unknown (empty cells, "nan"): the matrix, the gripper's positions and the
    file."""
    from adaptive_autonomy.quaternion import rotate

    s = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.5).samples
    m = s.to_matrix()
    grip = s.head_pos + 0.6 * rotate(s.head_wxyz, [1.0, 0.0, 0.0])
    grip[30:35] = np.nan  # not known then
    path = tmp_path / f"g{suffix}"
    if suffix == ".parquet":
        pa = pytest.importorskip("pyarrow")
        import pyarrow.parquet as pq

        cols = {c: pa.array(m[:, j]) for j, c in enumerate(SAMPLE_COLUMNS)}
        for j, c in enumerate(GRIPPER_COLUMNS):
            cols[c] = pa.array(grip[:, j], mask=np.isnan(grip[:, j]))  # nulls: not known
        pq.write_table(pa.table(cols), path)
    else:
        head = [*GRIPPER_COLUMNS, *SAMPLE_COLUMNS]  # any order
        lines = [",".join(head)]
        for i, row in enumerate(m):
            g = ["" if i < 32 else "nan"] * 3 if not np.isfinite(grip[i]).all() else grip[i]
            lines.append(",".join([*(x if isinstance(x, str) else repr(float(x)) for x in g),
                                   *(repr(float(x)) for x in row)]))  # fmt: skip
        path.write_text("\n".join(lines) + "\n")
    return m, grip, path


@pytest.mark.parametrize(
    ("suffix", "reader"), [(".csv", "pyarrow"), (".csv", "python"), (".parquet", "pyarrow")]
)  # (a Parquet file is read by pyarrow only)
def test_gripper_columns_are_read_and_aa_infer_uses_them(tmp_path, capsys, monkeypatch,
                                                         suffix, reader):  # fmt: skip
    """With gripper_x/y/z in a samples file, aa infer's gaze_gripper reads them: its
    estimates are infer_batch's with that gripper, whole or chunk by chunk, and differ
    from those without the option; with the option and no columns it warns."""
    if reader == "python":
        monkeypatch.setenv("AA_IO", "python")
    else:
        pytest.importorskip("pyarrow")
    from adaptive_autonomy.cli import main
    from adaptive_autonomy.samples_io import read_gripper

    m, grip, path = _with_gripper(tmp_path, suffix)
    np.testing.assert_array_equal(read_gripper(path), grip)  # NaN where not known
    cfg = replace(InferenceConfig.preset("recommended"), gaze_gripper=True)
    args = (m[:, 0], m[:, 1:4], m[:, 4:8], m[:, 8:11], m[:, 11:15], cfg)
    want = infer_batch(*args, gripper_pos=grip)
    without = infer_batch(*args)
    assert want.alpha.min() > 0.9 and without.alpha.min() < 0.1  # the gripper is read
    engines = ["numpy"] + (["compiled"] if compiled_available() else [])
    for engine in engines:  # (compiled: chunk by chunk, as for a long file)
        out = tmp_path / f"{engine}.csv"
        cmd = ["infer", str(path), "-o", str(out), "--engine", engine]
        assert main([*cmd, "--option", "gaze_gripper=true"]) == 0
        assert "gaze_gripper" not in capsys.readouterr().err  # it has its gripper
        np.testing.assert_allclose(read_estimates(out)["alpha"], want.alpha, atol=1e-12)
    samples_only = tmp_path / f"plain{suffix}"
    write_samples(samples_only, SampleArrays.from_matrix(m))
    assert read_gripper(samples_only) is None
    out = tmp_path / "plain.est.csv"
    assert main(["infer", str(samples_only), "-o", str(out), "--option", "gaze_gripper=true"]) == 0
    assert "has no gripper_x, gripper_y, gripper_z columns" in capsys.readouterr().err
    np.testing.assert_allclose(read_estimates(out)["alpha"], without.alpha, atol=1e-12)


def test_gripper_columns_must_come_whole_and_be_numbers(tmp_path) -> None:
    from adaptive_autonomy.samples_io import read_gripper

    row = ",".join(["1"] * 15)
    part = tmp_path / "part.csv"
    part.write_text(",".join([*SAMPLE_COLUMNS, "gripper_x", "gripper_z"]) + f"\n{row},1,1\n")
    with pytest.raises(DataFormatError, match=r"missing \['gripper_y'\]"):
        read_gripper(part)
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join([*SAMPLE_COLUMNS, *GRIPPER_COLUMNS]) + f"\n{row},1,1,1\n{row},1,x,1\n")
    with pytest.raises(DataFormatError, match="line 3, column 'gripper_y': cannot read 'x'"):
        read_gripper(bad)
    with pytest.raises(FileNotFoundError):
        read_gripper(tmp_path / "none.csv")


def test_gripper_columns_follow_the_frame(tmp_path) -> None:
    """--frame threejs converts the gripper's positions as it does the poses'."""
    from adaptive_autonomy.frames import FRAMES, convert_positions
    from adaptive_autonomy.infer_io import _gripper

    _, grip, path = _with_gripper(tmp_path)
    cfg = replace(InferenceConfig.preset("recommended"), gaze_gripper=True)
    got = _gripper(path, cfg, "threejs", len(grip))
    np.testing.assert_array_equal(got, grip @ FRAMES["threejs"].T)
    np.testing.assert_array_equal(convert_positions("ros", grip), grip)
    assert _gripper(path, InferenceConfig.preset("recommended"), "ros", len(grip)) is None
    with pytest.raises(DataFormatError, match="the gripper's columns have"):
        _gripper(path, cfg, "ros", len(grip) + 1)


def _looking_along_minus_z(m: np.ndarray) -> np.ndarray:
    """The samples of matrix ``m`` in a body convention that looks along -z (three.js,
    WebXR): each orientation turned by -90° about its own y axis, which takes body -z to
    where body +x pointed. The world, and so every ray, stays where it was."""
    from adaptive_autonomy.quaternion import quat_from_axis_angle, quat_multiply

    turn = quat_from_axis_angle((0.0, 1.0, 0.0), -np.pi / 2)
    out = m.copy()
    for cols in (slice(4, 8), slice(11, 15)):  # head and proxy (w, x, y, z)
        out[:, cols] = quat_multiply(m[:, cols], turn)
    return out


def test_axis_hints_name_the_body_axis_the_samples_look_along() -> None:
    from adaptive_autonomy.quaternion import parse_axis
    from adaptive_autonomy.samples_io import axis_hints

    s = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples
    assert axis_hints(parse_axis("+x"), s.head_pos, s.head_wxyz, s.proxy_pos) == []
    (hint,) = axis_hints(parse_axis("-z"), s.head_pos, s.head_wxyz, s.proxy_pos)
    assert "its +x axis" in hint and "give --forward-axis=+x" in hint
    z = SampleArrays.from_matrix(_looking_along_minus_z(s.to_matrix()))
    (hint,) = axis_hints(parse_axis("+x"), z.head_pos, z.head_wxyz, z.proxy_pos)
    assert "its -z axis" in hint and "--frame threejs" in hint and "--forward-axis=-z" in hint
    assert axis_hints(parse_axis("-z"), z.head_pos, z.head_wxyz, z.proxy_pos) == []
    head_q = z.head_wxyz.copy()
    head_q[::2] = np.nan  # half the head lost: the rest still tells
    assert len(axis_hints(parse_axis("+x"), z.head_pos, head_q, z.proxy_pos)) == 1
    head_q[:] = 0.0  # nothing left to tell by, and no error
    assert axis_hints(parse_axis("+x"), z.head_pos, head_q, z.proxy_pos) == []
    assert axis_hints(parse_axis("+x"), z.head_pos[:5], z.head_wxyz[:5], z.proxy_pos[:5]) == []


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_aa_infer_warns_of_samples_that_look_along_another_axis(tmp_path, capsys, engine) -> None:
    """Samples whose bodies look along -z, given with the default +x: the rays do not
    meet, alpha stays low, and before, nothing said why. aa infer names the axis; with
    it, the estimates are those of the samples in our convention."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main
    from adaptive_autonomy.samples_io import read_estimates

    m = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples.to_matrix()
    write_samples(tmp_path / "x.csv", SampleArrays.from_matrix(m))
    write_samples(tmp_path / "z.csv", SampleArrays.from_matrix(_looking_along_minus_z(m)))
    base = ["--engine", engine]
    assert main(["infer", str(tmp_path / "x.csv"), "-o", str(tmp_path / "x_est.csv"), *base]) == 0
    assert "warning" not in capsys.readouterr().err
    args = ["infer", str(tmp_path / "z.csv"), "-o", str(tmp_path / "z_est.csv"), *base]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "aa infer: warning: the head's forward axis points a median" in err
    assert "--forward-axis=-z" in err
    wrong = read_estimates(tmp_path / "z_est.csv")
    assert main([*args, "--forward-axis=-z"]) == 0
    assert "warning" not in capsys.readouterr().err
    right, ours = read_estimates(tmp_path / "z_est.csv"), read_estimates(tmp_path / "x_est.csv")
    np.testing.assert_allclose(right["alpha"], ours["alpha"], atol=1e-9)
    assert float(np.mean(ours["alpha"])) > 0.5 > float(np.mean(wrong["alpha"]))


def test_aa_infer_of_a_bag_warns_of_samples_that_look_along_another_axis(tmp_path, capsys):
    from adaptive_autonomy.cli import main
    from adaptive_autonomy.geometry import Pose
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import BagRecorder

    m = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples.to_matrix()
    m = _looking_along_minus_z(m)
    rec = BagRecorder(tmp_path / "bag")
    for row in m:
        rec.pose(topics.HEAD, float(row[0]), Pose(row[1:4], row[4:8]))
        rec.pose(topics.PROXY, float(row[0]), Pose(row[8:11], row[11:15]))
    rec.close()
    args = ["infer", str(tmp_path / "bag"), "-o", str(tmp_path / "e.csv")]
    assert main(args) == 0
    assert "--forward-axis=-z" in capsys.readouterr().err
    assert main([*args, "--forward-axis=-z"]) == 0
    assert "warning" not in capsys.readouterr().err


def _in_frame(m: np.ndarray, frame: str) -> np.ndarray:
    """The samples of matrix ``m`` (ours) written in another convention: the inverse of
    frames.convert_poses, Mᵀ for the world and (w, det(M) Mᵀ v) for the quaternions."""
    from adaptive_autonomy.frames import FRAMES

    mt = FRAMES[frame].T
    sign = float(round(np.linalg.det(mt)))
    out = m.copy()
    for pos, quat in ((slice(1, 4), slice(4, 8)), (slice(8, 11), slice(11, 15))):
        out[:, pos] = m[:, pos] @ mt.T
        out[:, quat.start + 1 : quat.stop] = sign * (m[:, quat.start + 1 : quat.stop] @ mt.T)
    return out


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
@pytest.mark.parametrize("frame", ["threejs", "unity"])
def test_aa_infer_reads_samples_in_another_convention(tmp_path, capsys, engine, frame) -> None:
    """A WebXR (three.js) or Unity trace, as its rig wrote it: --frame converts it as it is
    read, and the estimates are those of the same samples in ours. Without it the
    warnings say what is wrong."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main
    from adaptive_autonomy.samples_io import read_estimates

    m = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples.to_matrix()
    write_samples(tmp_path / "ours.csv", SampleArrays.from_matrix(m))
    write_samples(tmp_path / "theirs.csv", SampleArrays.from_matrix(_in_frame(m, frame)))
    base = ["--engine", engine]
    assert main(["infer", str(tmp_path / "ours.csv"), "-o", str(tmp_path / "a.csv"), *base]) == 0
    args = ["infer", str(tmp_path / "theirs.csv"), "-o", str(tmp_path / "b.csv"), *base]
    assert main([*args, "--frame", frame]) == 0
    assert "warning" not in capsys.readouterr().err
    ours, theirs = read_estimates(tmp_path / "a.csv"), read_estimates(tmp_path / "b.csv")
    np.testing.assert_allclose(theirs["alpha"], ours["alpha"], atol=1e-9)
    np.testing.assert_allclose(theirs["target_x"], ours["target_x"], atol=1e-9)
    assert main(args) == 0  # read as ours: the warning names the frame to give
    assert f"give --frame {frame}" in capsys.readouterr().err


def test_aa_infer_refuses_a_frame_for_a_bag(tmp_path, capsys) -> None:
    from adaptive_autonomy.cli import main

    assert main(["infer", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "e.csv"),
                 "--frame", "unity"]) == 2  # fmt: skip
    assert "--frame is for a CSV or Parquet input" in capsys.readouterr().err


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_aa_infer_says_why_samples_were_rejected(tmp_path, capsys, engine) -> None:
    """The summary line counts the rejected samples by reason (before, only "720
    rejected": a trace without the proxy's orientation said no more than that), whole or
    chunk by chunk."""
    if engine == "compiled" and not compiled_available():
        pytest.skip("the compiled engine needs numba (extra [fast])")
    from adaptive_autonomy.cli import main

    m = synthetic_session(seed=2, focused_s=2.0, distracted_s=1.0).samples.to_matrix()
    m[5:9, 1] = np.nan  # 4 heads without a position
    m[20:30, 11:15] = 0.0  # 10 proxies without an orientation
    m[40, 0] = m[39, 0]  # 1 repeated stamp
    write_samples(tmp_path / "s.csv", SampleArrays.from_matrix(m))
    assert main(["infer", str(tmp_path / "s.csv"), "-o", str(tmp_path / "e.csv"),
                 "--engine", engine]) == 0  # fmt: skip
    line = capsys.readouterr().out.splitlines()[-1]
    assert ": 15 rejected (4 for the head, 10 for the proxy, 1 for their time; a pose is " in line


def _jittered(m: np.ndarray, sd_deg: float, seed: int = 0) -> np.ndarray:
    """The samples with white noise of ``sd_deg`` a sample on the head's yaw and pitch."""
    from .conftest import jittered_heads

    out = m.copy()
    out[:, 4:8] = jittered_heads(m[:, 4:8], sd_deg, seed)
    return out


def test_head_jitter_reads_the_trackers_noise_and_not_the_heads_movement() -> None:
    """The second differences of the forward direction: white noise of sd s a sample
    reads as s, and the synthetic session's head, which looks at the cup, away at 90°
    and back, reads as its own small noise (a smooth movement adds little; the median
    ignores the turns); noise added to it adds in quadrature."""
    from adaptive_autonomy.samples_io import head_jitter_deg

    m = synthetic_session(seed=2).samples.to_matrix()
    own = head_jitter_deg((1.0, 0.0, 0.0), m[:, 4:8])
    assert 0.1 < own < 0.6
    for sd in (0.5, 1.0, 3.0, 6.0):
        got = head_jitter_deg((1.0, 0.0, 0.0), _jittered(m, sd)[:, 4:8])
        want = np.hypot(own, sd)
        assert abs(got - want) <= 0.15 * want, (sd, got, want)
    q = _jittered(m, 3.0)[:, 4:8]
    q[::3] = np.nan  # a third lost: the rest still tells
    assert 2.4 <= head_jitter_deg((1.0, 0.0, 0.0), q) <= 3.6
    assert np.isnan(head_jitter_deg((1.0, 0.0, 0.0), q[:8]))  # too few to tell
    assert np.isnan(head_jitter_deg((1.0, 0.0, 0.0), np.zeros((50, 4))))


def test_head_wander_reads_a_smoothing_trackers_noise_that_the_jitter_misses() -> None:
    """Second differences 45 ms apart: white noise reads as at one sample apart (the
    ratio near 1, at 1° and 5°), but noise through a low-pass of 0.1 s reads about twice
    its one-sample jitter, and 5° of it reads over the warning's 2°; the session's own
    head (smooth movement, a turn away and back) reads under a degree. Too few poses,
    times that never increase or of another length: NaN."""
    from adaptive_autonomy.samples_io import (
        WANDER_RATIO,
        WANDER_WARN_DEG,
        head_jitter_deg,
        head_wander_deg,
    )

    from .conftest import smoothed_heads

    m = synthetic_session(seed=2).samples.to_matrix()
    t, q, x = m[:, 0], m[:, 4:8], (1.0, 0.0, 0.0)
    assert head_wander_deg(x, t, q) < 1.0
    for sd in (1.0, 5.0):
        white = _jittered(m, sd)[:, 4:8]
        ratio = head_wander_deg(x, t, white) / head_jitter_deg(x, white)
        assert 0.85 < ratio < 1.25, (sd, ratio)
    smooth = smoothed_heads(q, t, 5.0)
    wander, jitter = head_wander_deg(x, t, smooth), head_jitter_deg(x, smooth)
    assert wander >= WANDER_WARN_DEG and wander >= WANDER_RATIO * jitter, (wander, jitter)
    assert head_wander_deg(x, t, smoothed_heads(q, t, 1.0)) < WANDER_WARN_DEG
    assert np.isnan(head_wander_deg(x, t[:15], smooth[:15]))
    assert np.isnan(head_wander_deg(x, np.zeros_like(t), smooth))
    assert np.isnan(head_wander_deg(x, t[:-1], smooth))


def test_aa_infer_warns_of_a_tracker_that_smooths_a_noisy_head(
    tmp_path, capsys, monkeypatch
) -> None:
    """5° of head noise through a low-pass of 0.1 s: a lead that follows the jitter it
    reads alone (1-1.5°: whole) reads the wander as turns; with the recommended preset's
    ``gaze_lead_wander`` off, ``aa infer`` says so and names it; a fixed lead is told to
    follow the jitter (and so the wander), or, without ``gaze_lead_wander``, to go. The
    preset as it is, 1° smoothed, the lead already off, or the thesis's preset (no lead):
    nothing. The same from :func:`samples_io.lead_noise` itself (which needs the times),
    and from a file read in chunks (the first chunk's poses and times)."""
    from dataclasses import replace

    from adaptive_autonomy.cli import main
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.samples_io import lead_noise

    from .conftest import smoothed_heads

    m = synthetic_session(seed=2).samples.to_matrix()
    for sd in (1.0, 5.0):
        mm = m.copy()
        mm[:, 4:8] = smoothed_heads(m[:, 4:8], m[:, 0], sd)
        write_samples(tmp_path / f"{sd}.csv", SampleArrays.from_matrix(mm))
    out = str(tmp_path / "est.csv")

    def warned(sd: float, *more: str) -> str:
        assert main(["infer", str(tmp_path / f"{sd}.csv"), "-o", out, *more]) == 0
        return capsys.readouterr().err

    err = warned(5.0, "--option", "gaze_lead_wander=false")
    assert "aa infer: warning: the head's direction wanders by about" in err
    assert "a tracker that smooths noisy poses" in err
    assert "give --option gaze_lead_wander=true (docs/method.md" in err
    assert "smooth the head's poses" not in err  # (smoothing is what hides it)
    err = warned(5.0, "--option", "gaze_lead_adapt=false")
    assert "give --option gaze_lead_adapt=true (docs/method.md" in err
    err = warned(5.0, "--option", "gaze_lead_adapt=false", "--option", "gaze_lead_wander=false")
    assert "give --option gaze_lead_gain=0 (no lead: alpha falls about 70 ms later)" in err
    for sd, more in ((5.0, ()), (1.0, ("--option", "gaze_lead_wander=false")),
                     (5.0, ("--option", "gaze_lead_gain=0")),
                     (5.0, ("--preset", "thesis"))):  # fmt: skip
        assert "warning" not in warned(sd, *more), (sd, more)
    mm = m.copy()
    mm[:, 4:8] = smoothed_heads(m[:, 4:8], m[:, 0], 5.0)
    jitter_only = replace(preset("recommended").inference, gaze_lead_wander=False)
    found = lead_noise(jitter_only, mm[:, 4:8], mm[:, 0])
    assert found is not None and found.smoothed and found.fix == "gaze_lead_wander=true"
    assert lead_noise(preset("recommended").inference, mm[:, 4:8], mm[:, 0]) is None
    assert lead_noise(jitter_only, mm[:, 4:8]) is None  # no times
    from adaptive_autonomy import infer_io

    monkeypatch.setattr(infer_io, "CHUNK_ROWS", 333)  # the first chunk's poses and times
    done = infer_io.infer_file(tmp_path / "5.0.csv", tmp_path / "c.csv", jitter_only,
                               engine="compiled")  # fmt: skip
    assert done.chunked
    assert [h for h in done.hints if "wanders by about" in h and "gaze_lead_wander=true" in h]


def test_aa_infer_warns_of_a_head_that_jitters_where_the_gaze_lead_reads_it(
    tmp_path, capsys
) -> None:
    """3° a sample: the recommended preset's lead counted whole (without its
    ``gaze_lead_adapt``) reads it as turns (the warning names gaze_lead_adapt=true, which
    copes, as gaze_lead_noise=2 does); 5°: the lead beyond twice the noise does not cope
    (the warning names gaze_lead_gain=0). No lead, or the preset's lead that follows the
    jitter, no warning."""
    from adaptive_autonomy.cli import main

    m = synthetic_session(seed=2).samples.to_matrix()
    for sd in (0.5, 3.0, 5.0):
        write_samples(tmp_path / f"{sd}.csv", SampleArrays.from_matrix(_jittered(m, sd)))
    out = str(tmp_path / "est.csv")

    whole = ("--option", "gaze_lead_adapt=false")

    def warned(sd: float, *more: str) -> str:
        assert main(["infer", str(tmp_path / f"{sd}.csv"), "-o", out, *whole, *more]) == 0
        return capsys.readouterr().err

    beyond = ("--option", "gaze_lead_noise=2")
    assert "warning" not in warned(0.5) + warned(0.5, *beyond) + warned(3.0, *beyond)
    err = warned(3.0)
    assert "aa infer: warning: the head's direction jitters by about" in err
    assert "give --option gaze_lead_adapt=true (docs/method.md" in err
    err = warned(5.0, *beyond)
    assert "even counted beyond twice its own noise" in err
    assert "give --option gaze_lead_gain=0 (no lead" in err
    for more in (("--preset", "thesis"), ("--option", "gaze_lead_gain=0")):
        assert "jitters" not in warned(5.0, *more), more
    assert main(["infer", str(tmp_path / "5.0.csv"), "-o", out]) == 0  # the preset's lead
    assert "jitters" not in capsys.readouterr().err
