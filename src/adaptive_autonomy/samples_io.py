"""Reading operator samples and writing estimates: CSV, and Parquet (``.parquet``).

With pyarrow installed (extra ``[io]``) a CSV is read and written by pyarrow's CSV
engine; a file that engine does not take whole (a malformed row, text in a number
column, bytes that are not UTF-8) is read again by the careful reader here, which names
the line and the column of the first problem. Both give the same arrays.

An empty value of a sample (a tracker that lost the head for a moment, written by pandas
or by a Parquet writer as an empty cell or a null) is read as NaN: the inference rejects
that sample and says why in its status, as it does for "nan", and the rest of the file
is inferred. Text that is not a number is an error that names its line and column.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from .batch import BatchEstimate
from .errors import DataFormatError
from .status import Status
from .textfiles import csv_dicts, csv_rows, read_text

FloatArray = npt.NDArray[np.float64]
#: Rows per chunk of the CSV writer (chunks are formatted in parallel, written in order).
CSV_CHUNK_ROWS = 65536

#: The columns of a samples CSV, in order. Quaternions are (w, x, y, z).
SAMPLE_COLUMNS: tuple[str, ...] = (
    "t",
    *(f"head_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")),
    *(f"proxy_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")),
)

#: The optional columns of a samples file with the robot's gripper position at each
#: sample, [m], in the poses' frame: read for ``gaze_gripper`` (:func:`read_gripper`).
GRIPPER_COLUMNS: tuple[str, ...] = ("gripper_x", "gripper_y", "gripper_z")

#: The columns of an estimates CSV, in order.
ESTIMATE_COLUMNS: tuple[str, ...] = (
    "t",
    "point_x",
    "point_y",
    "point_z",
    "distance",
    "target_x",
    "target_y",
    "target_z",
    "sigma_n",
    "alpha",
    "rubber_x",
    "rubber_y",
    "rubber_z",
    "rubber_qw",
    "rubber_qx",
    "rubber_qy",
    "rubber_qz",
    "window_count",
    "status",
    "status_text",
)


@dataclass(frozen=True)
class SampleArrays:
    """Samples as arrays, ready for :func:`~adaptive_autonomy.batch.infer_batch`.

    Attributes:
        t: Shape (N,), [s].
        head_pos: Shape (N, 3), [m].
        head_wxyz: Shape (N, 4).
        proxy_pos: Shape (N, 3), [m].
        proxy_wxyz: Shape (N, 4).
    """

    t: FloatArray
    head_pos: FloatArray
    head_wxyz: FloatArray
    proxy_pos: FloatArray
    proxy_wxyz: FloatArray

    @classmethod
    def from_matrix(cls, m: FloatArray) -> SampleArrays:
        """From an (N, 15) matrix in :data:`SAMPLE_COLUMNS` order."""
        return cls(m[:, 0], m[:, 1:4], m[:, 4:8], m[:, 8:11], m[:, 11:15])

    def to_matrix(self) -> FloatArray:
        """The (N, 15) matrix in :data:`SAMPLE_COLUMNS` order."""
        return np.column_stack(
            [self.t, self.head_pos, self.head_wxyz, self.proxy_pos, self.proxy_wxyz]
        )

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _arrow() -> Any:
    """pyarrow, or None when it is not installed (or ``AA_IO=python`` asks for the
    careful reader and writer alone)."""
    if os.environ.get("AA_IO") == "python":
        return None
    try:
        import pyarrow
        import pyarrow.csv
        import pyarrow.parquet
    except ImportError:
        return None
    return pyarrow


def _polars() -> Any:
    """polars, or None when it is not installed (extra ``[io]``)."""
    try:
        import polars
    except ImportError:
        return None
    return polars


def csv_body(table: Any) -> Any:
    """An Arrow table as CSV text without its header, as bytes or an Arrow buffer.

    Floats are shortest round-trip text. polars formats them in about half pyarrow's
    time (docs/performance.md, "Reading and writing samples"), so it does when it is
    installed (``AA_CSV=pyarrow`` asks for pyarrow's writer). Both release the GIL: a
    few tables can be formatted at once on threads. The two differ only in how a value
    is spelled (polars ``0.0``, ``NaN``, ``1e-6``; pyarrow ``0``, ``nan``,
    ``0.000001``); every CSV reader reads both as the same floats (tested)."""
    pl = _polars() if os.environ.get("AA_CSV") != "pyarrow" else None
    if pl is not None:
        import io

        buf = io.BytesIO()
        pl.from_arrow(table).write_csv(buf, include_header=False, quote_style="never")
        return buf.getbuffer()
    import pyarrow as pa
    import pyarrow.csv as pcsv

    out = pa.BufferOutputStream()
    pcsv.write_csv(table, out, pcsv.WriteOptions(include_header=False, quoting_style="none"))
    return out.getvalue()  # an Arrow buffer: written as it is, not copied


def _need_arrow(path: Path) -> Any:
    pa = _arrow()
    if pa is None:
        raise ModuleNotFoundError(
            f"{path.name}: Parquet needs pyarrow (pip install 'adaptive-autonomy[io]')",
            name="pyarrow",
        )
    return pa


def _matrix(table: Any, columns: tuple[str, ...]) -> FloatArray:
    """An (N, len(columns)) float64 matrix from an Arrow table's columns, filled one
    column at a time (peak memory: the table and the matrix)."""
    m = np.empty((table.num_rows, len(columns)), dtype=np.float64)
    for j, c in enumerate(columns):
        m[:, j] = table.column(c).to_numpy()
    return m


def _header_ok(path: Path, columns: tuple[str, ...]) -> bool:
    """The CSV's first line names every column once (else the careful reader says
    what is wrong)."""
    try:
        with path.open("rb") as fh:
            first = fh.readline(65536).decode("utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    header = [h.strip() for h in first.strip("\r\n\ufeff").split(",")]
    return all(header.count(c) == 1 for c in columns)


def _read_csv_fast(path: Path, columns: tuple[str, ...]) -> FloatArray | None:
    """The columns of a CSV by pyarrow's engine, or None (no pyarrow, or a file it does
    not take whole: the careful reader then reads it and names the problem)."""
    table = _csv_table_fast(path, columns)
    return None if table is None else _matrix(table, columns)


def _csv_table_fast(path: Path, columns: tuple[str, ...]) -> Any:
    """:func:`_read_csv_fast`'s Arrow table (float64 columns), or None."""
    pa = _arrow()
    if pa is None or not path.is_file() or not _header_ok(path, columns):
        return None
    import pyarrow.csv as pc

    convert = pc.ConvertOptions(
        include_columns=list(columns),
        column_types=dict.fromkeys(columns, pa.float64()),
        null_values=[""],  # an empty cell: a missing value, read as NaN below
        strings_can_be_null=False,
        quoted_strings_can_be_null=False,
    )
    try:
        table = pc.read_csv(path, convert_options=convert)
    except (pa.ArrowException, OSError, UnicodeDecodeError):
        return None
    if table.num_rows == 0:
        return None
    if any(table.column(c).null_count for c in columns):
        import pyarrow.compute as pcomp

        empty = pcomp.is_null(table.column(columns[0]))
        for c in columns[1:]:
            empty = pcomp.and_(empty, pcomp.is_null(table.column(c)))
        if pcomp.any(empty).as_py():  # a row of nothing but commas: the careful reader
            return None  # skips it, as it skips a blank line
        table = nulls_as_nan(table)
    return table


def parquet_table(path: Path, columns: Sequence[str]) -> Any:
    """The named columns of a Parquet file as an Arrow table.

    Raises:
        DataFormatError: for a file that is not Parquet or lacks a column.
        ModuleNotFoundError: without pyarrow (extra ``[io]``).
    """
    pa = _need_arrow(path)
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except (pa.ArrowException, OSError) as e:
        raise DataFormatError(f"{path.name}: not a Parquet file ({e})") from None
    missing = [c for c in columns if c not in schema.names]
    if missing:
        raise DataFormatError(f"{path.name}: missing columns {missing}; it needs {list(columns)}")
    try:
        return pq.read_table(path, columns=list(columns))
    except (pa.ArrowException, OSError) as e:
        raise DataFormatError(f"{path.name}: cannot read it ({e})") from None


def _read_parquet(path: Path, columns: tuple[str, ...]) -> FloatArray:
    return _matrix(_parquet_checked(path, columns), columns)


def _parquet_checked(path: Path, columns: tuple[str, ...]) -> Any:
    """The named columns of a Parquet file as float64, an empty value (null) as NaN, and
    one row at least (else a DataFormatError that says what is wrong)."""
    pa = _need_arrow(path)
    table = parquet_table(path, columns)
    try:
        table = table.cast(pa.schema([(c, pa.float64()) for c in columns]))
    except (pa.ArrowException, ValueError) as e:
        raise DataFormatError(f"cannot read the columns as numbers ({e})") from None
    if table.num_rows == 0:
        raise DataFormatError("no rows")
    return nulls_as_nan(table)


def nulls_as_nan(table: Any) -> Any:
    """An Arrow table (or record batch) of float64 columns with each null as NaN: an
    empty value is a missing one, which the inference rejects sample by sample."""
    if not any(col.null_count for col in table.columns):
        return table
    import pyarrow.compute as pc

    filled = [pc.fill_null(col, math.nan) for col in table.columns]
    return type(table).from_arrays(filled, names=table.column_names)


def samples_table(path: str | Path) -> Any:
    """The samples of a CSV or Parquet file as an Arrow table of float64 columns
    (:data:`SAMPLE_COLUMNS`), read by pyarrow; None when pyarrow is not there or the
    careful reader must read the file (:func:`read_samples` then names the problem).

    Raises:
        DataFormatError: for a Parquet file that is not one, or lacks a column.
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if _arrow() is None:
        return None
    if path.suffix == ".parquet":
        return _parquet_checked(path, SAMPLE_COLUMNS)
    return _csv_table_fast(path, SAMPLE_COLUMNS)


def read_samples(path: str | Path) -> SampleArrays:
    """Read samples: a CSV (header row with :data:`SAMPLE_COLUMNS`, any order, extra
    columns ignored) or a Parquet file (``.parquet``, the same column names). "nan" and
    "inf" are read as such, and an empty value (an empty cell, a null) as NaN; the
    inference rejects those samples.

    Raises:
        DataFormatError: naming the line and column of the first problem.
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
    if path.suffix == ".parquet":
        if not path.exists():
            raise FileNotFoundError(f"no such file: {path}")
        return SampleArrays.from_matrix(_read_parquet(path, SAMPLE_COLUMNS))
    fast = _read_csv_fast(path, SAMPLE_COLUMNS)
    if fast is not None:
        return SampleArrays.from_matrix(fast)
    # Read whole: a bad byte or a malformed row is a clear error, never a traceback.
    reader = csv_rows(read_text(path))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise DataFormatError("the file is empty; expected a header row", line=1) from None
    missing = [c for c in SAMPLE_COLUMNS if c not in header]
    if missing:
        raise DataFormatError(
            f"missing columns {missing}; a samples CSV needs {list(SAMPLE_COLUMNS)}", line=1
        )
    dupes = sorted({h for h in header if header.count(h) > 1 and h in SAMPLE_COLUMNS})
    if dupes:
        raise DataFormatError(f"duplicate columns {dupes}", line=1)
    index = [header.index(c) for c in SAMPLE_COLUMNS]
    rows: list[list[float]] = []
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DataFormatError(f"expected {len(header)} fields, found {len(row)}", line=line_no)
        rows.append(_floats(((c, row[i]) for c, i in zip(SAMPLE_COLUMNS, index, strict=True)),
                            line_no))  # fmt: skip
    if not rows:
        raise DataFormatError("no data rows after the header", line=2)
    return SampleArrays.from_matrix(np.array(rows, dtype=np.float64))


def _floats(cells: Iterable[tuple[str, str]], line: int) -> list[float]:
    """A row's (column, cell) pairs as numbers, an empty cell as NaN.

    Raises:
        DataFormatError: naming the line and column of a cell that is not a number.
    """
    values = []
    for col, text in cells:
        cell = text.strip()
        try:
            values.append(float(cell) if cell else math.nan)
        except ValueError:
            raise DataFormatError(
                f"cannot read {cell!r} as a number", line=line, column=col
            ) from None
    return values


def unit_hints(t: FloatArray, head_pos: FloatArray) -> list[str]:
    """What looks like a unit mistake in samples, as sentences for a warning: times that
    are not seconds (milliseconds or nanoseconds make every window a single sample,
    silently), times out of order, positions that are not metres. ``head_pos`` may be the
    first rows only."""
    hints = []
    ts = t[np.isfinite(t)]
    dt = np.diff(ts)
    gaps = dt[dt > 0.0]
    back = int(np.count_nonzero(dt <= 0.0))
    repeats = int(np.count_nonzero(dt == 0.0))
    if back > max(1, dt.size // 100) and repeats == back:
        least = f"{float(gaps.min()):.3g} s" if gaps.size else "-"
        hints.append(
            f"{repeats} of {t.size} samples repeat the stamp of the one before (the stamps are "
            f"{least} apart at the least: a clock coarser than the samples' rate, or stamps "
            "rounded?): each is dropped (BAD_TIME), as the pipeline drops a duplicate live, "
            "and left out of --label's scores; stamps as fine as the samples keep them all"
        )
    elif back > max(1, dt.size // 100):
        hints.append(
            f"{back} of {t.size} samples do not come after the one before in t (not sorted? "
            "repeated stamps?): each is rejected (BAD_TIME)"
        )
    elif gaps.size:  # (out of order, the gaps say nothing of the unit)
        step = float(np.median(gaps))
        if step > 1.0 or step < 1e-4:
            hints.append(
                f"the samples are a median {step:.3g} apart in t, read as seconds (a tracker "
                "samples every 5 to 50 ms): convert t to seconds if it is in other units"
            )
    norms = np.sqrt(np.sum(head_pos * head_pos, axis=1))
    norms = norms[np.isfinite(norms)]
    if norms.size and float(np.median(norms)) > 20.0:
        hints.append(
            f"the head is a median {float(np.median(norms)):.3g} from the origin, read as "
            "metres: convert millimetres or centimetres to metres"
        )
    return hints


#: The body axes :func:`axis_hints` tries, as ``--forward-axis`` names them.
AXES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")


def axis_hints(
    axis: tuple[float, float, float],
    head_pos: FloatArray,
    head_wxyz: FloatArray,
    proxy_pos: FloatArray,
) -> list[str]:
    """A warning when the head's forward axis looks wrong for this frame: while a person
    works, the hand is in front of the eyes, so the head's forward axis points near the
    proxy (a median 3-4° in the study's operators, 36° in the synthetic session, whose
    head stays on the cup while the hand travels from afar). If the configured ``axis``
    points a median more than 60° away and one of the six body axes within 50°, the
    samples are likely in another convention (three.js and WebXR look along -z, Unity and
    OpenCV cameras along +z): the rays never meet and alpha stays low, silently. The
    arrays may be the first rows only."""
    found = axis_check(axis, head_pos, head_wxyz, proxy_pos)
    if found is None:
        return []
    ours, best, best_deg = found
    fix = {
        "-z": "a WebXR or three.js recording: give --frame threejs, which converts its y-up "
        "world too; else --forward-axis=-z",
        "+z": "a Unity recording: give --frame unity, which converts its left-handed y-up "
        "world too; else (an OpenCV camera) --forward-axis=+z",
    }.get(best, f"give --forward-axis={best}")
    return [
        f"the head's forward axis points a median {ours:.0f}° away from the proxy, and its "
        f"{best} axis {best_deg:.0f}°: while a person works the hand is in front of the "
        f"eyes, so these samples may look along {best} ({fix}; docs/conventions.md). With "
        "the wrong axis the rays do not meet and alpha stays low (and if the hand does "
        "work that far out of view, the recommended preset's attention reads it as "
        "looking away)"
    ]


def _body_axes(wxyz: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Where the body's x, y and z axes point for each unit quaternion (w, x, y, z) of
    ``wxyz``, shape (N, 4): the rotations' columns, each shape (N, 3)."""
    w, x, y, z = wxyz.T
    return (
        np.stack((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)), 1),
        np.stack((2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w)), 1),
        np.stack((2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)), 1),
    )


def axis_check(
    axis: tuple[float, float, float],
    head_pos: FloatArray,
    head_wxyz: FloatArray,
    proxy_pos: FloatArray,
) -> tuple[float, str, float] | None:
    """The test of :func:`axis_hints`: (the configured axis's median angle to the proxy,
    the body axis of :data:`AXES` nearest it, that axis's median angle) [deg] when the
    configured one looks wrong, else None."""
    if head_pos.ndim != 2 or head_pos.shape[0] < 10:
        return None
    d = proxy_pos - head_pos
    dist = np.sqrt(np.sum(d * d, axis=1))
    qn = np.sqrt(np.sum(head_wxyz * head_wxyz, axis=1))
    ok = np.isfinite(dist) & np.isfinite(qn) & (dist > 0.05) & (qn > 0.0)
    if np.count_nonzero(ok) < 10:
        return None
    u = d[ok] / dist[ok, None]
    cols = _body_axes(head_wxyz[ok] / qn[ok, None])
    along = [np.sum(c * u, axis=1) for c in cols]  # cosines of each body axis to the proxy

    def median_deg(cos: FloatArray) -> float:
        return math.degrees(math.acos(min(max(float(np.median(cos)), -1.0), 1.0)))

    ours = median_deg(axis[0] * along[0] + axis[1] * along[1] + axis[2] * along[2])
    tried = {name: median_deg((1.0 if name[0] == "+" else -1.0) * along["xyz".index(name[1])])
             for name in AXES}  # fmt: skip
    best = min(tried, key=tried.__getitem__)
    if ours <= 60.0 or tried[best] >= 50.0:
        return None
    return ours, best, tried[best]


#: The head's tracker noise, [deg a sample], from which :func:`jitter_hints` warns of a
#: gaze lead counted whole (``gaze_lead_noise`` 0, without ``gaze_lead_adapt``): it reads
#: white noise of about this much as turns (docs/method.md, "The lead beyond the
#: tracker's noise"). A headset's is well under 1°.
JITTER_WARN_DEG = 2.0
#: The same with ``gaze_lead_noise`` > 0 (without ``gaze_lead_adapt``): from about this
#: much its jitter outruns twice its running RMS often enough to raise false alarms
#: (benchmarks/independent_traces.py: 3.0 % of focused samples at 4°, 9.4 % at 5°).
JITTER_LEAD_DEG = 4.0
#: The median length of the second difference of 2-D white noise of unit sd per axis:
#: sqrt(6) times the Rayleigh median sqrt(2 ln 2).
_SECOND_DIFF_MEDIAN = math.sqrt(6.0) * math.sqrt(2.0 * math.log(2.0))
#: :func:`head_wander_deg`'s lag [s]: about half the gaze lead's 0.1 s.
WANDER_LAG_S = 0.045
#: From this much wander at that lag [deg, read as :func:`head_jitter_deg` reads white
#: noise], while the jitter from one sample to the next reads at most 1 / ``WANDER_RATIO``
#: of it, :func:`jitter_hints` warns of a tracker that smooths noisy poses, which a gaze
#: lead that does not follow the wander (``gaze_lead_wander``) reads as turns
#: (benchmarks/independent_traces.py: 5° smoothed over 0.1 s reads 2.8° and 1.4°, and 23 %
#: of settled focused samples are below 0.5 with the jitter alone followed; white noise
#: reads the same at either lag, and the study's default operators read 0.5° at most).
WANDER_WARN_DEG = 2.0
WANDER_RATIO = 1.6


def head_jitter_deg(axis: tuple[float, float, float], head_wxyz: FloatArray) -> float:
    """The head tracker's noise, as white noise of this sd per axis a sample, [deg],
    estimated from the second differences of the head's forward direction over its
    consecutive valid poses (a smooth movement adds almost nothing to them; the median
    ignores the turns). NaN for fewer than 12 valid poses."""
    return _second_difference_deg(axis, head_wxyz, None)


def head_wander_deg(
    axis: tuple[float, float, float], t: FloatArray, head_wxyz: FloatArray
) -> float:
    """:func:`head_jitter_deg` with the second differences taken :data:`WANDER_LAG_S`
    apart (in samples, at the median step of ``t``, at least one) instead of one sample:
    white noise reads the same at either lag, but noise that a tracker has smoothed reads
    more here, as it wanders over that time while each sample is near the last. NaN for
    too few valid poses or no increasing times."""
    return _second_difference_deg(axis, head_wxyz, t)


def _second_difference_deg(
    axis: tuple[float, float, float], head_wxyz: FloatArray, t: FloatArray | None
) -> float:
    """The median second difference of the head's forward direction over its valid
    poses, as white noise of this sd a sample would give it [deg]: one sample apart, or
    with times ``t``, :data:`WANDER_LAG_S` apart."""
    q = np.asarray(head_wxyz, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        return math.nan
    qn = np.sqrt(np.sum(q * q, axis=1))
    keep = np.isfinite(qn) & (qn > 0.0)  # the poses a tracker gave, in their order
    lag = 1
    if t is not None:
        ts = np.asarray(t, dtype=np.float64)
        if ts.shape != (q.shape[0],):
            return math.nan
        steps = np.diff(ts[keep])
        steps = steps[np.isfinite(steps) & (steps > 0.0)]
        if steps.size == 0:
            return math.nan
        lag = max(1, round(WANDER_LAG_S / float(np.median(steps))))
    if np.count_nonzero(keep) < 10 + 2 * lag:
        return math.nan
    cx, cy, cz = _body_axes(q[keep] / qn[keep, None])
    v = axis[0] * cx + axis[1] * cy + axis[2] * cz  # R(q) applied to the axis
    d2 = v[2 * lag :] - 2.0 * v[lag:-lag] + v[: -2 * lag]
    size = np.sqrt(np.sum(d2 * d2, axis=1))
    return math.degrees(float(np.median(size)) / _SECOND_DIFF_MEDIAN)


def jitter_fix(config: Any, sd: float) -> str | None:
    """What to give for a head whose direction jitters by ``sd`` [deg a sample] under
    ``config`` (an InferenceConfig), as option names and values; None when its gaze lead
    (if any) copes with that much (``gaze_lead_adapt`` follows the jitter itself), or
    ``sd`` is NaN (too few poses to tell)."""
    if not _has_lead(config):
        return None
    if config.gaze_lead_adapt:
        return None
    if config.gaze_lead_noise <= 0.0:
        return "gaze_lead_adapt=true" if sd >= JITTER_WARN_DEG else None
    return "gaze_lead_gain=0" if sd >= JITTER_LEAD_DEG else None


def wander_fix(config: Any, sd: float, wander: float) -> str | None:
    """What to give for a head whose direction jitters by ``sd`` from one sample to the
    next but wanders by ``wander`` over :data:`WANDER_LAG_S` (:func:`head_wander_deg`),
    [deg], under ``config``, when the wander is :data:`WANDER_WARN_DEG` or more and
    :data:`WANDER_RATIO` times the jitter (a tracker that smooths noisy poses, which a
    lead that follows the jitter alone, or counts it beyond its noise, reads as turns):
    ``gaze_lead_wander=true`` where the lead follows the jitter
    (``gaze_lead_adapt``) but not the wander, ``gaze_lead_adapt=true`` where the lead is
    fixed and ``gaze_lead_wander`` is on, else no lead. None where the lead follows the
    wander already (the recommended preset), there is no lead, or for NaN."""
    if not _has_lead(config):
        return None
    if not (wander >= WANDER_WARN_DEG and wander >= WANDER_RATIO * sd):
        return None
    if config.gaze_lead_adapt:
        return None if config.gaze_lead_wander else "gaze_lead_wander=true"
    return "gaze_lead_adapt=true" if config.gaze_lead_wander else "gaze_lead_gain=0"


def _has_lead(config: Any) -> bool:
    return not (
        config.confidence == "thesis" or config.gaze_lead_s <= 0.0 or config.gaze_lead_gain <= 0.0
    )


class LeadNoise(NamedTuple):
    """A head whose tracker noise is more than the gaze lead copes with
    (:func:`lead_noise`)."""

    fix: str  # the option to give, as name=value
    what: str  # what the head does, in words
    smoothed: bool  # a smoothing tracker's wander (else white jitter)


def lead_noise(config: Any, head_wxyz: FloatArray, t: FloatArray | None = None) -> LeadNoise | None:
    """When a head's tracker noise is more than ``config``'s gaze lead copes with: white
    jitter (:func:`jitter_fix`), or with times ``t`` also a smoothed tracker's wander
    (:func:`wander_fix`); None when the lead copes, or there are too few poses to tell."""
    sd = head_jitter_deg(config.axis, head_wxyz)
    fix = jitter_fix(config, sd)
    if fix is not None:
        return LeadNoise(fix, (
            f"the head's direction jitters by about {sd:.1f}° a sample (white tracker noise, "
            "from its second differences; a headset's is well under 1°)"
        ), False)  # fmt: skip
    if t is None:
        return None
    wander = head_wander_deg(config.axis, t, head_wxyz)
    fix = wander_fix(config, sd, wander)
    if fix is None:
        return None
    return LeadNoise(fix, (
        f"the head's direction wanders by about {wander:.1f}° over "
        f"{1000.0 * WANDER_LAG_S:.0f} ms though it jitters by only {sd:.1f}° a sample (a "
        "tracker that smooths noisy poses, as a camera's head-pose filter does; a headset's "
        "noise is well under 1°)"
    ), True)  # fmt: skip


def jitter_hints(config: Any, head_wxyz: FloatArray, t: FloatArray | None = None) -> list[str]:
    """A warning when the head's poses jitter enough that the configured gaze lead reads
    the jitter as turns away (false alarms: the arm slows while the operator works):
    :data:`JITTER_WARN_DEG` with the lead counted whole, :data:`JITTER_LEAD_DEG` beyond
    the tracker's noise; with the times ``t``, also when they wander as a smoothing
    tracker's do (:func:`wander_fix`). ``config`` is an InferenceConfig; ``head_wxyz``
    (and ``t``) may be the first rows only."""
    found = lead_noise(config, head_wxyz, t)
    if found is None:
        return []
    if found.smoothed:
        why = "the gaze lead reads that wandering as the start of turns away"
        tail = ""
    elif config.gaze_lead_noise <= 0.0:
        why = (
            f"the gaze lead reads jitter of {JITTER_WARN_DEG:g}° and more as the start of "
            "turns away"
        )
        tail = ", or smooth the head's poses before they come in"
    else:
        why = (
            f"even counted beyond twice its own noise (gaze_lead_noise), the gaze lead reads "
            f"jitter of {JITTER_LEAD_DEG:g}° and more as the start of turns away"
        )
        tail = ", or smooth the head's poses before they come in"
    cost = " (no lead: alpha falls about 70 ms later)" if found.fix == "gaze_lead_gain=0" else ""
    return [
        f"{found.what}: {why}, and alpha falls while the operator works. For such a tracker "
        f"give --option {found.fix}{cost} (docs/method.md, \"The lead beyond the tracker's "
        f'noise"){tail}'
    ]


class AxisWatch:
    """:func:`axis_check` for a live stream (the inference node): keeps the first ``n``
    pairs' head and proxy poses, as seven floats each (position, then w, x, y, z), and at
    the ``n``-th gives its warning once, if any; then it keeps nothing (``done``)."""

    def __init__(self, axis: tuple[float, float, float], n: int = 90):
        self.axis, self.n = axis, n
        self.done = False
        self._rows: list[tuple[float, ...]] = []

    def add(self, head: Sequence[float], proxy: Sequence[float]) -> str | None:
        """Take one pair; the warning when it is the ``n``-th and the axis looks wrong."""
        if self.done:
            return None
        self._rows.append((*head[:7], *proxy[:3]))
        if len(self._rows) < self.n:
            return None
        m = np.array(self._rows, dtype=np.float64)
        self.done, self._rows = True, []
        found = axis_check(self.axis, m[:, 0:3], m[:, 3:7], m[:, 7:10])
        if found is None:
            return None
        ours, best, best_deg = found
        return (
            f"over the first {self.n} samples the head's forward axis points a median "
            f"{ours:.0f}° away from the proxy, and its {best} axis {best_deg:.0f}°: the rig "
            f"may send poses that look along {best} (WebXR and three.js look along -z, Unity "
            f"along +z), and with the wrong axis alpha stays low. Convert them at the rig "
            f"(docs/conventions.md), or set the node's forward_axis to {best}"
        )


class JitterWatch:
    """:func:`lead_noise` for a live stream (the inference node): keeps the first ``n``
    head quaternions (w, x, y, z) and their stamps, and at the ``n``-th gives its warning
    once, if the head jitters (or wanders) more than ``config``'s gaze lead copes with;
    then it keeps nothing (``done``)."""

    def __init__(self, config: Any, n: int = 180):
        self.config, self.n = config, n
        self.done = False
        self._rows: list[tuple[float, ...]] = []
        self._t: list[float] = []

    def add(self, head: Sequence[float], t: float | None = None) -> str | None:
        """Take one head pose (position, then w, x, y, z) and its stamp [s] (None: its
        jitter only); the warning when it is the ``n``-th and the head's noise is more
        than the lead copes with."""
        if self.done:
            return None
        self._rows.append(tuple(head[3:7]))
        self._t.append(math.nan if t is None else float(t))
        if len(self._rows) < self.n:
            return None
        q = np.array(self._rows, dtype=np.float64)
        ts = np.array(self._t, dtype=np.float64)
        self.done, self._rows, self._t = True, [], []
        found = lead_noise(self.config, q, None if np.isnan(ts).any() else ts)
        if found is None:
            return None
        give = f"the node the inference option {found.fix}"
        advice = (
            f"Give {give}"
            if found.smoothed
            else f"Smooth the head's poses at the rig, or give {give}"
        )
        return (
            f"over the first {self.n} samples {found.what}, which the gaze lead reads as the "
            f"start of turns away: alpha falls while the operator works. {advice} "
            '(docs/method.md, "The lead beyond the tracker\'s noise")'
        )


def write_samples(path: str | Path, samples: SampleArrays) -> None:
    """Write samples with :data:`SAMPLE_COLUMNS`: CSV, or Parquet for a ``.parquet``
    path; floats round-trip exactly."""
    _write_matrix(path, SAMPLE_COLUMNS, samples.to_matrix(), [])


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else str(float(x))


def _write_matrix(
    path: str | Path,
    header: tuple[str, ...],
    floats: FloatArray,
    extra: list[list[str]],
    progress: Callable[[int, int], None] | None = None,
) -> None:
    path = Path(path)
    if path.suffix == ".parquet" or _arrow() is not None:
        _write_arrow(path, header, floats, extra, progress)
        return
    n = floats.shape[0]
    with path.open("w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for i in range(n):
            cells = [_fmt(v) for v in floats[i].tolist()]
            if extra:
                cells.extend(col[i] for col in extra)
            fh.write(",".join(cells) + "\n")
            if progress is not None and (i + 1) % 65536 == 0:
                progress(i + 1, n)
    if progress is not None:
        progress(n, n)


def _write_arrow(
    path: Path,
    header: tuple[str, ...],
    floats: FloatArray,
    extra: list[Any],
    progress: Callable[[int, int], None] | None,
) -> None:
    """Parquet for a ``.parquet`` path, else CSV by pyarrow's writer (shortest
    round-trip floats; the header as the careful writer writes it)."""
    pa = _need_arrow(path)
    n = floats.shape[0]
    k = floats.shape[1]
    cols: list[Any] = [floats[:, j] for j in range(k)] + list(extra)
    table = pa.table(dict(zip(header, cols, strict=True)))
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:

        def part(start: int) -> Any:  # formatted without the GIL: one per core
            return csv_body(table.slice(start, CSV_CHUNK_ROWS))

        starts = list(range(0, n, CSV_CHUNK_ROWS))
        workers = max(1, min(os.cpu_count() or 1, 8))
        with path.open("wb") as fh, ThreadPoolExecutor(workers) as pool:
            fh.write((",".join(header) + "\n").encode())
            for k in range(0, len(starts), 2 * workers):  # a few chunks in memory at once
                for chunk in pool.map(part, starts[k : k + 2 * workers]):
                    fh.write(chunk)
    if progress is not None:
        progress(n, n)


def status_text(status: int) -> str:
    """ "OK" or the flag names joined by "|", e.g. "BEHIND_HEAD|BEHIND_PROXY"."""
    if status == 0:
        return "OK"
    return "|".join(f.name for f in Status if f.value and status & f.value and f.name)


def write_estimates(
    path: str | Path,
    est: BatchEstimate,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write per-sample estimates as CSV with :data:`ESTIMATE_COLUMNS`."""
    floats = np.column_stack(
        [
            est.t,
            est.point,
            est.distance,
            est.target,
            est.sigma_n,
            est.alpha,
            est.rubber,
            est.rubber_wxyz,
        ]
    )
    codes, inverse = np.unique(est.status, return_inverse=True)
    names = np.array([status_text(int(s)) for s in codes], dtype=object)
    if Path(path).suffix == ".parquet" or _arrow() is not None:
        extra: list[Any] = [
            np.asarray(est.window_count, dtype=np.int64),
            np.asarray(est.status, dtype=np.int64),
            names[inverse.reshape(-1)].tolist(),
        ]
        _write_matrix(path, ESTIMATE_COLUMNS, floats, extra, progress)
        return
    count = [str(int(c)) for c in est.window_count.tolist()]
    status = [str(int(s)) for s in est.status.tolist()]
    text = [str(x) for x in names[inverse.reshape(-1)]]
    _write_matrix(path, ESTIMATE_COLUMNS, floats, [count, status, text], progress)


def read_estimates(path: str | Path) -> dict[str, npt.NDArray]:
    """Read an estimates CSV or Parquet file back into arrays, one per column
    (status_text as str)."""
    if Path(path).suffix == ".parquet":
        pa = _need_arrow(Path(path))
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as e:
            raise DataFormatError(f"not a Parquet file ({e})") from None
        return {
            c: np.asarray(table.column(c).to_pylist(), dtype=str)
            if c == "status_text"
            else table.column(c).to_numpy()
            for c in table.column_names
        }
    header, rows = csv_dicts(read_text(path))
    cols: dict[str, list[str]] = {c: [] for c in header}
    lines: list[int] = []
    for line, row in rows:
        lines.append(line)
        for k, v in row.items():
            cols[k].append(v)
    out: dict[str, npt.NDArray] = {}
    for k, cells in cols.items():
        if k == "status_text":
            out[k] = np.array(cells, dtype=str)
            continue
        kind = int if k in ("status", "window_count") else float
        values = []
        for line, x in zip(lines, cells, strict=True):
            try:
                values.append(kind(x))
            except ValueError:
                msg = f"cannot read {x!r} as a number"
                raise DataFormatError(msg, line=line, column=k) from None
        out[k] = np.array(values, dtype=np.int64 if kind is int else np.float64)
    return out


_TRUE = {"1", "1.0", "true", "yes"}
_FALSE = {"0", "0.0", "false", "no"}


def read_label(path: str | Path, column: str) -> npt.NDArray[np.bool_]:
    """One 0/1 column of a samples CSV or Parquet file (a label such as "distracted":
    1, true or yes; 0, false or no), one value per row.

    Raises:
        DataFormatError: naming the column, or the line of a value that is not 0 or 1.
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.suffix == ".parquet":
        pa = _need_arrow(path)
        import pyarrow.parquet as pq

        try:
            names = pq.read_schema(path).names
        except (pa.ArrowException, OSError) as e:
            raise DataFormatError(f"not a Parquet file ({e})") from None
        if column not in names:
            raise DataFormatError(f"no column {column!r} for the label; columns: {names}")
        cells = [
            str(v).lower() for v in pq.read_table(path, columns=[column]).column(0).to_pylist()
        ]
        lines = range(1, len(cells) + 1)
    else:
        header, rows = csv_dicts(read_text(path))
        if column not in header:
            raise DataFormatError(f"no column {column!r} for the label; columns: {header}")
        got = [(line, row[column].strip().lower()) for line, row in rows]
        lines, cells = [g[0] for g in got], [g[1] for g in got]  # type: ignore[assignment]
    out = np.zeros(len(cells), dtype=bool)
    for i, (line, cell) in enumerate(zip(lines, cells, strict=True)):
        if cell in _TRUE:
            out[i] = True
        elif cell not in _FALSE:
            value = _number(cell)  # written as floats: 0.000000, 1e0
            if value not in (0.0, 1.0):
                raise DataFormatError(f"label {cell!r} is not 0 or 1", line=line, column=column)
            out[i] = value == 1.0
    return out


def read_gripper(path: str | Path) -> FloatArray | None:
    """The gripper's positions of a samples CSV or Parquet file (:data:`GRIPPER_COLUMNS`),
    shape (N, 3), a row per sample (the rows :func:`read_samples` reads); None when the
    file has none of the columns. An empty value or "nan" is a position not known then
    (``gaze_gripper`` scores that sample on the hand's work alone).

    Raises:
        DataFormatError: for a file with some of the columns and not all, or a value
            that is not a number (naming its line and column).
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    cols = GRIPPER_COLUMNS
    if path.suffix == ".parquet":
        pa = _need_arrow(path)
        import pyarrow.parquet as pq

        try:
            names = list(pq.read_schema(path).names)
        except (pa.ArrowException, OSError) as e:
            raise DataFormatError(f"not a Parquet file ({e})") from None
    else:
        try:
            with path.open("rb") as fh:
                first = fh.readline(65536).decode("utf-8")
        except UnicodeDecodeError:
            first = ""  # (the samples' reader names the problem)
        names = [h.strip() for h in first.strip("\r\n\ufeff").split(",")]
    have = [c for c in cols if c in names]
    if not have:
        return None
    if len(have) < len(cols):
        missing = [c for c in cols if c not in names]
        raise DataFormatError(
            f"the gripper's position needs all of {list(cols)}; missing {missing}", line=1
        )
    if path.suffix == ".parquet":
        return _read_parquet(path, cols)
    # pyarrow's reader, as for the samples: it skips the same blank lines, and a row
    # whose gripper cells are all empty sends both to the careful reader below.
    fast = _read_csv_fast(path, cols)
    if fast is not None:
        return fast
    _, rows = csv_dicts(read_text(path))
    out: list[list[float]] = []
    for line, row in rows:
        if all(not cell.strip() for cell in row.values()):
            continue  # a blank row: the samples' reader skips it too
        out.append(_floats(((c, row[c]) for c in cols), line))
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def _number(cell: str) -> float | None:
    """The number a label's cell writes, or None for one that is not a number."""
    try:
        return float(cell)
    except ValueError:
        return None
