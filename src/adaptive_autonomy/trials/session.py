"""The session loop: operator -> latency -> pipeline -> controller -> cell, on one
simulated clock."""

from __future__ import annotations

import functools
import gc
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..arbitration import SpeedPolicy
from ..autonomy import AutonomyConfig
from ..config import InferenceConfig
from ..errors import ConfigError
from ..geometry import Pose
from ..native import mypyc_attr
from ..operators.base import Operator, not_a_sample, not_an_interval
from ..operators.latency import LatencyModel, LinkFaults
from ..pipeline import Command, Mode, Pipeline, Sample
from ..presets import default_inference, default_inference_speed, default_shared_speed, preset
from ..sim.cell import Cell
from ..stages import ArbitrationStage, AutonomyStage
from ..transport.messages import stamp_seconds
from ..transport.record import record_inputs, record_outputs
from ..watchdog import WatchdogConfig
from .meter import SampleTrace, TrialMeter
from .rollout import Rollout

FloatArray = npt.NDArray[np.float64]


#: The longest episode, [s]: a day (its link's schedule, made up front, takes ~1.7 GB).
MAX_EPISODE_S = 86400.0


@dataclass(frozen=True)
class SessionConfig:
    """Options of a :class:`Session`.

    Attributes:
        mode: "D" (teleoperation), "I" (inference) or "S" (shared).
        seconds: Length of the episode, [s], at most ``MAX_EPISODE_S`` (a day): the
            episode makes its link's schedule (send times, delays, faults) for the whole
            length before it starts, about 20 kB a simulated second.
        sample_rate_hz: The operator's (VR) sample rate, [Hz].
        latency: Delay of the operator link.
        inference: Options of the head-hand inference (default: the recommended
            preset's; :meth:`from_preset` takes another preset whole).
        stop_on_success: End the episode when the task succeeds.
        trace: Keep the per-tick and per-sample traces in the result. ("record" always
            means a bag: the ``recorder`` of :class:`Session`.)
        autonomy: Options of the autonomy side (mode S).
        policy: The speed policy of the arbitration (mode S).
        inference_policy: Mode I's speed rule (None: speed = alpha, the thesis's).
        compare_predictors: In mode S, also run the memory-based and the amnesic
            predictor on the same inputs and trace their predictions.
        feedback_latency: The operator sees the arm through the link: each robot state
            reaches it after a delay drawn from ``latency`` (False: at once).
        watchdog: The input watchdog: the age limit of the newest sample that arrived
            (on the simulated clock) and the controlled stop past it.
        faults: Faults the link injects (loss, duplicates, reordering, bursts, a cut);
            none by default.
        stop_after_look_away: End the episode at the first control tick past the end of
            the operator's look away (its ``distraction_interval``), if it has one:
            nothing later counts in the path while distracted, which is all the oracle
            of the study's floor measures.
        cup: Where the goal cup stands, (x, y) on the table [m], in place of the pose
            the seed draws (a recorded operator's cup: ``aa sim --trace``); None: drawn.
    """

    mode: Mode = Mode.INFERENCE
    seconds: float = 10.0
    sample_rate_hz: float = 90.0
    latency: LatencyModel = field(default_factory=LatencyModel)
    inference: InferenceConfig = field(default_factory=default_inference)
    stop_on_success: bool = True
    trace: bool = False
    autonomy: AutonomyConfig = field(default_factory=AutonomyConfig)
    policy: SpeedPolicy = field(default_factory=default_shared_speed)
    inference_policy: SpeedPolicy | None = field(default_factory=default_inference_speed)
    compare_predictors: bool = False
    feedback_latency: bool = True
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    faults: LinkFaults = field(default_factory=LinkFaults)
    stop_after_look_away: bool = False
    cup: tuple[float, float] | None = None

    @classmethod
    def from_preset(cls, name: str, **options: Any) -> SessionConfig:
        """A configuration with a preset's inference and speed rules, and ``options``."""
        p = preset(name)
        return cls(
            inference=p.inference,
            policy=p.shared_speed,
            inference_policy=p.inference_speed,
            **options,
        )

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode.parse(self.mode))
        if not (math.isfinite(self.seconds) and 0 < self.seconds <= MAX_EPISODE_S):
            raise ConfigError(
                f"seconds must be in (0, {MAX_EPISODE_S:.0f}] (a day: an episode plans its"
                f" link up front, about 20 kB a simulated second), got {self.seconds!r}"
            )
        if not (math.isfinite(self.sample_rate_hz) and 0 < self.sample_rate_hz <= 1000):
            raise ConfigError(f"sample_rate_hz must be in (0, 1000], got {self.sample_rate_hz!r}")
        if self.cup is not None:
            if not (len(self.cup) == 2 and all(math.isfinite(float(v)) for v in self.cup)):
                raise ConfigError(f"cup must be two finite numbers (x, y) [m], got {self.cup!r}")
            object.__setattr__(self, "cup", (float(self.cup[0]), float(self.cup[1])))


@dataclass(frozen=True)
class TickTrace:
    """Per control tick of an episode.

    Attributes:
        t: End of each tick, shape (T,), [s].
        q: Joint positions, shape (T, 6), [rad].
        tcp: Gripper (TCP) position, shape (T, 3), [m].
        speed: The speed scale applied: the command's, through the input watchdog,
            shape (T,).
    """

    t: FloatArray
    q: FloatArray
    tcp: FloatArray
    speed: FloatArray


@dataclass(frozen=True)
class Trace:
    """What a recorded episode traced: per tick and per delivered sample."""

    ticks: TickTrace
    samples: SampleTrace


@dataclass(frozen=True)
class SessionResult:
    """The outcome of one episode.

    Attributes:
        success: The TCP came within the success radius of the cup.
        time_s: Time of the first success (or the episode's end), [s].
        path_length_m: Distance the TCP travelled, [m].
        peak_speed_mps: Highest TCP speed, [m/s].
        mean_alpha: Mean confidence over the delivered samples that the pipeline took
            (not over those it dropped for their stamps: the command before stood).
        samples: Samples delivered to the pipeline.
        ticks: Control ticks run.
        trace: With ``SessionConfig.trace``: the per-tick and per-sample traces.
    """

    success: bool
    time_s: float
    path_length_m: float
    peak_speed_mps: float
    mean_alpha: float
    samples: int
    ticks: int
    trace: Trace | None = None


@mypyc_attr(serializable=True)  # (a compiled build pickles and copies it too)
class Session:
    """Runs one operator episode in the cell.

    The operator makes a sample every ``1 / sample_rate_hz`` seconds from what it sees;
    each sample reaches the pipeline after the link's delay (in order), at the first
    control tick that starts after it arrives; the latest command drives the controller
    every tick (``cell.dt``: 125 Hz by default, the physics at 500 Hz). Everything
    random draws from one seed.

    Args:
        cell: The work cell.
        operator: The simulated operator.
        config: Options.
        recorder: A :class:`~adaptive_autonomy.transport.record.BagRecorder` to record
            every topic of the thesis's graph to (stamped with the simulated clock).
        listeners: Called as ``listener(sample, command, robot)`` after each pipeline
            step, with the robot state the step saw.
    """

    def __init__(
        self,
        cell: Cell,
        operator: Operator,
        config: SessionConfig | None = None,
        recorder: Any = None,
        listeners: Sequence[Callable[[Sample, Command, Any], None]] = (),
    ):
        self.cell = cell
        self.operator = operator
        self.config = config if config is not None else SessionConfig()
        self.recorder = recorder
        self.listeners = list(listeners)

    def run(
        self,
        seed: int = 0,
        progress: Callable[[float, float], None] | None = None,
        meter: TrialMeter | None = None,
    ) -> SessionResult:
        """Run an episode; the same seed gives the same episode, bit for bit.

        Args:
            seed: Seeds the cup's pose, the operator's noise and the link's delays.
            progress: Called with (simulated seconds done, total) every simulated second.
            meter: Fed every delivered sample and every tick, with whether the operator
                was looking away then (made when ``SessionConfig.trace`` is set).

        The episode runs with Python's cyclic garbage collector paused (as it was
        after): it is bounded, its objects go by reference counting, and the
        collector's passes over the short-lived tuples of each sample took a tenth of
        a study trial's time. It changes no number.
        """
        was_enabled = gc.isenabled()
        gc.disable()
        try:
            return self._run(seed, progress, meter)
        finally:
            if was_enabled:
                gc.enable()

    def _run(
        self,
        seed: int,
        progress: Callable[[float, float], None] | None,
        meter: TrialMeter | None,
    ) -> SessionResult:
        cfg = self.config
        root = np.random.SeedSequence(seed)
        streams = root.spawn(5)  # (the first ones as they were before the later ones)
        cup_rng, op_rng, link_rng, back_rng, fault_rng = (np.random.default_rng(s) for s in streams)
        cell = self.cell
        state = cell.reset(cup_rng)
        if cfg.cup is not None:  # (at the height the cup stands at)
            state = cell.place_cup(np.array([*cfg.cup, state.cup.position[2]]))
        # The operator is the user's code: what it returns is checked here, not trusted to
        # its annotations (``Any``: no check of the compiled modules' before these).
        operator: Any = self.operator
        operator.reset(state.robot_state(), op_rng)
        if meter is None and cfg.trace:
            meter = TrialMeter()
        interval = operator.distraction_interval()
        wrong = not_an_interval(self.operator, interval)
        if wrong is not None:
            raise TypeError(wrong)
        start, end = (math.inf, math.inf) if interval is None else map(float, interval)
        stop_at = end if cfg.stop_after_look_away else math.inf
        dt = cell.dt
        ticks = round(cfg.seconds / dt)
        period = 1.0 / cfg.sample_rate_hz
        n_samples = math.floor(cfg.seconds / period) + 1
        sends, send_at = _send_times(period, n_samples)
        arrivals = cfg.latency.arrivals(sends, link_rng)
        # What the link delivers, in arrival order: (arrival, sample index); the faults
        # lose, repeat and reorder samples (none by default: each sample once, in order).
        plan = cfg.faults.schedule(sends, arrivals, period, fault_rng)
        # The operator sees the arm through the link too: each robot state reaches it
        # after a delay of its own (``feedback_latency``).
        seen_at = cfg.latency.arrivals(sends, back_rng) if cfg.feedback_latency else sends
        views: deque[tuple[float, Any]] = deque()
        view = state.robot_state()
        rollout = self._rollout(state.gripper, meter, lambda t: start <= t < end)
        command = rollout.command
        assert command is not None  # the hold command _rollout starts with
        made: list[Sample] = []
        shown: Sample | None = None  # the last sample delivered: the markers show it
        next_send = next_delivery = delivered = taken = done = 0
        alpha_sum = path = peak = 0.0
        success_t: float | None = None
        px, py, pz = cell.tcp_position().tolist()
        rec = _TickTracer(ticks, dt) if cfg.trace else None
        every_second = max(1, round(1.0 / dt))
        for tick in range(ticks):
            now = tick * dt
            if progress is not None and tick % every_second == 0:
                progress(now, cfg.seconds)
            robot = None  # this tick's robot state, made once when needed
            if next_send < n_samples and send_at[next_send] <= now + 1e-12:
                robot = cell.robot_state()
                views.append((float(seen_at[next_send]), robot))
                while views and views[0][0] <= now + 1e-12:
                    view = views.popleft()[1]
                while next_send < n_samples and send_at[next_send] <= now + 1e-12:
                    sample = operator.sample(send_at[next_send], view)
                    if (
                        type(sample) is not Sample
                        or type(sample.head) is not Pose
                        or type(sample.proxy) is not Pose
                    ):  # the exact types first, as cheap as it gets; subclasses pass too
                        wrong = not_a_sample(self.operator, sample)
                        if wrong is not None:
                            raise TypeError(wrong)
                    made.append(sample)
                    next_send += 1
                    if self.recorder is not None:
                        record_inputs(self.recorder, sample)
            if next_delivery < len(plan) and plan[next_delivery][0] <= now + 1e-12:
                if robot is None:
                    robot = cell.robot_state()
                while next_delivery < len(plan) and plan[next_delivery][0] <= now + 1e-12:
                    arrived, index = plan[next_delivery]
                    next_delivery += 1
                    sample = made[index]
                    command = rollout.deliver(sample, robot, received=arrived)
                    delivered += 1
                    if not command.dropped:  # (a dropped one's command stands)
                        alpha_sum += command.user.alpha
                        taken += 1
                shown = sample
            t_end = (tick + 1) * dt
            tcp = rollout.tick(t_end, now=now)
            tx, ty, tz = tcp.tolist()
            dx, dy, dz = tx - px, ty - py, tz - pz
            step = math.sqrt(dx * dx + dy * dy + dz * dz)
            path += step
            peak = max(peak, step / dt)
            px, py, pz = tx, ty, tz
            if rec is not None:
                rec.add(tick, cell.data.qpos[cell.controller.qadr], tcp, rollout.applied_speed)
            done = tick + 1
            if success_t is None and cell.success():
                success_t = t_end
                if cfg.stop_on_success:
                    break
            if now >= stop_at:  # (this tick and every later one are past the look away)
                break
        if shown is not None:  # the markers (no collisions: they do not touch the physics)
            self._show(shown, command)
        trace = None
        if rec is not None and meter is not None:
            trace = Trace(rec.trace(done), meter.trace())
        return SessionResult(
            success=success_t is not None,
            time_s=success_t if success_t is not None else done * dt,
            path_length_m=path,
            peak_speed_mps=peak,
            mean_alpha=alpha_sum / taken if taken else 0.0,
            samples=delivered,
            ticks=done,
            trace=trace,
        )

    def _rollout(
        self, gripper: Pose, meter: TrialMeter | None, distracted: Callable[[float], bool]
    ) -> Rollout:
        """A fresh pipeline on the cell, holding the gripper where it is, with the
        recorder, the meter and the listeners listening."""
        cfg = self.config
        pipeline = Pipeline(
            cfg.mode,
            cfg.inference,
            AutonomyStage(cfg.autonomy, compare=cfg.compare_predictors),
            ArbitrationStage(cfg.policy, cfg.inference_policy),
        )
        rollout = Rollout(self.cell, pipeline, cfg.watchdog)
        rollout.command = Command(0.0, pipeline.mode, gripper, 0.0, False, pipeline.inference.last)
        if self.recorder is not None:
            rollout.sample_listeners.append(functools.partial(record_outputs, self.recorder))
        if meter is not None:
            meter.attach(rollout, distracted)
        rollout.sample_listeners.extend(self.listeners)
        return rollout

    def _show(self, sample: Sample, command: Command) -> None:
        """Move the scene's markers to the latest sample and estimate (at the end of an
        episode, for a render of it: they are mocap bodies without collisions)."""
        cell = self.cell
        cell.set_marker("head", sample.head)
        cell.set_marker("proxy", sample.proxy)
        cell.set_marker("inferred_target", command.user.target)
        rubber = command.user.rubber
        cell.set_marker("rubber_target", Pose(rubber.position, rubber.wxyz))


@functools.lru_cache(maxsize=8)
def _send_times(period: float, n: int) -> tuple[FloatArray, tuple[float, ...]]:
    """The times the operator sends its ``n`` samples at, as a message header holds them
    (so that a recording replays exactly): read-only, and as floats (compared every
    tick: floats, not numpy scalars). The same for every episode of a rate and length."""
    sends = np.array([stamp_seconds(k * period) for k in range(n)])
    sends.setflags(write=False)
    return sends, tuple(sends.tolist())


@mypyc_attr(serializable=True)  # (a compiled build pickles and copies it too)
class _TickTracer:
    """Per-tick arrays of a recorded episode."""

    def __init__(self, ticks: int, dt: float):
        self.dt = dt
        self.q = np.empty((ticks, 6))
        self.tcp = np.empty((ticks, 3))
        self.speed = np.empty(ticks)

    def add(self, tick: int, q: FloatArray, tcp: FloatArray, speed: float) -> None:
        self.q[tick], self.tcp[tick], self.speed[tick] = q, tcp, speed

    def trace(self, done: int) -> TickTrace:
        t = (np.arange(done, dtype=np.float64) + 1.0) * self.dt
        return TickTrace(t, self.q[:done], self.tcp[:done], self.speed[:done])
