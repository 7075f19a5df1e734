"""Zenoh transport (extra ``[zenoh]``: eclipse-zenoh): the thesis's topics over Zenoh, laid
out as ROS 2 carries them under rmw_zenoh, for running the parts on different machines
without ROS.

What follows rmw_zenoh (its design notes and attachment helpers, 2024-25):

- Data key expressions ``<domain>/<topic>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>``, the
  topic without its leading slash, the hash the type's RIHS01 description hash.
- Payloads in CDR with the 4-byte encapsulation header (little endian), as rosbags and
  ROS 2 serialise them.
- An attachment per sample, serialised as zenoh-ext does it: the strings
  ``sequence_number``, ``source_timestamp`` and ``source_gid`` each followed by its value
  (int64 little endian, int64 nanoseconds, 16 bytes), strings and buffers prefixed by
  their LEB128 length.
- Liveliness tokens for nodes and publishers under ``@ros2_lv/<domain>/...``.

What does not: the liveliness tokens' QoS and enclave fields are written in a fixed,
simplified form (``%`` for empty, default QoS), subscribers declare no tokens, no
services, no publication caches (no TRANSIENT_LOCAL), and no type description service:
enough for a ROS 2 system on rmw_zenoh to see the data in principle, not a full RMW.

Sessions never listen on all interfaces by default (explicit endpoints only) and
multicast scouting is off unless asked for.
"""

from __future__ import annotations

import json
import logging
import math
import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from .cdr import decode_float64, decode_pose_stamped, encode_float64, encode_pose_stamped
from .messages import typestore
from .topics import POSE_STAMPED, topic

log = logging.getLogger("adaptive_autonomy.zenoh")


def key_expr(name: str, domain: int = 0) -> str:
    """The rmw_zenoh data key expression of a topic of the table."""
    entry = topic(name)
    pkg, _, typ = entry.msgtype.split("/")
    digest = typestore().hash_rihs01(entry.msgtype)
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


def encode_attachment(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The rmw_zenoh attachment of a sample."""
    if len(gid) != 16:
        raise ConfigError("a source gid has 16 bytes")

    def text(s: str) -> bytes:
        raw = s.encode()
        return _leb128(len(raw)) + raw

    return (
        text("sequence_number")
        + struct.pack("<q", sequence_number)
        + text("source_timestamp")
        + struct.pack("<q", source_timestamp_ns)
        + text("source_gid")
        + _leb128(16)
        + gid
    )


def decode_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence_number, source_timestamp [ns], gid) of an attachment.

    Raises:
        ValueError: for a malformed attachment.
    """
    pos = 0
    values: list[Any] = []
    for key, kind in (("sequence_number", "q"), ("source_timestamp", "q"), ("source_gid", "b")):
        n, pos = _read_leb128(data, pos)
        if data[pos : pos + n].decode(errors="replace") != key:
            raise ValueError(f"attachment: expected {key}")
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


@dataclass
class ZenohNode:
    """One of our nodes on Zenoh: publishes and subscribes topics of the table.

    Args:
        name: Node name (for the liveliness tokens).
        listen: Endpoints to listen on, e.g. ["tcp/10.0.0.2:7447"] (never all interfaces).
        connect: Endpoints of peers or routers to connect to.
        mode: "peer", "client" or "router".
        domain: ROS domain id.
    """

    name: str
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    mode: str = "peer"
    domain: int = 0

    def __post_init__(self) -> None:
        import zenoh

        self._zenoh = zenoh
        self.session = zenoh.open(session_config(self.listen, self.connect, self.mode))
        self._ts = typestore()
        zid = str(self.session.zid())
        self._gid = bytes.fromhex(zid.rjust(32, "0"))[:16]
        self._tokens = [
            self.session.liveliness().declare_token(
                f"@ros2_lv/{self.domain}/{zid}/0/0/NN/%/%/{self.name}"
            )
        ]
        self._pubs: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._subs: list[Any] = []
        self._lock = threading.Lock()
        self.dropped = 0

    def _publisher(self, name: str) -> Any:
        with self._lock:
            if name not in self._pubs:
                ke = key_expr(name, self.domain)
                # express: send at once, no batching (a control loop wants latency)
                self._pubs[name] = self.session.declare_publisher(ke, express=True)
                mangled = name.replace("/", "%")
                pkg_type, digest = ke.split("/")[-2:]
                self._tokens.append(
                    self.session.liveliness().declare_token(
                        f"@ros2_lv/{self.domain}/{self.session.zid()}/0/{len(self._pubs)}/MP/%/%/"
                        f"{self.name}/{mangled}/{pkg_type}/{digest}/::,10:,:,:,,"
                    )
                )
                self._seq[name] = 0
            self._seq[name] += 1
            return self._pubs[name], self._seq[name]

    def _put(self, name: str, data: bytes, stamp: float) -> None:
        pub, seq = self._publisher(name)
        ns = int(stamp * 1e9) if math.isfinite(stamp) else 0
        pub.put(data, attachment=encode_attachment(seq, ns, self._gid))

    def publish(self, name: str, msg: Any, stamp: float) -> None:
        """Publish a typestore message on a topic of the table, stamped [s]."""
        self._put(name, bytes(self._ts.serialize_cdr(msg, topic(name).msgtype)), stamp)

    def publish_pose(self, name: str, pose: Any, stamp: float, frame_id: str = "world") -> None:
        """Publish a :class:`~adaptive_autonomy.geometry.Pose` as a PoseStamped (fast path)."""
        self._put(name, encode_pose_stamped(stamp, pose, frame_id), stamp)

    def publish_value(self, name: str, value: float, stamp: float) -> None:
        """Publish a Float64 (fast path)."""
        self._put(name, encode_float64(value), stamp)

    def subscribe(self, name: str, callback: Callable[[Any, float], None]) -> None:
        """Call ``callback(value, source_timestamp_s)`` for each valid sample: a
        (stamp, Pose) for PoseStamped topics, a float for Float64 ones. Samples that do
        not decode (truncated CDR, bad attachment) are dropped with a log line."""
        entry = topic(name)
        pose_topic = entry.msgtype == POSE_STAMPED

        def on_sample(sample: Any) -> None:
            try:
                data = bytes(sample.payload.to_bytes())
                if pose_topic:
                    st, pose, _ = decode_pose_stamped(data)
                    value: Any = (st, pose)
                else:
                    value = decode_float64(data)
                att = sample.attachment
                stamp = 0.0
                if att is not None:
                    stamp = decode_attachment(bytes(att.to_bytes()))[1] * 1e-9
            except Exception as exc:  # anything that does not decode is dropped
                self.dropped += 1
                log.warning("dropped a malformed sample on %s: %s", name, exc)
                return
            callback(value, stamp)

        self._subs.append(self.session.declare_subscriber(key_expr(name, self.domain), on_sample))

    def close(self) -> None:
        """Undeclare everything and close the session."""
        for t in self._tokens:
            t.undeclare()
        self.session.close()
