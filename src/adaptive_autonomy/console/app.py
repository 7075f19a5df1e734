"""The operator console: the simulated cell, the pipeline and a viser server.

One loop thread runs the cell in real time at 500 Hz and, at the operator's sample rate
(and at once for each headset frame), turns the controlling browser's camera (the head)
and the proxy gizmo, or the headset's head and controller, into a
:class:`~adaptive_autonomy.pipeline.Sample` for :meth:`Pipeline.step
<adaptive_autonomy.pipeline.Pipeline.step>`, like every other driver. It streams the
scene to the browsers at ``stream_hz``. viser's callbacks only store input (after
checking it); the loop is the only writer of the cell and the pipeline.
"""

from __future__ import annotations

import contextlib
import functools
import io
import itertools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from ..geometry import Pose
from ..operators.models import HEAD_POSITION
from ..pipeline import Command, Pipeline, RobotState, Sample
from ..presets import preset
from ..quaternion import look_rotation
from ..stages import ArbitrationStage, AutonomyStage
from ..trials.rollout import Rollout
from .config import (
    CAMERA_START,
    PLOT_SECONDS,
    ConsoleConfig,
    Input,
    LatencyRecord,
    new_token,
)
from .inputs import ClientInput
from .server import make_server, post
from .xr_input import XrInput

FloatArray = npt.NDArray[np.float64]
log = logging.getLogger(__name__)
#: The start view looks at the point this far along the proxy's ray, [m].
START_LOOK_AHEAD_M = 0.3
#: Draws of a new cup's place until one is in the operator's view.
CUP_DRAWS = 20
#: A camera is kept at least this far above the table top (no view from under it), [m].
MIN_EYE_ABOVE_TABLE_M = 0.05


def machine_addresses(ipv6: bool = False) -> list[str]:
    """This machine's addresses, loopback first (from the interfaces, as ``ip`` lists
    them; the host name's addresses where ``ip`` is missing). Nothing is sent anywhere."""
    import ipaddress
    import shutil
    import socket
    import subprocess

    found: list[str] = []
    ip = shutil.which("ip")
    if ip is not None:
        try:
            out = subprocess.run([ip, "-o", "addr", "show"], capture_output=True, text=True,
                                 timeout=5).stdout  # fmt: skip
        except (OSError, subprocess.SubprocessError):
            out = ""
        for line in out.splitlines():
            parts = line.split()
            for kind, value in itertools.pairwise(parts):
                if kind in ("inet", "inet6"):
                    found.append(value.split("/")[0])
    if not found:
        try:
            found = [str(a[4][0]) for a in socket.getaddrinfo(socket.gethostname(), None)]
        except OSError:
            found = []
    out_: list[str] = []
    for a in ["127.0.0.1", *found]:
        try:
            addr = ipaddress.ip_address(a)
        except ValueError:
            continue
        if addr.version == 6 and (not ipv6 or addr.is_link_local):
            continue
        if a not in out_:
            out_.append(a)
    return out_


class Console(ClientInput, XrInput):
    """The console's server and loop. Use :meth:`start` and :meth:`stop` (or ``with``).

    Args:
        config: Options.
        cell: The simulated cell (made when None).
    """

    def __init__(self, config: ConsoleConfig | None = None, cell: Any = None):
        self.config = config if config is not None else ConsoleConfig()
        cfg = self.config
        if cell is None:
            from ..sim import Cell, CellConfig

            # The controller at 500 Hz, not the study's 125 Hz: in real time each tick
            # is a chance for a headset frame to reach the pipeline (docs/sim.md).
            cell = Cell(CellConfig(substeps=1))
        self.cell = cell
        # In experiment mode the S trials run both predictors too, as the simulated
        # study's do, for the paired comparison in trials.csv.
        speeds = preset(cfg.preset)
        pipeline = Pipeline(
            cfg.mode,
            cfg.inference,
            AutonomyStage(compare=cfg.experiment),
            ArbitrationStage(speeds.shared_speed, speeds.inference_speed),
        )
        # The rollout loop's body; this console paces it on the wall clock.
        self.rollout = Rollout(cell, pipeline, cfg.watchdog)
        self.rollout.sample_listeners.append(self._on_step)
        self.robot: RobotState | None = None  # as the latest pipeline step saw it
        self.token: str | None = None
        if cfg.needs_token():
            self.token = cfg.token if cfg.token is not None else new_token()
        self.lock = threading.RLock()
        self.input = Input()
        self.sample: Sample | None = None
        self.ignored_inputs = 0
        self.stops = 0  # controlled stops for stale input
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
        self.recorder: Any = None
        if cfg.record is not None:
            from ..transport.record import BagRecorder, record_step

            self.recorder = BagRecorder(cfg.record)
            self.rollout.sample_listeners.append(functools.partial(record_step, self.recorder))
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
                ZenohNode(
                    "vr_rig",
                    listen=list(cfg.zenoh_listen),
                    connect=list(cfg.zenoh_connect),
                    domain=cfg.zenoh_domain,
                    distro=cfg.zenoh_distro,
                )
            )
        if self.bridge is not None:
            self.on_sample(self.bridge)
        self.fingerprint: str | None = None  # of the TLS certificate, under TLS
        self._init_xr()
        from .xr import XrServer

        self._xr = XrServer(self, stream_hz=min(cfg.stream_hz, 60.0))
        try:
            self._server, self._gate = self._serve()
        except BaseException:
            self._xr.stop()
            raise
        from .scene import CellView

        self.view = CellView(self._server.scene, self.cell.model)
        self.experiment: Any = None
        if cfg.experiment:
            from .experiment import Experiment

            self.experiment = Experiment(self)
        self.reset()

    # -- server ----------------------------------------------------------------------

    def _serve(self) -> tuple[Any, Any]:
        cfg = self.config
        # The view starts on the proxy's ray (the gripper's +x, where the gizmo starts),
        # so that head and hand agree and alpha begins high.
        grip = self.cell.robot_state().gripper
        ahead = grip.position + START_LOOK_AHEAD_M * grip.forward()
        look_at = (float(ahead[0]), float(ahead[1]), float(ahead[2]))
        self.start_view: tuple[tuple[float, float, float], tuple[float, float, float]] = (
            CAMERA_START,
            look_at,
        )
        server, gate, self.fingerprint = make_server(
            cfg, self.token, look_at=look_at, xr_port=self._xr.port
        )
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        return server, gate

    def reset_view(self, client: Any) -> None:
        """Put a client's camera back at the start (the operator's place, on the
        proxy's ray)."""
        position, look_at = self.start_view

        def move() -> None:
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = position
            client.camera.look_at = look_at

        self.post(move)

    def keep_above_table(self, client: Any) -> bool:
        """Lift a camera that orbited under the table top back above it; True when it
        did."""
        x, y, z = (float(v) for v in client.camera.position)
        low = float(self.cell.config.scene.table_top) + MIN_EYE_ABOVE_TABLE_M
        if z >= low - 1e-3:  # (the lifted camera comes back a rounding below ``low``)
            return False
        self.post(lambda: setattr(client.camera, "position", (x, y, low)))
        return True

    @property
    def port(self) -> int:
        """The port the console listens on."""
        return int(self._gate.port)

    @property
    def url(self) -> str:
        """The URL to open (with the token when one is needed)."""
        return self.urls()[0]

    @property
    def xr_url(self) -> str:
        """The headset page's URL (with the token when one is needed)."""
        return self.urls(page="xr")[0]

    def urls(self, page: str = "") -> list[str]:
        """The URLs that reach the console (``page="xr"``: its headset page): for a
        wildcard address (0.0.0.0, ::) one per address of this machine (the wildcard
        itself opens nowhere), else the one."""
        hosts = [self.config.host]
        if self.config.host in ("0.0.0.0", "::", ""):
            hosts = machine_addresses(ipv6=self.config.host == "::")
        scheme = "https" if self.config.tls else "http"
        query = f"?token={self.token}" if self.token is not None else ""
        return [
            f"{scheme}://{f'[{h}]' if ':' in h else h}:{self.port}/{page}{query}" for h in hosts
        ]

    @property
    def server(self) -> Any:
        """The viser server."""
        return self._server

    def post(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` (something that writes to viser) on viser's event loop
        (:func:`~.server.post`)."""
        post(self._server, fn)

    # -- episodes ---------------------------------------------------------------------

    def reset(self, seed: int | None = None, mode: str | None = None) -> None:
        """A new episode: the arm home, a new cup, the pipeline and the proxy reset."""
        with self.lock:
            self._t_offset += self.cell.t + 1.0  # stamps stay increasing across episodes
            first = self._cup_seed if seed is None else seed
            state = self.cell.reset(first)
            for k in range(1, CUP_DRAWS):  # a cup the arm hides from the operator: again
                if self.cup_in_view():
                    break
                state = self.cell.reset(first + 7919 * k)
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
            self.rollout.command = None
            if self.config.operator == "simulated":
                self._operator = self._make_operator()
                self._operator.reset(state.robot_state(), self._operator_rng)
            proxy = self.input.proxy
            for view in list(self._views.values()):
                self.post(functools.partial(view.on_reset, proxy))

    def cup_in_view(self) -> bool:
        """True when the operator's start view sees the cup's grasp point (the first geom
        on the line from the eye to it is the cup's, not the arm's)."""
        import mujoco

        m, d = self.cell.model, self.cell.data
        eye = np.asarray(CAMERA_START, dtype=np.float64)
        to = self.cell.cup_pose().position - eye
        hit = np.array([-1], dtype=np.int32)
        groups = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)  # not the markers
        mujoco.mj_ray(m, d, eye, to / np.linalg.norm(to), groups, 1, -1, hit)
        return bool(hit[0] >= 0 and m.geom_bodyid[hit[0]] == m.body("cup").id)

    def _make_operator(self) -> Any:
        if self.experiment is not None and self.experiment.operator is not None:
            return self.experiment.operator
        from ..operators import FocusedOperator, draw_subject

        return FocusedOperator(subject=draw_subject(self._operator_rng))

    @property
    def episode_time(self) -> float:
        """Time since the episode started (simulated), [s]."""
        return float(self.cell.t)

    @property
    def pipeline(self) -> Pipeline:
        """The pipeline the loop steps."""
        return self.rollout.pipeline

    @property
    def command(self) -> Command | None:
        """The latest command (None before the episode's first sample)."""
        return self.rollout.command

    def on_sample(self, fn: Callable[[Sample, Command], None]) -> None:
        """Call ``fn(sample, command)`` after every pipeline step (in the loop thread)."""
        self.rollout.sample_listeners.append(lambda s, c, r: fn(s, c))

    def on_tick(self, fn: Callable[[float, FloatArray], None]) -> None:
        """Call ``fn(episode_time, tcp_position)`` after every control tick (2 ms)."""
        self.rollout.tick_listeners.append(fn)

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
        self._gate.stop()
        self._xr.stop()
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
        cfg = self.config
        dt = self.cell.dt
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
                while behind > dt / 2 and steps < max_steps:
                    if self.input.xr_frame:  # a headset frame: step at once, then
                        self.input.xr_frame = False  # resample at 90 Hz until the next
                        self._step_pipeline()
                        self._next_sample = self.cell.t + period
                    elif self.cell.t + 1e-9 >= self._next_sample:
                        self._step_pipeline()
                        self._next_sample += period
                    self._tick()
                    behind -= dt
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
        rollout = self.rollout
        was_stale = rollout.watchdog.stale
        rollout.tick(gripper_closed=self.input.gripper_closed, now=time.monotonic())
        command = rollout.command
        if rollout.watchdog.stale and not was_stale and command is not None and command.speed > 0:
            self.stops += 1
            log.warning(
                "console: stale input: the controlling browser sent nothing for %g s; "
                "stopping the arm", self.config.watchdog.max_age_s,
            )  # fmt: skip

    def _step_pipeline(self) -> None:
        robot = self.cell.robot_state()
        t = self._sim_clock()
        received = self.input.last_at  # the watchdog's input age: the browser's
        if self.config.operator == "simulated":
            s = self._operator.sample(self.cell.t, robot)
            sample = replace(s, t=t)
            pending: list[tuple[str, float]] = []
            received = time.monotonic()  # in the process: always fresh
        else:
            inp = self.input
            head = inp.head if inp.head is not None else _default_head(robot)
            proxy = inp.proxy if inp.proxy is not None else robot.gripper
            sample = Sample(t, head, proxy, inp.tracking, inp.gripper_closed)
            pending, inp.pending = inp.pending, []
        self.rollout.deliver(sample, robot, received=received)
        applied = time.time()
        for kind, received in pending:
            self.latency.append(LatencyRecord(kind, received, applied))

    def _on_step(self, sample: Sample, command: Command, robot: RobotState) -> None:
        """The console's own view of each step: the latest sample and robot state, the
        rolling plot."""
        self.robot, self.sample = robot, sample
        u = command.user
        self._plot.append((sample.t - self._episode_start, u.alpha, u.distance, u.sigma_n))
        while self._plot and self._plot[-1][0] - self._plot[0][0] > PLOT_SECONDS:
            self._plot.popleft()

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
