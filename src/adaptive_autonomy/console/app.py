"""The operator console: the simulated cell, the pipeline and a viser server.

One loop thread runs the cell in real time at 500 Hz and, at the operator's sample rate,
turns the controlling browser's camera (the head) and the proxy gizmo into a
:class:`~adaptive_autonomy.pipeline.Sample` for :meth:`Pipeline.step
<adaptive_autonomy.pipeline.Pipeline.step>`, like every other driver. It streams the
scene to the browsers at ``stream_hz``. viser's callbacks only store input (after
checking it); the loop is the only writer of the cell and the pipeline.
"""

from __future__ import annotations

import contextlib
import functools
import io
import ipaddress
import logging
import math
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from ..config import InferenceConfig
from ..errors import ConfigError
from ..frames import from_opencv_camera
from ..geometry import Pose
from ..operators.models import HEAD_POSITION
from ..pipeline import Command, Mode, Pipeline, RobotState, Sample
from ..quaternion import look_rotation
from ..stages import AutonomyStage

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger(__name__)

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
        inference: Options of the head-hand inference.
        experiment: Run the thesis's protocol (subject id, 20 trials, hidden conditions).
        trials: Trials per subject in experiment mode.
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
    """

    host: str = "127.0.0.1"
    port: int = 8080
    token: str | None = None
    mode: str = "I"
    operator: str = "human"
    seed: int = 0
    sample_rate_hz: float = 90.0
    stream_hz: float = 30.0
    inference: InferenceConfig = field(default_factory=InferenceConfig)
    experiment: bool = False
    trials: int = 20
    time_limit_s: float = 20.0
    results: str = "console-results"
    record: str | None = None
    time_scale: float = 1.0
    shadows: bool = True
    publish: str | None = None
    zenoh_listen: tuple[str, ...] = ()
    zenoh_connect: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.publish not in (None, "ros1", "zenoh"):
            raise ConfigError(f"publish must be 'ros1' or 'zenoh', got {self.publish!r}")
        Mode.parse(self.mode)
        if self.operator not in ("human", "simulated"):
            raise ConfigError(f"operator must be 'human' or 'simulated', got {self.operator!r}")
        if not (0 <= self.port <= 65535):
            raise ConfigError(f"port must be in 0..65535, got {self.port}")
        if not (1.0 <= self.sample_rate_hz <= 500.0):
            raise ConfigError(f"sample_rate_hz must be in [1, 500], got {self.sample_rate_hz}")
        if not (1.0 <= self.stream_hz <= 120.0):
            raise ConfigError(f"stream_hz must be in [1, 120], got {self.stream_hz}")
        if not (1 <= self.trials <= 1000):
            raise ConfigError(f"trials must be in 1..1000, got {self.trials}")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        if not (math.isfinite(self.time_scale) and 0.1 <= self.time_scale <= 20.0):
            raise ConfigError(f"time_scale must be in [0.1, 20], got {self.time_scale}")
        if self.token is not None and len(self.token) < 8:
            raise ConfigError("a token must have at least 8 characters")

    def needs_token(self) -> bool:
        """True when the console must check a token (any non-loopback host, or a token
        given)."""
        return self.token is not None or not _loopback(self.host)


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
class _Input:
    """The latest input of the controlling client (written by callbacks)."""

    head: Pose | None = None
    proxy: Pose | None = None
    tracking: bool = False
    gripper_closed: bool = False
    pending: list[tuple[str, float]] = field(default_factory=list)


def _valid_quaternion(wxyz: FloatArray) -> bool:
    if wxyz.shape != (4,) or not np.all(np.isfinite(wxyz)):
        return False
    n = float(np.linalg.norm(wxyz))
    return 0.5 < n < 1.5


class Console:
    """The console's server and loop. Use :meth:`start` and :meth:`stop` (or ``with``).

    Args:
        config: Options.
        cell: The simulated cell (made when None).
    """

    def __init__(self, config: ConsoleConfig | None = None, cell: Any = None):
        self.config = config if config is not None else ConsoleConfig()
        cfg = self.config
        if cell is None:
            from ..sim import Cell

            cell = Cell()
        self.cell = cell
        # In experiment mode the S trials run both predictors too, as the simulated
        # study's do, for the paired comparison in trials.csv.
        self.pipeline = Pipeline(
            cfg.mode, cfg.inference, autonomy=AutonomyStage(compare=cfg.experiment)
        )
        self.robot: RobotState | None = None  # as the latest pipeline step saw it
        self.token: str | None = None
        if cfg.needs_token():
            self.token = cfg.token if cfg.token is not None else secrets.token_urlsafe(18)
        self.lock = threading.RLock()
        self.input = _Input()
        self.command: Command | None = None
        self.sample: Sample | None = None
        self.ignored_inputs = 0
        self.latency: deque[LatencyRecord] = deque(maxlen=100_000)
        self.controller_id: int | None = None
        self._views: dict[int, Any] = {}
        self._cup_seed = cfg.seed
        self._t_offset = 0.0
        self._episode_start = 0.0
        self._next_sample = 0.0
        self._operator: Any = None
        self._operator_rng = np.random.default_rng(cfg.seed + 1)
        self._plot: deque[tuple[float, float, float, float]] = deque()
        self._notice_at: dict[int, float] = {}
        self._stop = threading.Event()
        self._frame_done = threading.Event()
        self._frame_done.set()
        self._thread: threading.Thread | None = None
        self._listeners: list[Callable[[Sample, Command], None]] = []
        self._tick_listeners: list[Callable[[float, FloatArray], None]] = []
        self.recorder: Any = None
        if cfg.record is not None:
            from ..transport.record import BagRecorder

            self.recorder = BagRecorder(cfg.record)
        self.bridge: Any = None
        if cfg.publish == "ros1":
            from ..transport.bus import SampleBridge
            from ..transport.ros1 import Ros1Bus

            # The console owns the process's signals (Ctrl-C stops the console).
            self.bridge = SampleBridge(Ros1Bus("vr_rig", disable_signals=True))
        elif cfg.publish == "zenoh":
            from ..transport.bus import SampleBridge
            from ..transport.zenoh_link import ZenohNode

            self.bridge = SampleBridge(
                ZenohNode("vr_rig", listen=list(cfg.zenoh_listen), connect=list(cfg.zenoh_connect))
            )
        if self.bridge is not None:
            self._listeners.append(self.bridge)
        self._server, self._gate = self._serve()
        from .scene import CellView

        self.view = CellView(self._server.scene, self.cell.model)
        self.experiment: Any = None
        if cfg.experiment:
            from .experiment import Experiment

            self.experiment = Experiment(self)
        self.reset()

    # -- server ----------------------------------------------------------------------

    def _serve(self) -> tuple[Any, Any]:
        import viser

        def quiet_server(host: str, port: int) -> Any:
            # viser prints its own banner with its own URL; ours (with the gate's port
            # and the token) is the one to open.
            with contextlib.redirect_stdout(io.StringIO()):
                return viser.ViserServer(host=host, port=port, verbose=False)

        cfg = self.config
        gate = None
        if self.token is None:
            server = quiet_server(cfg.host, cfg.port)
            if cfg.port and server.get_port() != cfg.port:
                server.stop()
                raise ConfigError(f"port {cfg.port} is in use; choose another with --port")
        else:
            from .gate import TokenGate

            server = quiet_server("127.0.0.1", 0)
            try:
                gate = TokenGate(cfg.host, cfg.port, server.get_port(), self.token)
            except OSError as e:
                server.stop()
                raise ConfigError(f"cannot listen on {cfg.host}:{cfg.port}: {e}") from e
        server.gui.configure_theme(show_share_button=False, control_width="medium")
        server.scene.configure_default_lights(cast_shadow=cfg.shadows)
        server.gui.set_panel_label("adaptive-autonomy console")
        top = float(self.cell.config.scene.table_top)
        server.initial_camera.position = CAMERA_START
        server.initial_camera.look_at = (0.6, 0.0, top + 0.05)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        return server, gate

    @property
    def port(self) -> int:
        """The port the console listens on."""
        return int(self._gate.port if self._gate is not None else self._server.get_port())

    @property
    def url(self) -> str:
        """The URL to open (with the token when one is needed)."""
        host = self.config.host
        shown = f"[{host}]" if ":" in host else host
        base = f"http://{shown}:{self.port}/"
        return base + (f"?token={self.token}" if self.token is not None else "")

    @property
    def server(self) -> Any:
        """The viser server."""
        return self._server

    def _on_connect(self, client: Any) -> None:
        from .views import ClientView

        with self.lock:
            controls = self.controller_id is None
            if controls:
                self.controller_id = client.client_id
            view = ClientView(self, client, controls)
            self._views[client.client_id] = view

        @client.camera.on_update
        def _(camera: Any) -> None:
            self.on_camera(client.client_id, camera.position, camera.wxyz)

    def _on_disconnect(self, client: Any) -> None:
        with self.lock:
            view = self._views.pop(client.client_id, None)
            if view is not None:
                view.closed = True
            if self.controller_id != client.client_id:
                return
            self.controller_id = None
            self.input.tracking = False  # nobody holds the button any more
            self.input.head = None
            successor = min(self._views) if self._views else None
            if successor is not None:
                self.controller_id = successor
                self._views[successor].take_control()

    def post(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` (something that writes to viser) on viser's event loop.

        viser's message buffer wakes its consumers with an ``asyncio.Event`` set from the
        calling thread, which races with the event loop ("deque mutated during
        iteration"); writing only from the loop's own thread avoids it.
        """
        loop = getattr(self._server, "_event_loop", None)
        if loop is None or loop.is_closed():
            return

        def run() -> None:
            try:
                fn()
            except Exception:  # a closed client, a removed handle: log, keep serving
                log.exception("console: a view update failed")

        try:
            loop.call_soon_threadsafe(run)
        except RuntimeError:  # the loop stopped (the console is stopping)
            pass

    def clients(self) -> dict[int, Any]:
        """The connected clients' views (controller first)."""
        with self.lock:
            return dict(self._views)

    # -- input (from viser's callbacks; checked, never trusted) ------------------------

    def notice(self, client_id: int, title: str, body: str) -> None:
        """Tell a client (at most every 2 s) and log why its input was ignored."""
        log.warning("console: %s: %s", title, body)
        now = time.monotonic()
        if now - self._notice_at.get(client_id, -1e9) < 2.0:
            return
        self._notice_at[client_id] = now
        view = self._views.get(client_id)
        if view is not None:
            self.post(lambda: view.notify(title, body))

    def _ignore(self, client_id: int, what: str) -> None:
        self.ignored_inputs += 1
        self.notice(client_id, "Input ignored", what)

    def _checked_pose(
        self, client_id: int, what: str, position: Any, wxyz: Any
    ) -> tuple[FloatArray, FloatArray] | None:
        """(position, unit quaternion) of a client's pose, or None (with a notice) when it
        is malformed or out of range: a camera within MAX_HEAD_DISTANCE of the origin, a
        proxy inside WORKSPACE."""
        try:
            p = np.asarray(position, dtype=np.float64).reshape(3)
            q = np.asarray(wxyz, dtype=np.float64).reshape(4)
        except (TypeError, ValueError):
            self._ignore(client_id, f"malformed {what} pose")
            return None
        if what == "camera":
            inside = bool(np.all(np.isfinite(p))) and float(np.linalg.norm(p)) <= MAX_HEAD_DISTANCE
        else:
            inside = bool(np.all(np.isfinite(p))) and all(
                lo <= v <= hi for v, (lo, hi) in zip(p.tolist(), WORKSPACE, strict=True)
            )
        if not inside:
            where = "position out of range" if what == "camera" else "outside the workspace"
            self._ignore(client_id, f"{what} {where}")
            return None
        if not _valid_quaternion(q):
            self._ignore(client_id, f"{what} orientation is not a rotation")
            return None
        return p, q / np.linalg.norm(q)

    def on_camera(self, client_id: int, position: Any, wxyz: Any) -> bool:
        """The controlling client's camera moved: it is the operator's head. Returns
        True when the input was taken."""
        if client_id != self.controller_id or self.config.operator != "human":
            return False
        pose = self._checked_pose(client_id, "camera", position, wxyz)
        if pose is None:
            return False
        head = from_opencv_camera(*pose)
        with self.lock:
            self.input.head = head
            self.input.pending.append(("head", time.time()))
        return True

    def on_proxy(self, client_id: int, position: Any, wxyz: Any) -> bool:
        """The controlling client dragged the proxy. Returns True when taken."""
        if client_id != self.controller_id or self.config.operator != "human":
            return False
        pose = self._checked_pose(client_id, "proxy", position, wxyz)
        if pose is None:
            return False
        with self.lock:
            self.input.proxy = Pose(*pose)
            self.input.pending.append(("proxy", time.time()))
        return True

    def on_button(self, client_id: int, name: str, value: Any = None) -> bool:
        """A control of the thesis's proxy: "tracking" (bool), "gripper" (bool),
        "mode" ("D"/"I"), "reset". Returns True when taken."""
        if client_id != self.controller_id:
            self.notice(client_id, "Watching only", "another client controls the arm")
            return False
        with self.lock:
            if name == "tracking" and isinstance(value, bool):
                self.input.tracking = value
            elif name == "gripper" and isinstance(value, bool):
                self.input.gripper_closed = value
            elif name == "mode" and value in LIVE_MODES and self.experiment is None:
                self.pipeline.mode = value
            elif name == "reset" and self.experiment is None:
                self._cup_seed += 1
                self.reset()
            else:
                self._ignore(client_id, f"control {name!r} with value {value!r}")
                return False
        return True

    # -- episodes ---------------------------------------------------------------------

    def reset(self, seed: int | None = None, mode: str | None = None) -> None:
        """A new episode: the arm home, a new cup, the pipeline and the proxy reset."""
        with self.lock:
            self._t_offset += self.cell.t + 1.0  # stamps stay increasing across episodes
            state = self.cell.reset(self._cup_seed if seed is None else seed)
            if mode is not None:
                self.pipeline.mode = mode
            self.pipeline.reset()
            self._episode_start = self._t_offset
            self._next_sample = 0.0
            self._plot.clear()
            tcp = state.gripper
            self.input.proxy = Pose(tcp.position.copy(), tcp.wxyz.copy())
            self.input.tracking = False
            self.input.gripper_closed = False
            self.command = None
            if self.config.operator == "simulated":
                self._operator = self._make_operator()
                self._operator.reset(state.robot_state(), self._operator_rng)
            proxy = self.input.proxy
            for view in list(self._views.values()):
                self.post(functools.partial(view.on_reset, proxy))

    def _make_operator(self) -> Any:
        if self.experiment is not None and self.experiment.operator is not None:
            return self.experiment.operator
        from ..operators import FocusedOperator, draw_subject

        return FocusedOperator(subject=draw_subject(self._operator_rng))

    @property
    def episode_time(self) -> float:
        """Time since the episode started (simulated), [s]."""
        return float(self.cell.t)

    def on_sample(self, fn: Callable[[Sample, Command], None]) -> None:
        """Call ``fn(sample, command)`` after every pipeline step (in the loop thread)."""
        self._listeners.append(fn)

    def on_tick(self, fn: Callable[[float, FloatArray], None]) -> None:
        """Call ``fn(episode_time, tcp_position)`` after every 2 ms tick."""
        self._tick_listeners.append(fn)

    # -- the loop ---------------------------------------------------------------------

    def start(self) -> Console:
        """Start the loop thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="aa-console", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop, free the port and close the recording (once; idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self._gate is not None:
            self._gate.stop()
        with contextlib.redirect_stdout(io.StringIO()):
            self._server.stop()
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        if self.bridge is not None:
            self.bridge.close()

    def __enter__(self) -> Console:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        from ..sim.cell import DT

        cfg = self.config
        period = 1.0 / cfg.sample_rate_hz
        frame = 1.0 / cfg.stream_hz
        scale = cfg.time_scale
        max_steps = int(50 * max(1.0, scale))
        wall0, sim0 = time.perf_counter(), self._sim_clock()
        next_frame = wall0
        while not self._stop.is_set():
            now = time.perf_counter()
            with self.lock:
                if self._sim_clock() < sim0:  # an episode was reset: re-anchor
                    wall0, sim0 = now, self._sim_clock()
                behind = (now - wall0) * scale - (self._sim_clock() - sim0)
                steps = 0
                while behind > DT / 2 and steps < max_steps:
                    if self.cell.t + 1e-9 >= self._next_sample:
                        self._step_pipeline()
                        self._next_sample += period
                    self._tick()
                    behind -= DT
                    steps += 1
                if steps == max_steps and behind > 0.1:  # fell behind (a slow machine): drop it
                    wall0, sim0 = now, self._sim_clock()
                if self.experiment is not None:
                    self.experiment.poll()
                if now >= next_frame and self._frame_done.is_set():
                    self._frame_done.clear()
                    frame_data = self._frame_data()
                    self.post(functools.partial(self._stream, frame_data))
                    next_frame = max(next_frame + frame, now)
            time.sleep(0.001)

    def _sim_clock(self) -> float:
        return self._t_offset + self.cell.t

    def _tick(self) -> None:
        cell = self.cell
        if self.command is None:
            cell.follow(None, 0.0, self.input.gripper_closed)
        else:
            cell.step(self.command)
        if self._tick_listeners:
            tcp = cell.tcp_position()
            for fn in self._tick_listeners:
                fn(cell.t, tcp)

    def _step_pipeline(self) -> None:
        robot = self.cell.robot_state()
        t = self._sim_clock()
        if self.config.operator == "simulated":
            s = self._operator.sample(self.cell.t, robot)
            sample = replace(s, t=t)
            pending: list[tuple[str, float]] = []
        else:
            inp = self.input
            head = inp.head if inp.head is not None else _default_head(robot)
            proxy = inp.proxy if inp.proxy is not None else robot.gripper
            sample = Sample(t, head, proxy, inp.tracking, inp.gripper_closed)
            pending, inp.pending = inp.pending, []
        command = self.pipeline.step(sample, robot)
        self.robot = robot
        applied = time.time()
        for kind, received in pending:
            self.latency.append(LatencyRecord(kind, received, applied))
        self.sample, self.command = sample, command
        u = command.user
        self._plot.append((t - self._episode_start, u.alpha, u.distance, u.sigma_n))
        while self._plot and self._plot[-1][0] - self._plot[0][0] > PLOT_SECONDS:
            self._plot.popleft()
        if self.recorder is not None:
            from ..transport.record import record_step

            record_step(self.recorder, sample, command, robot)
        for fn in self._listeners:
            fn(sample, command)

    def _frame_data(self) -> tuple[FloatArray, FloatArray, Sample | None, Command | None]:
        d = self.cell.data
        return d.xpos.copy(), d.xquat.copy(), self.sample, self.command

    def _stream(self, frame: tuple[FloatArray, FloatArray, Sample | None, Command | None]) -> None:
        """Send one frame (on viser's event loop)."""
        xpos, xquat, sample, command = frame
        try:
            with self._server.atomic():
                self.view.update(xpos, xquat)
                if sample is not None and command is not None and self.experiment is None:
                    self.view.show_estimate(sample.head, sample.proxy, command.user, command.shared)
                for view in list(self._views.values()):
                    view.refresh(command)
        finally:
            self._frame_done.set()

    # -- read-outs for views and tests -------------------------------------------------

    def plot_data(self) -> tuple[FloatArray, ...]:
        """The rolling plot: episode time, alpha, d, sigma_n, each shape (n,)."""
        with self.lock:
            if not self._plot:
                return tuple(np.zeros(0) for _ in range(4))
            arr = np.asarray(self._plot, dtype=np.float64)
        return tuple(arr[:, i].copy() for i in range(4))

    def wait(self, seconds: float | None = None) -> None:
        """Serve until Ctrl-C (or for ``seconds``)."""
        end = None if seconds is None else time.monotonic() + seconds
        try:
            while end is None or time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass


def _default_head(robot: Any) -> Pose:
    """Before the browser reports its camera: the operator's place, looking at the cup."""
    head = np.asarray(HEAD_POSITION, dtype=np.float64)
    aim = robot.cups[0].position if robot.cups else robot.gripper.position
    return Pose(head, look_rotation(np.asarray(aim) - head))
