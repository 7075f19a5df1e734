"""``aa infer`` over a samples file: read by pyarrow, inferred chunk by chunk by the
compiled engine (:mod:`~.batch_chunks`, the numbers of one call over the whole file),
each chunk's estimates formatted on another core while the next is inferred, and
written in order. Memory stays near the input table's size, whatever the file's length;
without pyarrow or numba, or for a file pyarrow does not take whole, the whole-array
path (:func:`~.samples_io.read_samples`, :func:`~.batch.infer_batch`,
:func:`~.samples_io.write_estimates`) does the same job.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .attention import SURFACE_FADE_M
from .batch import AUTO_COMPILED_MIN, BatchEstimate, compiled_available, infer_batch
from .config import InferenceConfig
from .errors import ConfigError, DataFormatError
from .samples_io import (
    ESTIMATE_COLUMNS,
    GRIPPER_COLUMNS,
    SAMPLE_COLUMNS,
    SampleArrays,
    axis_hints,
    csv_body,
    jitter_hints,
    nulls_as_nan,
    read_gripper,
    read_samples,
    samples_table,
    status_text,
    unit_hints,
    write_estimates,
)
from .status import REJECTED, Status

FloatArray = npt.NDArray[np.float64]

#: Rows per chunk: small enough that a chunk's estimates and its text are a few tens of
#: megabytes, large enough that each kernel call is worth making.
CHUNK_ROWS = 32768


@dataclass(frozen=True)
class InferSummary:
    """What :func:`infer_file` did: the samples, how many were rejected, mean alpha, and
    whether it went chunk by chunk."""

    samples: int
    rejected: int
    mean_alpha: float
    chunked: bool
    hints: tuple[str, ...] = ()
    #: The rejected samples by reason: (head, proxy, time), a sample counted for each of
    #: its reasons.
    rejected_by: tuple[int, int, int] = (0, 0, 0)


def rejected_by(status: Any) -> tuple[int, int, int]:
    """How many of these statuses reject their sample for its head, for its proxy and for
    its time (``Status.INVALID_HEAD``, ``INVALID_PROXY``, ``BAD_TIME``)."""
    st = np.asarray(status)
    return tuple(  # type: ignore[return-value]
        int(np.count_nonzero(st & int(flag)))
        for flag in (Status.INVALID_HEAD, Status.INVALID_PROXY, Status.BAD_TIME)
    )


def rejected_text(counts: tuple[int, int, int]) -> str:
    """The reasons of :func:`rejected_by` in words, "" when none: what a user checks."""
    head, proxy, time = counts
    why = [
        *([f"{head} for the head"] if head else []),
        *([f"{proxy} for the proxy"] if proxy else []),
        *([f"{time} for their time"] if time else []),
    ]
    if not why:
        return ""
    text = " (" + ", ".join(why)
    if head or proxy:
        text += "; a pose is rejected for a position or quaternion that is not finite, or a "
        text += "zero quaternion"
    return text + ")"


def surface_hints(config: InferenceConfig, target_z: FloatArray, status: Any) -> list[str]:
    """A warning when most accepted samples' inferred target lies under ``surface_z``
    by more than the fade (docs/method.md, "Above the surface"): the pull toward them is
    gone, which in a frame whose table is not at that height is a silent loss, not the
    option's intent."""
    if config.surface_z is None:
        return []
    z = target_z[(np.asarray(status) & REJECTED) == 0]
    z = z[np.isfinite(z)]
    if z.size < 10:
        return []
    deep = float(np.count_nonzero(z < config.surface_z - SURFACE_FADE_M)) / z.size
    if deep <= 0.5:
        return []
    return [
        f"{100 * deep:.0f} % of the inferred targets lie more than {SURFACE_FADE_M:g} m under "
        f"surface_z = {config.surface_z:g} (a median z of {float(np.median(z)):.3g}), so the "
        'rubber target does not pull toward them (docs/method.md, "Above the surface"); '
        "if this frame's table is not at that height, give --option surface_z=ITS_HEIGHT, "
        "or surface_z=null for none"
    ]


def wants_gripper(config: InferenceConfig) -> bool:
    """Whether the inference reads the gripper's position (``gaze_gripper`` with the
    gaze's confidence)."""
    return bool(config.gaze_gripper and config.attention.gaze)


def gripper_hints(config: InferenceConfig, found: bool = False) -> list[str]:
    """With ``gaze_gripper`` set and no gripper columns in the samples file (``found``
    False), say that the option does nothing here, rather than let it look on."""
    if found or not wants_gripper(config):
        return []
    return [
        "gaze_gripper needs the robot's gripper position, and this samples file has no "
        f"{', '.join(GRIPPER_COLUMNS)} columns: the head is scored on the hand's work alone "
        "here (add the columns, or give a bag, whose /sim_ros_interface/GripperPose is read)"
    ]


def _gripper(source: Path, config: InferenceConfig, frame: str, n: int) -> FloatArray | None:
    """The file's gripper positions in our frame when the inference reads them, or None
    (none asked for, or the file has none)."""
    if not wants_gripper(config):
        return None
    from .frames import convert_positions

    gp = read_gripper(source)
    if gp is None:
        return None
    if gp.shape[0] != n:
        raise DataFormatError(f"the gripper's columns have {gp.shape[0]} rows, the samples {n}")
    return convert_positions(frame, gp)


def infer_file(
    source: str | Path,
    output: str | Path,
    config: InferenceConfig,
    engine: str = "auto",
    progress: Callable[[int, int], None] | None = None,
    frame: str = "ros",
) -> InferSummary:
    """Infer every sample of a CSV or Parquet file and write the estimates (CSV, or
    Parquet for a ``.parquet`` output). ``frame`` names the convention the file's poses
    are in (:data:`~.frames.FRAMES`: "ros", ours, or "threejs" or "unity"): they are
    converted into ours as they are read.

    Raises:
        DataFormatError: naming the line and column of a bad input file.
        FileNotFoundError: if the input does not exist.
        ConfigError: for an unknown engine, or "compiled" without numba.
    """
    from .frames import FRAMES

    if frame not in FRAMES:
        raise ConfigError(f"unknown frame {frame!r}; frames: {list(FRAMES)}")
    source, output = Path(source), Path(output)
    table = None
    if engine in ("auto", "compiled") and compiled_available():
        if source.suffix == ".parquet" and source.exists():
            streamed = _parquet_source(source)  # read a row group at a time
            if streamed is not None and (
                engine == "compiled" or streamed[0].shape[0] >= AUTO_COMPILED_MIN
            ):
                gp = _gripper(source, config, frame, streamed[0].shape[0])
                return _chunked(*streamed, output, config, progress, frame, gp)
        table = samples_table(source)
    if table is not None and (engine == "compiled" or table.num_rows >= AUTO_COMPILED_MIN):
        t = table.column("t").to_numpy()
        batches = table.to_batches()
        del table  # the batches hold the data now, and go as they are read
        gp = _gripper(source, config, frame, t.shape[0])
        return _chunked(t, _popping(batches), output, config, progress, frame, gp)
    if table is not None:  # a short file and engine "auto": numpy, as infer_batch chooses
        from .samples_io import _matrix

        s = SampleArrays.from_matrix(_matrix(table, SAMPLE_COLUMNS))
    else:
        s = read_samples(source)
    if frame != "ros":
        from .frames import convert_poses

        head_pos, head_wxyz = convert_poses(frame, s.head_pos, s.head_wxyz)
        proxy_pos, proxy_wxyz = convert_poses(frame, s.proxy_pos, s.proxy_wxyz)
        s = SampleArrays(s.t, head_pos, head_wxyz, proxy_pos, proxy_wxyz)
    gp = _gripper(source, config, frame, len(s))
    est = infer_batch(
        s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz, config=config, engine=engine,
        gripper_pos=gp,
    )  # fmt: skip
    write_estimates(output, est, progress)
    rejected = int(np.count_nonzero(est.status & REJECTED))
    hints = (
        *unit_hints(s.t, s.head_pos),
        *axis_hints(config.axis, s.head_pos, s.head_wxyz, s.proxy_pos),
        *jitter_hints(config, s.head_wxyz, s.t),
        *surface_hints(config, est.target[:, 2], est.status),
        *gripper_hints(config, gp is not None),
    )
    return InferSummary(
        len(est), rejected, float(est.alpha.mean()) if len(est) else 0.0, False, hints,
        rejected_by(est.status),
    )  # fmt: skip


def _chunks(
    batches: Iterator[Any],
) -> Iterator[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """(head_pos, head_wxyz, proxy_pos, proxy_wxyz) of consecutive rows, CHUNK_ROWS at a
    time across record batches (a CSV's are small); each batch is let go once read."""
    groups = [SAMPLE_COLUMNS[1:4], SAMPLE_COLUMNS[4:8], SAMPLE_COLUMNS[8:11], SAMPLE_COLUMNS[11:15]]
    spans: list[tuple[Any, int, int]] = []  # (batch, first row, end row) of the next chunk
    rows = 0
    for batch in batches:
        a = 0
        while a < batch.num_rows:
            b = min(batch.num_rows, a + CHUNK_ROWS - rows)
            spans.append((batch, a, b))
            rows += b - a
            a = b
            if rows == CHUNK_ROWS:
                yield _fill(spans, rows, groups)
                spans, rows = [], 0
        del batch
    if spans:
        yield _fill(spans, rows, groups)


def _popping(items: list[Any]) -> Iterator[Any]:
    """The items in order, each let go of by the list as it is taken."""
    while items:
        yield items.pop(0)


def _fill(
    spans: list[tuple[Any, int, int]], rows: int, groups: list[tuple[str, ...]]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    out = [np.empty((rows, len(g))) for g in groups]
    at = 0
    for batch, a, b in spans:
        for arr, names in zip(out, groups, strict=True):
            for j, c in enumerate(names):
                arr[at : at + b - a, j] = batch.column(c).to_numpy()[a:b]
        at += b - a
    return out[0], out[1], out[2], out[3]


def _chunked(
    t: FloatArray,
    batches: Iterator[Any],
    output: Path,
    config: InferenceConfig,
    progress: Callable[[int, int], None] | None,
    frame: str = "ros",
    gripper_pos: FloatArray | None = None,
) -> InferSummary:
    """The inference chunk by chunk, given the whole ``t`` column and the other columns
    as record batches (their poses in ``frame``'s convention), and the gripper's
    positions whole (in ours; None: not known)."""
    from .batch_chunks import infer_chunks
    from .frames import convert_poses

    n = t.shape[0]
    writer = _EstimatesWriter(output)
    rejected, alpha_sum, done = 0, 0.0, 0
    why = [0, 0, 0]
    hints: list[str] = []

    def first_checked(
        chunks: Iterator[tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
    ) -> Iterator[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
        for i, raw in enumerate(chunks):
            chunk = (*convert_poses(frame, raw[0], raw[1]), *convert_poses(frame, raw[2], raw[3]))
            if i == 0:  # the times whole, the positions of the first chunk
                hints.extend(gripper_hints(config, gripper_pos is not None))
                hints.extend(unit_hints(t, chunk[0]))
                hints.extend(axis_hints(config.axis, chunk[0], chunk[1], chunk[2]))
                hints.extend(jitter_hints(config, chunk[1], t[: chunk[1].shape[0]]))
            yield chunk

    try:
        for est in infer_chunks(config, t, first_checked(_chunks(batches)), gripper_pos):
            if done == 0:
                hints.extend(surface_hints(config, est.target[:, 2], est.status))
            rejected += int(np.count_nonzero(est.status & REJECTED))
            why = [a + b for a, b in zip(why, rejected_by(est.status), strict=True)]
            alpha_sum += float(est.alpha.sum())
            writer.add(est)
            done += len(est)
            if progress is not None:
                progress(done, n)
    finally:
        writer.close()
    return InferSummary(
        n, rejected, alpha_sum / n if n else 0.0, True, tuple(hints), (why[0], why[1], why[2])
    )


def _parquet_source(path: Path) -> tuple[FloatArray, Iterator[Any]] | None:
    """A Parquet file's ``t`` column, and its other sample columns as record batches
    read one at a time; None when the file's columns are not plain numbers (the whole
    reader then says what is wrong)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
    except (pa.ArrowException, OSError):
        return None
    names = pf.schema_arrow.names
    if any(c not in names for c in SAMPLE_COLUMNS) or pf.metadata.num_rows == 0:
        return None
    if any(not pa.types.is_floating(pf.schema_arrow.field(c).type) for c in SAMPLE_COLUMNS):
        return None
    t = pf.read(columns=["t"]).column("t")
    if t.null_count:
        return None
    rest = list(SAMPLE_COLUMNS[1:])

    def batches() -> Iterator[Any]:
        for b in pf.iter_batches(batch_size=CHUNK_ROWS, columns=rest):
            yield nulls_as_nan(b.cast(pa.schema([(c, pa.float64()) for c in rest])))

    return t.cast(pa.float64()).to_numpy(), batches()


class _EstimatesWriter:
    """Writes chunks of estimates in order: CSV (each chunk formatted by
    :func:`~.samples_io.csv_body` on a worker thread, a few at once, while the next chunk
    is inferred) or Parquet (a row
    group per chunk). The same columns and text as :func:`~.samples_io.write_estimates`."""

    def __init__(self, path: Path):
        import pyarrow as pa

        self.pa, self.path = pa, path
        self.parquet = path.suffix == ".parquet"
        self._writer: Any = None
        self._pool: ThreadPoolExecutor | None = None
        # One thread writes the chunks to the file in order, so that neither the
        # inference nor the formatting waits on the disk.
        self._disk = ThreadPoolExecutor(1)
        self._written: deque[Future[None]] = deque()
        if self.parquet:
            return
        self._fh = path.open("wb")
        self._fh.write((",".join(ESTIMATE_COLUMNS) + "\n").encode())
        self._pool = ThreadPoolExecutor(max(1, min(os.cpu_count() or 1, 4)))

    def _table(self, est: BatchEstimate) -> Any:
        pa = self.pa
        c = np.ascontiguousarray
        floats = [
            est.t, *est.point.T, est.distance, *est.target.T, est.sigma_n, est.alpha,
            *est.rubber.T, *est.rubber_wxyz.T,
        ]  # fmt: skip
        codes, inverse = np.unique(est.status, return_inverse=True)
        names = pa.array([status_text(int(s)) for s in codes])
        import pyarrow.compute as pc

        arrays = [pa.array(c(v, dtype=np.float64)) for v in floats]
        arrays += [
            pa.array(np.asarray(est.window_count, dtype=np.int64)),
            pa.array(np.asarray(est.status, dtype=np.int64)),
            pc.take(names, pa.array(inverse.reshape(-1))),
        ]
        return pa.table(dict(zip(ESTIMATE_COLUMNS, arrays, strict=True)))

    def add(self, est: BatchEstimate) -> None:
        table = self._table(est)
        if self.parquet:  # a row group per chunk, written by the disk thread
            self._written.append(self._disk.submit(self._write_group, table))
        else:
            assert self._pool is not None
            text = self._pool.submit(csv_body, table)
            self._written.append(self._disk.submit(self._write, text))
        while len(self._written) > 2:  # a few chunks' text in memory at once
            self._written.popleft().result()

    def _write(self, text: Future[Any]) -> None:
        self._fh.write(text.result())

    def _write_group(self, table: Any) -> None:
        if self._writer is None:
            import pyarrow.parquet as pq

            # Dictionary encoding only where it pays: the status names (a float column's
            # dictionary is built and dropped again in every row group, at a cost).
            self._writer = pq.ParquetWriter(self.path, table.schema, use_dictionary=["status_text"])
        self._writer.write_table(table)

    def close(self) -> None:
        try:
            while self._written:
                self._written.popleft().result()
        finally:
            self._disk.shutdown(wait=True)
            if self.parquet:
                if self._writer is not None:
                    self._writer.close()
            else:
                self._fh.close()
            if self._pool is not None:
                self._pool.shutdown(wait=True)
