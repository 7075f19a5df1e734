"""Zenoh transport (extra ``[zenoh]``: eclipse-zenoh): the thesis's topics over Zenoh, laid
out as ROS 2 carries them under rmw_zenoh, for running the parts on different machines
without ROS.

What follows rmw_zenoh (its design notes and attachment helpers, 2024-25):

- Data key expressions ``<domain>/<topic>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>``, the
  topic without its leading slash, the hash the type's RIHS01 description hash.
- Payloads in CDR with the 4-byte encapsulation header (little endian), as rosbags and
  ROS 2 serialise them; big-endian CDR is read too.
- Subscriptions take a topic's type under any type hash (a Humble peer writes
  ``TypeHashNotSupported``); publications carry the RIHS01 hash, or with
  ``distro="humble"`` none and the older attachment, as Humble's rmw_zenoh (0.1.x).
- An attachment per sample in the current format (33 bytes): int64 sequence number,
  int64 source timestamp (the publication time, ns), then the publisher's 16-byte gid
  with its length, written by zenoh-ext's serializer; the older format with key
  strings is read too.
- Liveliness tokens for each node, publisher and subscriber under ``@ros2_lv/<domain>/...``.

What does not: the liveliness tokens' QoS and enclave fields are written in a fixed,
simplified form (``%`` for empty, default QoS), no services, no publication caches (no
TRANSIENT_LOCAL), and no type description service: enough for a ROS 2 client on
rmw_zenoh to see and decode the data (tested with zenoh-ros2-sdk), not a full RMW.

Sessions never listen on all interfaces by default (explicit endpoints only) and
multicast scouting is off unless asked for.
"""

from __future__ import annotations

import itertools
import json
import logging
import secrets
import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from ..geometry import Pose
from .bus import Callback
from .cdr import (
    decode_float64,
    decode_pose_values,
    decode_string,
    encode_float64,
    encode_pose_values,
    encode_string,
)
from .messages import stamp_parts, typestore
from .topics import DISTROS, POSE_STAMPED, STRING, topic

log = logging.getLogger("adaptive_autonomy.zenoh")


#: What a Humble peer writes where the type hash goes.
NO_TYPE_HASH = "TypeHashNotSupported"


def _distro(name: str) -> bool:
    """True for Humble (no type hashes, the older attachment).

    Raises:
        ConfigError: for a name that is not one of :data:`DISTROS`.
    """
    if name not in DISTROS:
        raise ConfigError(f"unknown ROS 2 distribution {name!r}; known: {', '.join(DISTROS)}")
    return name == "humble"


def key_expr(name: str, domain: int = 0, distro: str = "jazzy") -> str:
    """The rmw_zenoh data key expression of a topic of the table, as a peer of ``distro``
    writes it (Humble: ``TypeHashNotSupported`` for the hash)."""
    entry = topic(name)
    pkg, _, typ = entry.msgtype.split("/")
    digest = NO_TYPE_HASH if _distro(distro) else typestore().hash_rihs01(entry.msgtype)
    return f"{domain}/{name.strip('/')}/{pkg}::msg::dds_::{typ}_/{digest}"


def _leb128(n: int) -> bytes:
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _read_leb128(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if pos >= len(data):
            raise ValueError("truncated attachment")
        b = data[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, pos
        shift += 7


def _text(s: str) -> bytes:
    raw = s.encode()
    return _leb128(len(raw)) + raw


_SEQ, _TS, _GID = _text("sequence_number"), _text("source_timestamp"), _text("source_gid")
# The older rmw_zenoh attachment, with key strings: each key, then its value.
_OLD_ATTACHMENT = struct.Struct(f"<{len(_SEQ)}sq{len(_TS)}sq{len(_GID)}sB16s")
#: The length of the current rmw_zenoh attachment: int64, int64, then 16 bytes with their
#: LEB128 length (zenoh-ext's serialisation of ``(int64, int64, bytes)``).
ATTACHMENT_SIZE = 33


def encode_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The rmw_zenoh attachment of a sample, in the current format, written by zenoh's own
    serializer: ``z_serialize((Int64(seq), Int64(timestamp), gid))``, 33 bytes."""
    from zenoh.ext import Int64, z_serialize  # (cached after the first call)

    if len(gid) != 16:
        raise ConfigError("a source gid has 16 bytes")
    return bytes(
        z_serialize((Int64(sequence_number), Int64(source_timestamp_ns), bytes(gid))).to_bytes()
    )


def encode_old_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The older rmw_zenoh attachment (0.1.x, what ROS 2 Humble's reads), 77 bytes: each
    key string, then its value."""
    if len(gid) != 16:
        raise ConfigError("a source gid has 16 bytes")
    return _OLD_ATTACHMENT.pack(_SEQ, sequence_number, _TS, source_timestamp_ns, _GID, 16, gid)


def decode_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence_number, source_timestamp [ns], gid) of an attachment, in the current
    format (33 bytes) or the older one with key strings (77 bytes).

    Raises:
        ValueError: for a malformed attachment.
    """
    data = bytes(data)
    if len(data) == ATTACHMENT_SIZE and data[16] == 16:
        seq, ts = struct.unpack_from("<qq", data, 0)
        return seq, ts, data[17:33]
    if len(data) == _OLD_ATTACHMENT.size:
        k1, seq, k2, ts, k3, n, gid = _OLD_ATTACHMENT.unpack(data)
        if k1 == _SEQ and k2 == _TS and k3 == _GID and n == 16:
            return seq, ts, gid
    pos = 0
    values: list[Any] = []
    for key, kind in (("sequence_number", "q"), ("source_timestamp", "q"), ("source_gid", "b")):
        n, pos = _read_leb128(data, pos)
        if data[pos : pos + n].decode(errors="replace") != key:
            raise ValueError(f"attachment: neither format ({len(data)} bytes)")
        pos += n
        if kind == "q":
            if pos + 8 > len(data):
                raise ValueError("truncated attachment")
            values.append(struct.unpack_from("<q", data, pos)[0])
            pos += 8
        else:
            n, pos = _read_leb128(data, pos)
            if n != 16 or pos + n > len(data):
                raise ValueError("attachment: bad gid")
            values.append(bytes(data[pos : pos + n]))
            pos += n
    return values[0], values[1], values[2]


def stamp_ns(stamp: float) -> int:
    """A stamp [s] as int64 nanoseconds, as a header holds it (so that a Float64's
    attachment stamp equals its pose's header stamp); 0 where a header cannot hold it."""
    try:
        sec, nanosec = stamp_parts(stamp)
    except ValueError:
        return 0
    return sec * 1_000_000_000 + nanosec


def ns_seconds(ns: int) -> float:
    """Nanoseconds as seconds, computed as from a header (sec + nanosec * 1e-9)."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return sec + nanosec * 1e-9


def session_config(
    listen: list[str], connect: list[str], mode: str = "peer", multicast: bool = False
) -> Any:
    """A Zenoh config with explicit endpoints only and multicast scouting off.

    Raises:
        ConfigError: for a mode other than peer, client or router, or an endpoint that
            would listen on every interface.
    """
    import zenoh

    if mode not in ("peer", "client", "router"):
        raise ConfigError(f"mode must be peer, client or router, got {mode!r}")
    for ep in listen:
        host = ep.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
        if host in ("0.0.0.0", "::", ""):
            raise ConfigError(f"refusing to listen on every interface ({ep}); name an address")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    cfg.insert_json5("scouting/gossip/enabled", "true")
    return cfg


class TopicPublisher:
    """One topic's Zenoh publisher: puts CDR payloads with the rmw_zenoh attachment (a
    sequence number of its own, the source timestamp as rmw_zenoh sets it: the
    publication time on the publisher's clock, and a gid of its own)."""

    __slots__ = ("_attach", "_gid", "_listener", "_matching", "_pub", "_seq")

    def __init__(self, pub: Any, gid: bytes, old_attachment: bool = False):
        self._pub = pub
        self._attach = encode_old_attachment if old_attachment else encode_attachment
        self._seq = itertools.count(1)  # next() on a count is atomic under the GIL
        self._gid = gid
        self._matching = [bool(pub.matching_status.matching)]
        # Kept up to date by Zenoh, so that asking costs nothing per message.
        self._listener = pub.declare_matching_listener(
            lambda status: self._matching.__setitem__(0, bool(status.matching))
        )

    def wanted(self) -> bool:
        """Whether a subscriber matches."""
        return self._matching[0]

    def put(self, data: bytes, stamp: float) -> None:
        """Put a CDR payload (``stamp`` [s] is its header's, if it has one)."""
        self._pub.put(data, attachment=self._attach(next(self._seq), time.time_ns(), self._gid))

    def pose(self, values: Sequence[float], stamp: float, frame_id: str = "world") -> None:
        """Put a PoseStamped given as ``(px, py, pz, w, x, y, z)``."""
        self.put(encode_pose_values(stamp, values, frame_id), stamp)

    def value(self, value: float, stamp: float) -> None:
        """Put a Float64."""
        self.put(encode_float64(value), stamp)

    def text(self, text: str) -> None:
        """Put a String (stamped with the wall clock)."""
        self.put(encode_string(text), time.time())


@dataclass
class ZenohNode:
    """A Zenoh session for our nodes: publishes and subscribes topics of the table. It
    is the Zenoh :class:`~.bus.Bus`. A Float64 carries no stamp of its own (its
    attachment's source timestamp is its publication time, as rmw_zenoh sets it), so
    ``float_stamps`` is False: the graph pairs it with its companion pose, as over ROS 1.

    Liveliness tokens as rmw_zenoh declares them: one per node (``nodes``: several nodes
    may share the session, each gets its own), one per publisher and one per subscriber,
    under the node that owns the topic (``owners``, default: the first node).

    Args:
        name: Node name (the first node of the session).
        listen: Endpoints to listen on, e.g. ["tcp/10.0.0.2:7447"] (never all interfaces).
        connect: Endpoints of peers or routers to connect to.
        mode: "peer", "client" or "router".
        domain: ROS domain id.
        distro: The ROS 2 distribution of the peers (:data:`DISTROS`): "humble" writes
            its key expressions without a type hash and its attachments in the older
            format, as Humble's rmw_zenoh does; the later ones, the current forms. Either
            way, subscriptions take every hash and both attachments.
        nodes: The names of the nodes on this session (default: ``[name]``).
        owners: Which node publishes or subscribes a topic, by topic name.
    """

    name: str
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    mode: str = "peer"
    domain: int = 0
    distro: str = "jazzy"
    nodes: list[str] = field(default_factory=list)
    owners: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        import zenoh

        self._humble = _distro(self.distro)
        self._zenoh = zenoh
        try:
            self.session = zenoh.open(session_config(self.listen, self.connect, self.mode))
        except zenoh.ZError as e:  # a malformed endpoint, a port in use, ...
            said = str(e).split(" at /", 1)[0].strip()  # (without Zenoh's source location)
            raise ConfigError(
                f"cannot open the Zenoh session (mode {self.mode}, listen {self.listen}, "
                f"connect {self.connect}): {said}"
            ) from None
        self._ts = typestore()
        self._zid = str(self.session.zid())
        self._ids = itertools.count(len(self.nodes or [self.name]))
        self._node_ids = {n: i for i, n in enumerate(self.nodes or [self.name])}
        self._tokens = [
            self.session.liveliness().declare_token(
                f"@ros2_lv/{self.domain}/{self._zid}/{i}/{i}/NN/%/%/{n}"
            )
            for n, i in self._node_ids.items()
        ]
        self._pubs: dict[str, TopicPublisher] = {}
        self._subs: list[Any] = []
        self._lock = threading.Lock()
        self.dropped = 0
        self.dropped_by_topic: dict[str, int] = {}
        self.float_stamps = False

    def _token(self, kind: str, name: str, ke: str) -> None:
        """A publisher's (MP) or subscriber's (MS) liveliness token."""
        owner = self.owners.get(name, self.name)
        nid = self._node_ids.get(owner, 0)
        mangled = name.replace("/", "%")
        pkg_type, digest = ke.split("/")[-2:]
        self._tokens.append(
            self.session.liveliness().declare_token(
                f"@ros2_lv/{self.domain}/{self._zid}/{nid}/{next(self._ids)}/{kind}/%/%/"
                f"{owner}/{mangled}/{pkg_type}/{digest}/::,10:,:,:,,"
            )
        )

    def publisher(self, name: str) -> TopicPublisher:
        """The publisher of a topic of the table, declared (with its liveliness token and
        a gid of its own) on first use. A node that publishes per message holds on to it."""
        got = self._pubs.get(name)
        if got is not None:
            return got
        with self._lock:
            if name not in self._pubs:
                ke = key_expr(name, self.domain, self.distro)
                # express: send at once, no batching (a control loop wants latency); block,
                # not drop, when the queue is busy (dropping lost ~1 message in 1000 on
                # loopback: docs/deploy.md)
                pub = self.session.declare_publisher(
                    ke, express=True, congestion_control=self._zenoh.CongestionControl.BLOCK
                )
                self._token("MP", name, ke)
                self._pubs[name] = TopicPublisher(pub, secrets.token_bytes(16), self._humble)
            return self._pubs[name]

    def publish_pose(self, name: str, pose: Pose, stamp: float, frame_id: str = "world") -> None:
        """Publish a :class:`~adaptive_autonomy.geometry.Pose` as a PoseStamped."""
        values = (*pose.position.tolist(), *pose.wxyz.tolist())
        self.publisher(name).put(encode_pose_values(stamp, values, frame_id), stamp)

    def publish_value(self, name: str, value: float, stamp: float) -> None:
        """Publish a Float64."""
        self.publisher(name).value(value, stamp)

    def now(self) -> float:
        """The wall clock, [s] (Zenoh has no clock of its own)."""
        return time.time()

    def drop(self, name: str, reason: object) -> None:
        """Count a sample on ``name`` as dropped: the first on a topic is logged with why,
        the rest are counted and reported once, when the session closes."""
        with self._lock:
            self.dropped += 1
            n = self.dropped_by_topic[name] = self.dropped_by_topic.get(name, 0) + 1
        if n == 1:
            log.warning("dropped a malformed sample on %s: %s (further ones counted)", name, reason)

    def subscribe(self, name: str, callback: Callback) -> None:
        """Call ``callback(stamp, value)`` for each valid sample (the bus interface:
        :mod:`.bus`): a PoseStamped as its header stamp and seven floats, a Float64 as
        None and its value, a String as None and its text. Samples whose payload does not
        decode are dropped and counted; the attachment (either rmw_zenoh format, or none)
        is not needed.

        The subscription takes the topic's type under any type hash, not only ours: a ROS
        2 Humble peer on rmw_zenoh writes ``TypeHashNotSupported`` there, and a peer that
        computes the hash otherwise still sends the same type by name. The payload is what
        is checked. The first sample under another hash is logged, once per topic."""
        kind = topic(name).msgtype
        ke = key_expr(name, self.domain, self.distro)
        ours = ke.rsplit("/", 1)[1]
        seen: set[str] = {ours}

        def on_sample(sample: Any) -> None:
            digest = str(sample.key_expr).rsplit("/", 1)[-1]
            if digest not in seen:
                seen.add(digest)
                log.info("%s: taking samples under type hash %s (ours is %s)", name, digest, ours)
            try:
                data = sample.payload.to_bytes()
                stamp: float | None = None
                value: Any
                if kind == POSE_STAMPED:
                    stamp, value, _ = decode_pose_values(data)
                elif kind == STRING:
                    value = decode_string(data)
                else:
                    value = decode_float64(data)
            except Exception as exc:  # anything that does not decode is dropped
                self.drop(name, exc)
                return
            callback(stamp, value)

        any_hash = ke.rsplit("/", 1)[0] + "/*"
        self._subs.append(self.session.declare_subscriber(any_hash, on_sample))
        self._token("MS", name, ke)

    def close(self) -> None:
        """Undeclare everything and close the session (reporting the drops per topic)."""
        for name, n in sorted(self.dropped_by_topic.items()):
            log.warning("dropped %d malformed samples on %s", n, name)
        for t in self._tokens:
            t.undeclare()
        self.session.close()
