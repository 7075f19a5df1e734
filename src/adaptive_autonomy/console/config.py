"""The console's options, its input limits and the records of its input."""

from __future__ import annotations

import ipaddress
import math
import secrets
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import InferenceConfig
from ..errors import ConfigError
from ..geometry import Pose
from ..modes import Mode
from ..presets import DEFAULT_PRESET, default_inference, preset
from ..quaternion import near_unit, unit_quaternion
from ..watchdog import WatchdogConfig

FloatArray = npt.NDArray[np.float64]

#: The proxy must stay in this box, [m] (x, y, z ranges); input outside is ignored.
WORKSPACE = ((-1.6, 1.6), (-1.6, 1.6), (-0.3, 2.0))
#: Camera (head) positions farther than this from the origin are ignored, [m].
MAX_HEAD_DISTANCE = 20.0
#: Modes offered in the live view.
LIVE_MODES = ("D", "I", "S")
#: Where the browser's camera (the operator's head) starts: behind and above the
#: operator's place, so that the arm does not hide the table, [m].
CAMERA_START = (-0.9, -1.3, 1.2)
#: Rolling plot length, [s].
PLOT_SECONDS = 10.0


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class ConsoleConfig:
    """Options of the console.

    Attributes:
        host: Address to listen on. Anything but loopback requires a token.
        port: Port (0: any free port).
        token: Secret the URL must carry (``?token=...``). None: none on loopback, a
            fresh random one elsewhere.
        mode: Starting mode, "D", "I" or "S".
        operator: "human" (the browser drives) or "simulated" (a simulated operator
            drives; people watch).
        seed: Seeds the cups (and the simulated operator).
        sample_rate_hz: Rate of operator samples into the pipeline, [Hz].
        stream_hz: Rate of scene updates to the browsers, [Hz].
        inference: Options of the head-hand inference (default: the recommended
            preset's).
        preset: The preset whose speed rules the arbitration follows ("recommended"
            or "thesis").
        experiment: Run the thesis's protocol (subject id, 20 trials, hidden conditions).
        trials: Trials per subject in experiment mode.
        practice: Practice trials before them (mode D; the second has the bell, so the
            subject learns to answer it), written to ``practice.csv``, not trials.csv.
            None with a simulated operator.
        modes: The modes experiment mode draws: the thesis's 2x2 (distractor or not x D or
            I) by default; add "S" for the shared mode.
        time_limit_s: A trial ends after this long without success, [s].
        results: Folder where experiment mode appends trials.csv and samples.csv.
        record: Path of an MCAP bag recording every topic, or None.
        time_scale: Simulated seconds per wall-clock second (1: real time; more
            fast-forwards a simulated operator).
        shadows: Let the lights cast shadows (depth cues for grasping; costly for a
            browser without a GPU).
        publish: Also be the /vr_rig node: publish each sample's head and proxy poses on
            "ros1" or "zenoh" (None: neither).
        zenoh_listen: Zenoh endpoints to listen on (with ``publish="zenoh"``).
        zenoh_connect: Zenoh endpoints to connect to (with ``publish="zenoh"``).
        zenoh_domain: The ROS domain id of the Zenoh topics (with ``publish="zenoh"``).
        zenoh_distro: The ROS 2 distribution of the Zenoh peers (with
            ``publish="zenoh"``; :class:`~adaptive_autonomy.transport.zenoh_link.ZenohNode`).
        tls_cert: A TLS certificate (PEM) to serve HTTPS with, and ``tls_key`` its key.
        tls_key: The certificate's private key (PEM).
        tls_self_signed: Serve HTTPS with a certificate the console makes (its
            fingerprint is printed).
        watchdog: The input watchdog: when the controlling browser has sent nothing
            (its page sends a heartbeat every 50 ms while it runs) for ``max_age_s``, the
            arm comes to a controlled stop and the panel says "stale input".
    """

    host: str = "127.0.0.1"
    port: int = 8080
    token: str | None = None
    mode: Mode = Mode.INFERENCE
    operator: str = "human"
    seed: int = 0
    sample_rate_hz: float = 90.0
    stream_hz: float = 30.0
    inference: InferenceConfig = field(default_factory=default_inference)
    preset: str = DEFAULT_PRESET
    experiment: bool = False
    trials: int = 20
    practice: int = 2
    modes: tuple[str, ...] = ("D", "I")
    time_limit_s: float = 20.0
    results: str = "console-results"
    record: str | None = None
    time_scale: float = 1.0
    shadows: bool = True
    publish: str | None = None
    zenoh_listen: tuple[str, ...] = ()
    zenoh_connect: tuple[str, ...] = ()
    zenoh_domain: int = 0
    zenoh_distro: str = "jazzy"
    tls_cert: str | None = None
    tls_key: str | None = None
    tls_self_signed: bool = False
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)

    def __post_init__(self) -> None:
        if self.publish not in (None, "ros1", "zenoh"):
            raise ConfigError(f"publish must be 'ros1' or 'zenoh', got {self.publish!r}")
        d = self.zenoh_domain
        if not (isinstance(d, int) and not isinstance(d, bool) and 0 <= d <= 232):
            raise ConfigError(f"zenoh_domain is a ROS domain id, 0-232; got {d!r}")
        from ..transport.topics import DISTROS

        if self.zenoh_distro not in DISTROS:
            raise ConfigError(f"zenoh_distro must be one of {DISTROS}, got {self.zenoh_distro!r}")
        object.__setattr__(self, "mode", Mode.parse(self.mode))
        preset(self.preset)  # a clear error for an unknown name
        if self.operator not in ("human", "simulated"):
            raise ConfigError(f"operator must be 'human' or 'simulated', got {self.operator!r}")
        if not (0 <= self.port <= 65535):
            raise ConfigError(f"port must be in 0..65535, got {self.port}")
        if not (1.0 <= self.sample_rate_hz <= 500.0):
            raise ConfigError(f"sample_rate_hz must be in [1, 500], got {self.sample_rate_hz}")
        if not (1.0 <= self.stream_hz <= 120.0):
            raise ConfigError(f"stream_hz must be in [1, 120], got {self.stream_hz}")
        if not self.modes or any(m not in ("D", "I", "S") for m in self.modes):
            raise ConfigError(f"modes must be some of D, I and S, got {self.modes!r}")
        object.__setattr__(self, "modes", tuple(dict.fromkeys(self.modes)))
        if not (1 <= self.trials <= 1000):
            raise ConfigError(f"trials must be in 1..1000, got {self.trials}")
        if not (0 <= self.practice <= 20):
            raise ConfigError(f"practice must be in 0..20, got {self.practice}")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        if not (math.isfinite(self.time_scale) and 0.1 <= self.time_scale <= 20.0):
            raise ConfigError(f"time_scale must be in [0.1, 20], got {self.time_scale}")
        if self.token is not None and len(self.token) < MIN_TOKEN:
            raise ConfigError(f"a token must have at least {MIN_TOKEN} characters")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ConfigError("TLS needs both a certificate and its key (--tls-cert, --tls-key)")
        if self.tls_self_signed and self.tls_cert is not None:
            raise ConfigError("choose a certificate or a self-signed one, not both")

    @property
    def tls(self) -> bool:
        """True when the console serves HTTPS."""
        return self.tls_cert is not None or self.tls_self_signed

    def needs_token(self) -> bool:
        """True when the console must check a token (any non-loopback host, or a token
        given)."""
        return self.token is not None or not _loopback(self.host)


#: The shortest token a user may choose, [characters]; a generated one has 128 bits.
MIN_TOKEN = 16


def new_token() -> str:
    """A fresh random token: 128 bits, URL-safe (22 characters)."""
    return secrets.token_urlsafe(16)


@dataclass(frozen=True)
class LatencyRecord:
    """One input that reached the pipeline.

    Attributes:
        kind: "head" (camera) or "proxy" (gizmo).
        received: When the server got it (``time.time()``), [s].
        applied: When the first command using it was made (``time.time()``), [s].
    """

    kind: str
    received: float
    applied: float


@dataclass
class Input:
    """The latest input of the controlling client (written by callbacks)."""

    head: Pose | None = None
    proxy: Pose | None = None
    tracking: bool = False
    gripper_closed: bool = False
    pending: list[tuple[str, float]] = field(default_factory=list)
    #: When the controlling client last sent anything (input or heartbeat), on
    #: ``time.monotonic()``.
    last_at: float = -math.inf
    #: A headset frame came since the last pipeline step (the loop steps at once).
    xr_frame: bool = False


def check_pose(what: str, position: Any, wxyz: Any) -> tuple[FloatArray, FloatArray] | str:
    """(position, unit quaternion) of a client's camera or proxy pose, or why it is not
    taken: malformed, out of range (a camera within MAX_HEAD_DISTANCE of the origin, a
    proxy inside WORKSPACE) or not a rotation."""
    try:
        p = np.asarray(position, dtype=np.float64).reshape(3)
        q = np.asarray(wxyz, dtype=np.float64).reshape(4)
    except (TypeError, ValueError):
        return f"malformed {what} pose"
    if what == "camera":
        inside = bool(np.all(np.isfinite(p))) and float(np.linalg.norm(p)) <= MAX_HEAD_DISTANCE
    else:
        inside = bool(np.all(np.isfinite(p))) and all(
            lo <= v <= hi for v, (lo, hi) in zip(p.tolist(), WORKSPACE, strict=True)
        )
    if not inside:
        return f"{what} " + (
            "position out of range" if what == "camera" else "outside the workspace"
        )
    unit = unit_quaternion(*q.tolist()) if near_unit(q) else None
    if unit is None:
        return f"{what} orientation is not a rotation"
    return p, np.array(unit)
