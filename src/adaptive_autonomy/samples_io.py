"""Reading operator samples from CSV and writing estimates to CSV."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .batch import BatchEstimate
from .errors import DataFormatError
from .status import Status
from .textfiles import csv_dicts, csv_rows, read_text

FloatArray = npt.NDArray[np.float64]

#: The columns of a samples CSV, in order. Quaternions are (w, x, y, z).
SAMPLE_COLUMNS: tuple[str, ...] = (
    "t",
    *(f"head_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")),
    *(f"proxy_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")),
)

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


def read_samples(path: str | Path) -> SampleArrays:
    """Read a samples CSV (header row with :data:`SAMPLE_COLUMNS`, any order, extra
    columns ignored). "nan" and "inf" are read as such; the inference rejects them.

    Raises:
        DataFormatError: naming the line and column of the first problem.
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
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
        values = []
        for col, i in zip(SAMPLE_COLUMNS, index, strict=True):
            cell = row[i].strip()
            try:
                values.append(float(cell))
            except ValueError:
                raise DataFormatError(
                    f"cannot read {cell!r} as a number", line=line_no, column=col
                ) from None
        rows.append(values)
    if not rows:
        raise DataFormatError("no data rows after the header", line=2)
    return SampleArrays.from_matrix(np.array(rows, dtype=np.float64))


def write_samples(path: str | Path, samples: SampleArrays) -> None:
    """Write samples as CSV with :data:`SAMPLE_COLUMNS`, floats round-tripping exactly."""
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
    n = floats.shape[0]
    with Path(path).open("w", newline="") as fh:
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
    names = {int(s): status_text(int(s)) for s in np.unique(est.status)}
    count = [str(int(c)) for c in est.window_count.tolist()]
    status = [str(int(s)) for s in est.status.tolist()]
    text = [names[int(s)] for s in est.status.tolist()]
    _write_matrix(path, ESTIMATE_COLUMNS, floats, [count, status, text], progress)


def read_estimates(path: str | Path) -> dict[str, npt.NDArray]:
    """Read an estimates CSV back into arrays, one per column (status_text as str)."""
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
