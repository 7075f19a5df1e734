"""Recording to ROS 2 bags in MCAP (extra ``[record]``: rosbags, mcap).

A bag is a folder with ``metadata.yaml`` and one ``.mcap`` file, as rosbag2 writes it:
ROS 2 tools, rosbags and the ``mcap`` package open it. The MCAP is written in chunks and
flushed to disk at least once a second of message time, so a process killed with SIGKILL
leaves a file that the ``mcap`` package reads up to its last second (``read_messages``
here reads such a file too). ``metadata.yaml`` is rewritten at every flush.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from ..errors import ConfigError, DataFormatError
from ..geometry import Pose
from . import topics
from .messages import float_to_msg, pose_to_msg, typestore
from .topics import topic

#: Flush a chunk to disk at least this often, in message time [s].
FLUSH_EVERY_S = 0.5


class BagRecorder:
    """Write messages of the topic table to a ROS 2 MCAP bag.

    Args:
        path: The bag's folder; must not exist yet.
        flush_every_s: Longest stretch of message time kept only in memory, [s].

    Example:
        >>> with BagRecorder(tmp / "run") as bag:          # doctest: +SKIP
        ...     bag.pose("/vr_rig/head_pose", t, head_pose)
        ...     bag.value("/aa_user_inference/user_alpha", t, 0.93)
    """

    def __init__(self, path: str | Path, flush_every_s: float = FLUSH_EVERY_S):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if self.path.exists():
            raise ConfigError(f"{self.path} exists already: a bag needs a new folder")
        self.path.mkdir(parents=True)
        self._ts = typestore()
        self._file = (self.path / f"{self.path.name}.mcap").open("wb")
        self._writer = Writer(self._file, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="adaptive-autonomy")
        self._channels: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._flushed_ns = 0
        self._flush_ns = int(flush_every_s * 1e9)
        self._closed = False
        self._write_metadata()

    # -- writing ------------------------------------------------------------------------

    def _channel(self, name: str) -> int:
        if name in self._channels:
            return self._channels[name]
        entry = topic(name)
        msgdef, _ = self._ts.generate_msgdef(entry.msgtype, ros_version=2)
        schema = self._writer.register_schema(entry.msgtype, "ros2msg", msgdef.encode())
        cid = self._writer.register_channel(name, "cdr", schema, {"offered_qos_profiles": "[]"})
        self._channels[name] = cid
        self._counts[name] = 0
        return cid

    def write(self, name: str, t: float, msg: Any) -> None:
        """Write a message (a typestore object of the topic's type) stamped t [s]."""
        if self._closed:
            raise ConfigError("the bag is closed")
        entry = topic(name)
        cid = self._channel(name)
        ns = max(round(t * 1e9), 0)
        data = self._ts.serialize_cdr(msg, entry.msgtype)
        self._writer.add_message(cid, log_time=ns, data=bytes(data), publish_time=ns)
        self._counts[name] += 1
        if self._first_ns is None:
            self._first_ns = ns
            self._flushed_ns = ns
        self._last_ns = max(self._last_ns, ns)
        if self._last_ns - self._flushed_ns >= self._flush_ns:
            self.flush()

    def pose(self, name: str, t: float, pose: Any, frame_id: str = "world") -> None:
        """Write a PoseStamped of a :class:`~adaptive_autonomy.geometry.Pose`."""
        self.write(name, t, pose_to_msg(self._ts, pose, t, frame_id))

    def value(self, name: str, t: float, value: float) -> None:
        """Write a Float64."""
        self.write(name, t, float_to_msg(self._ts, value))

    def text(self, name: str, t: float, text: str) -> None:
        """Write a String."""
        self.write(name, t, self._ts.types["std_msgs/msg/String"](data=str(text)))

    def flush(self) -> None:
        """Finish the chunk in progress and push it (and metadata.yaml) to disk."""
        self._writer.flush()
        self._flushed_ns = self._last_ns
        self._write_metadata()

    def close(self) -> None:
        """Finish the file: summary, indexes, footer, metadata.yaml."""
        if self._closed:
            return
        self._writer.finish()
        self._file.close()
        self._closed = True
        self._write_metadata()

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._counts.values())

    def _write_metadata(self) -> None:
        first = self._first_ns or 0
        duration = max(self._last_ns - first, 0)
        topics = []
        for name, count in self._counts.items():
            entry = topic(name)
            digest = self._ts.hash_rihs01(entry.msgtype)
            topics.append(
                f"  - message_count: {count}\n    topic_metadata:\n      name: {name}\n"
                "      offered_qos_profiles: []\n      serialization_format: cdr\n"
                f"      type: {entry.msgtype}\n      type_description_hash: {digest}\n"
            )
        fname = f"{self.path.name}.mcap"
        text = (
            "rosbag2_bagfile_information:\n"
            "  compression_format: ''\n  compression_mode: ''\n  custom_data: null\n"
            f"  duration:\n    nanoseconds: {duration}\n"
            f"  files:\n  - duration:\n      nanoseconds: {duration}\n"
            f"    message_count: {self.message_count}\n    path: {fname}\n"
            f"    starting_time:\n      nanoseconds_since_epoch: {first}\n"
            f"  message_count: {self.message_count}\n"
            f"  relative_file_paths:\n  - {fname}\n"
            "  ros_distro: adaptive-autonomy\n"
            f"  starting_time:\n    nanoseconds_since_epoch: {first}\n"
            "  storage_identifier: mcap\n"
            "  topics_with_message_count:"
            + ("\n" + "".join(topics) if topics else " []\n")
            + "  version: 9\n"
        )
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(text)
        tmp.replace(self.path / "metadata.yaml")


def record_inputs(recorder: BagRecorder, sample: Any) -> None:
    """Record an operator sample's head and proxy poses (the /vr_rig topics)."""
    recorder.pose(topics.HEAD, sample.t, sample.head)
    recorder.pose(topics.PROXY, sample.t, sample.proxy)


def record_outputs(recorder: BagRecorder, sample: Any, command: Any, robot: Any) -> None:
    """Record what the pipeline made of a sample (user and shared topics) and the robot
    state it saw (gripper and cup poses)."""
    u = command.user
    recorder.pose(topics.USER_TARGET, sample.t, u.rubber)  # the target the user side asks for
    recorder.value(topics.USER_ALPHA, sample.t, u.alpha)
    recorder.pose(topics.INFERRED_TARGET, sample.t, Pose(u.target, u.rubber.wxyz))
    recorder.pose(topics.SHARED_TARGET, sample.t, command.target)
    recorder.value(topics.SHARED_CONFIDENCE, sample.t, command.speed)
    if robot is not None:
        recorder.pose(topics.GRIPPER, robot.t, robot.gripper)
        for name, cup in zip(topics.CUPS, robot.cups, strict=False):
            recorder.pose(name, robot.t, cup)


def record_step(recorder: BagRecorder, sample: Any, command: Any, robot: Any) -> None:
    """Record one pipeline step: its inputs and its outputs."""
    record_inputs(recorder, sample)
    record_outputs(recorder, sample, command, robot)


#: The magic bytes that open and close an MCAP file.
#: The file suffixes of bags ``read_messages`` reads: a ROS 2 MCAP or SQLite file, a
#: ROS 1 bag. A folder is a ROS 2 bag too (its metadata.yaml and files).
BAG_SUFFIXES = (".mcap", ".db3", ".bag")


def is_bag(path: str | Path) -> bool:
    """Whether a path is a bag (a folder, or a file of :data:`BAG_SUFFIXES`), not a samples
    file."""
    p = Path(path)
    return p.is_dir() or p.suffix.lower() in BAG_SUFFIXES


MCAP_MAGIC = b"\x89MCAP0\r\n"


def holds_a_bag(folder: Path) -> bool:
    """Whether a folder holds a ROS 2 bag: its metadata.yaml, or (an unfinished bag,
    whose writer died before the metadata) a .mcap or .db3 file."""
    return (folder / "metadata.yaml").exists() or any(
        f.suffix in (".mcap", ".db3") for f in folder.iterdir()
    )


#: What a folder that is no bag lacks.
NOT_A_BAG = (
    "a folder that is no bag: a ROS 2 bag is a folder with metadata.yaml and its .mcap or"
    " .db3 files (or one .mcap, .db3 or ROS 1 .bag file)"
)


@dataclass
class ReadReport:
    """What reading a bag found (filled in as :func:`read_messages` goes).

    Attributes:
        path: The file read.
        messages: Messages read.
        recovered: The file was unfinished (a writer that died) or damaged: its readable
            part was read, up to the first damage, as ``mcap recover`` does.
        read_bytes: With ``recovered``: the bytes read before the damage.
        size: The file's size, [bytes].
        reason: With ``recovered``: what was wrong.
    """

    path: Path | None = None
    messages: int = 0
    recovered: bool = False
    read_bytes: int = 0
    size: int = 0
    reason: str = ""

    def text(self) -> str:
        """One line for a person."""
        if not self.recovered:
            return f"{self.path}: {self.messages} messages"
        share = self.read_bytes / self.size if self.size else 0.0
        return (
            f"{self.path}: the bag is unfinished or damaged ({self.reason}): recovered "
            f"{self.messages} messages from its first {self.read_bytes} of {self.size} bytes "
            f"({share:.0%})"
        )


def _mcap_of(p: Path) -> Path | None:
    """The MCAP file of a path (a .mcap, or a folder holding one), or None."""
    if p.suffix == ".mcap":
        return p
    if p.is_dir():
        found = sorted(p.glob("*.mcap"))
        return found[0] if found else None
    return None


def _finished(path: Path) -> bool:
    """True when an MCAP file ends as a finished one does: footer and closing magic."""
    size = path.stat().st_size
    if size < 2 * len(MCAP_MAGIC) + 29:
        return False
    with path.open("rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
        fh.seek(-len(MCAP_MAGIC), 2)
        tail = fh.read()
    return head == MCAP_MAGIC and tail == MCAP_MAGIC


def read_messages(
    path: str | Path, report: ReadReport | None = None
) -> Iterator[tuple[str, float, Any]]:
    """(topic, stamp of the log time [s], message) of every message in a bag, in order.

    Reads ROS 2 bags (folders, MCAP or SQLite) and ROS 1 ``.bag`` files through rosbags.
    An MCAP file that is not finished (its writer died: no summary, no footer) or is cut
    short is read as ``mcap recover`` reads it: record by record in file order, up to the
    first damage; ``report`` then says so and how much was read.

    Raises:
        DataFormatError: for a bag that cannot be read at all, or that is damaged in a
            way the file's own structure does not show (bad bytes in a finished file).
    """
    p = Path(path)
    rep = report if report is not None else ReadReport()
    mcap_file = _mcap_of(p)
    if mcap_file is not None:
        rep.path, rep.size = mcap_file, mcap_file.stat().st_size
        if not _finished(mcap_file):
            rep.recovered, rep.reason = True, "no footer: its writer did not finish it"
            yield from _read_mcap(mcap_file, rep)
            return
    else:
        rep.path = p
        if p.is_dir() and not holds_a_bag(p):
            raise DataFormatError(f"{p}: {NOT_A_BAG}")
    from rosbags.highlevel import AnyReader

    ts = typestore()
    try:
        with AnyReader([p], default_typestore=ts) as reader:
            for conn, stamp, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                rep.messages += 1
                yield conn.topic, stamp * 1e-9, msg
    except GeneratorExit:
        raise
    except Exception as exc:  # a reader library's error on a damaged file: one clear line
        if mcap_file is not None and rep.messages == 0:
            # The folder's metadata.yaml or the file's summary is unreadable: read the
            # records themselves.
            why = " ".join(str(exc).split())  # one line
            rep.recovered, rep.reason = True, f"{type(exc).__name__}: {why}"
            yield from _read_mcap(mcap_file, rep)
            return
        why = " ".join(str(exc).split())
        raise DataFormatError(
            f"{p}: cannot read the bag after {rep.messages} messages ({type(exc).__name__}: {why})"
        ) from None


def _read_mcap(path: Path, report: ReadReport) -> Iterator[tuple[str, float, Any]]:
    """Stream the records in file order, so that a file cut off by a crash yields all it
    holds up to the cut (a reader that sorts by time or wants the summary would not).
    Chunks whose checksum fails count as damage."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    ts = typestore()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    with path.open("rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, rec.schema_id)
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    name, sid = channels[rec.channel_id]
                    msg = ts.deserialize_cdr(rec.data, schemas[sid])
                    report.messages += 1
                    report.read_bytes = fh.tell()
                    yield name, rec.log_time * 1e-9, msg
                report.read_bytes = fh.tell()
        except GeneratorExit:
            raise
        except Exception as exc:  # cut off or damaged: everything before it has been read
            report.recovered = True
            if not report.reason or report.reason.startswith("no footer"):
                kind = "cut short" if fh.tell() >= report.size else "damaged"
                report.reason = f"{kind} after byte {report.read_bytes} ({type(exc).__name__})"
