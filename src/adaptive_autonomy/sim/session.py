"""The session loop: operator -> latency -> pipeline -> controller -> cell, on one
simulated clock."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..arbitration import SpeedPolicy, friendliness, helpfulness
from ..autonomy import AutonomyConfig
from ..config import InferenceConfig
from ..errors import ConfigError
from ..geometry import Pose
from ..operators.base import Operator
from ..operators.latency import LatencyModel
from ..pipeline import Command, Mode, Pipeline, Sample
from ..stages import ArbitrationStage, AutonomyStage
from ..transport.messages import stamp_seconds
from ..transport.record import record_inputs, record_outputs
from .cell import DT, Cell

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SessionConfig:
    """Options of a :class:`Session`.

    Attributes:
        mode: "D" (teleoperation), "I" (inference) or "S" (shared).
        seconds: Length of the episode, [s].
        sample_rate_hz: The operator's (VR) sample rate, [Hz].
        latency: Delay of the operator link.
        inference: Options of the head-hand inference.
        stop_on_success: End the episode when the task succeeds.
        record: Keep a per-tick trace (joint positions, TCP, speed) in the result.
        autonomy: Options of the autonomy side (mode S).
        policy: The speed policy of the arbitration (mode S).
        compare_predictors: In mode S, also run the memory-based and the amnesic
            predictor on the same inputs and trace their predictions.
    """

    mode: str = "I"
    seconds: float = 10.0
    sample_rate_hz: float = 90.0
    latency: LatencyModel = field(default_factory=LatencyModel)
    inference: InferenceConfig = field(default_factory=InferenceConfig)
    stop_on_success: bool = True
    record: bool = False
    autonomy: AutonomyConfig = field(default_factory=AutonomyConfig)
    policy: SpeedPolicy = field(default_factory=SpeedPolicy)
    compare_predictors: bool = False

    def __post_init__(self) -> None:
        Mode.parse(self.mode)
        if not (math.isfinite(self.seconds) and self.seconds > 0):
            raise ConfigError(f"seconds must be > 0, got {self.seconds!r}")
        if not (math.isfinite(self.sample_rate_hz) and 0 < self.sample_rate_hz <= 1000):
            raise ConfigError(f"sample_rate_hz must be in (0, 1000], got {self.sample_rate_hz!r}")


@dataclass(frozen=True)
class SessionResult:
    """The outcome of one episode.

    Attributes:
        success: The TCP came within the success radius of the cup.
        time_s: Time of the first success (or the episode's end), [s].
        path_length_m: Distance the TCP travelled, [m].
        peak_speed_mps: Highest TCP speed, [m/s].
        mean_alpha: Mean confidence over the delivered samples.
        samples: Samples delivered to the pipeline.
        ticks: Control ticks run.
        trace: Per-tick arrays when recording: "t", "q" (ticks, 6), "tcp" (ticks, 3),
            "speed" (the commanded speed scale); and per delivered sample: "sample_t",
            "alpha", "distance", "sigma_n", "distracted" (1 while the operator looked
            away, when the operator model says so; else 0), and in mode S "auto_alpha",
            "helpfulness", "friendliness" and "predicted_goal" (index of the most probable
            cup; the operator reaches cup 0), and with ``compare_predictors``
            "predicted_goal_memory" and "predicted_goal_amnesic"; NaN where not computed.
    """

    success: bool
    time_s: float
    path_length_m: float
    peak_speed_mps: float
    mean_alpha: float
    samples: int
    ticks: int
    trace: dict[str, npt.NDArray[np.floating]] = field(default_factory=dict)


class Session:
    """Runs one operator episode in the cell.

    The operator makes a sample every ``1 / sample_rate_hz`` seconds from what it sees;
    each sample reaches the pipeline after the link's delay (in order); the latest
    command drives the controller at 500 Hz. Everything random draws from one seed.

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
        self, seed: int = 0, progress: Callable[[float, float], None] | None = None
    ) -> SessionResult:
        """Run an episode; the same seed gives the same episode, bit for bit.

        Args:
            seed: Seeds the cup's pose, the operator's noise and the link's delays.
            progress: Called with (simulated seconds done, total) every simulated second.
        """
        cfg = self.config
        root = np.random.SeedSequence(seed)
        cup_rng, op_rng, link_rng = (np.random.default_rng(s) for s in root.spawn(3))
        cell = self.cell
        state = cell.reset(cup_rng)
        self.operator.reset(state.robot_state(), op_rng)
        pipeline = Pipeline(
            cfg.mode,
            cfg.inference,
            AutonomyStage(cfg.autonomy, compare=cfg.compare_predictors),
            ArbitrationStage(cfg.policy),
        )
        ticks = round(cfg.seconds / DT)
        period = 1.0 / cfg.sample_rate_hz
        n_samples = math.floor(cfg.seconds / period) + 1
        # Sample times as a message header holds them, so that a recording replays exactly.
        sends = np.array([stamp_seconds(k * period) for k in range(n_samples)])
        arrivals = cfg.latency.arrivals(sends, link_rng)
        hold = state.gripper
        command = Command(0.0, pipeline.mode, hold, 0.0, False, pipeline.inference.last)
        queue: deque[tuple[float, Sample]] = deque()
        per_sample: list[tuple[float, ...]] = []
        looks_away = getattr(self.operator, "distracted_at", None)
        next_send = 0
        delivered = 0
        alpha_sum = 0.0
        path = 0.0
        peak = 0.0
        success_t: float | None = None
        prev = cell.tcp_position().copy()
        rec_q = np.empty((ticks, 6)) if cfg.record else None
        rec_tcp = np.empty((ticks, 3)) if cfg.record else None
        rec_speed = np.empty(ticks) if cfg.record else None
        done = 0
        for tick in range(ticks):
            now = tick * DT
            if progress is not None and tick % 500 == 0:
                progress(now, cfg.seconds)
            if next_send < n_samples and sends[next_send] <= now + 1e-12:
                robot = cell.robot_state()
                while next_send < n_samples and sends[next_send] <= now + 1e-12:
                    sample = self.operator.sample(float(sends[next_send]), robot)
                    queue.append((float(arrivals[next_send]), sample))
                    next_send += 1
                    if self.recorder is not None:
                        record_inputs(self.recorder, sample)
            if queue and queue[0][0] <= now + 1e-12:
                robot = cell.robot_state()
                while queue and queue[0][0] <= now + 1e-12:
                    _, sample = queue.popleft()
                    command = pipeline.step(sample, robot)
                    delivered += 1
                    alpha_sum += command.user.alpha
                    if self.recorder is not None:
                        record_outputs(self.recorder, sample, command, robot)
                    for listener in self.listeners:
                        listener(sample, command, robot)
                    if cfg.record:
                        away = float(looks_away(sample.t)) if looks_away is not None else 0.0
                        u = command.user
                        per_sample.append(
                            (
                                sample.t,
                                u.alpha,
                                u.distance,
                                u.sigma_n,
                                away,
                                *shared_sample_metrics(command, robot),
                            )
                        )
                self._show(sample, command)
            cell.step(command)
            tcp = cell.tcp_position()
            dx, dy, dz = (tcp - prev).tolist()
            step = math.sqrt(dx * dx + dy * dy + dz * dz)
            path += step
            peak = max(peak, step / DT)
            prev[:] = tcp
            if rec_q is not None and rec_tcp is not None and rec_speed is not None:
                rec_q[tick] = cell.data.qpos[cell.controller.qadr]
                rec_tcp[tick] = tcp
                rec_speed[tick] = command.speed
            done = tick + 1
            if success_t is None and cell.success():
                success_t = (tick + 1) * DT
                if cfg.stop_on_success:
                    break
        trace: dict[str, npt.NDArray[np.floating]] = {}
        if rec_q is not None and rec_tcp is not None and rec_speed is not None:
            samples = np.array(per_sample, dtype=np.float64).reshape(-1, 11)
            trace = {
                "t": (np.arange(done) + 1) * DT,
                "q": rec_q[:done],
                "tcp": rec_tcp[:done],
                "speed": rec_speed[:done],
                "sample_t": samples[:, 0],
                "alpha": samples[:, 1],
                "distance": samples[:, 2],
                "sigma_n": samples[:, 3],
                "distracted": samples[:, 4],
                "auto_alpha": samples[:, 5],
                "helpfulness": samples[:, 6],
                "friendliness": samples[:, 7],
                "predicted_goal": samples[:, 8],
                "predicted_goal_memory": samples[:, 9],
                "predicted_goal_amnesic": samples[:, 10],
            }
        return SessionResult(
            success=success_t is not None,
            time_s=success_t if success_t is not None else done * DT,
            path_length_m=path,
            peak_speed_mps=peak,
            mean_alpha=alpha_sum / delivered if delivered else 0.0,
            samples=delivered,
            ticks=done,
            trace=trace,
        )

    def _show(self, sample: Sample, command: Command) -> None:
        """Move the scene's markers to the latest sample and estimate."""
        cell = self.cell
        cell.set_marker("head", sample.head)
        cell.set_marker("proxy", sample.proxy)
        cell.set_marker("inferred_target", command.user.target)
        rubber = command.user.rubber
        cell.set_marker("rubber_target", Pose(rubber.position, rubber.wxyz))


#: The fields of :func:`shared_sample_metrics`, as a mode-S trace names them.
SHARED_SAMPLE_FIELDS = (
    "auto_alpha",
    "helpfulness",
    "friendliness",
    "predicted_goal",
    "predicted_goal_memory",
    "predicted_goal_amnesic",
)
_NO_SHARED = (math.nan,) * len(SHARED_SAMPLE_FIELDS)


def shared_sample_metrics(command: Command, robot: Any) -> tuple[float, ...]:
    """auto_alpha, helpfulness, friendliness, the predicted goal, and the goals the two
    compared predictors pick, of a mode-S command (the true goal is the first cup); NaN
    where not computed."""
    step = command.shared
    if step is None or step.auto is None or not robot.cups:
        return _NO_SHARED
    grip = robot.gripper.position
    auto = step.auto
    help_ = helpfulness(auto.alpha, auto.target.position, grip, robot.cups[0].position)
    friend = friendliness(command.user.rubber.position, command.target.position, grip)
    c = step.compared
    return (
        auto.alpha,
        help_,
        friend,
        float(auto.goal),
        float(c.get("memory", math.nan)),
        float(c.get("amnesic", math.nan)),
    )
