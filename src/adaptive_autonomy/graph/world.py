"""The nodes that stand in for the world: the simulated cell (/sim_ros_interface) and a
simulated operator (/vr_rig)."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from ..geometry import Pose
from ..modes import Mode
from ..transport import topics
from ..watchdog import Watchdog
from .nodes import RobotView, _Node


class SimNode(_Node):
    """/sim_ros_interface: the MuJoCo cell in real time (500 Hz), following
    /aa_shared/target at the speed /aa_shared/confidence sets (holding until both have
    come); publishes GripperPose and a pose per cup at ``state_rate_hz``, stamped with
    the bus's clock. Each new episode places the cups anew (seed, seed + 1, ...). Prints
    ``gripper x y z cup x y z`` (the first cup) twice a second.

    An input watchdog (:mod:`~adaptive_autonomy.watchdog`, ``input_timeout_s`` and
    ``stop_s``) on the node's own monotonic clock: when no /aa_shared/target has come
    for ``input_timeout_s``, the arm comes to a controlled stop until one comes; it
    says so once per stop."""

    name = "sim_ros_interface"
    subscribes: tuple[str, ...] = (
        topics.SHARED_TARGET,
        topics.SHARED_CONFIDENCE,
        topics.MODE,
    )
    publishes: tuple[str, ...] = (
        topics.GRIPPER,
        *topics.CUPS,
    )
    uses: tuple[str, ...] = (
        "cups",
        "seed",
        "state_rate_hz",
        "input_timeout_s",
        "stop_s",
    )

    def start(self) -> None:
        from ..sim import Cell, CellConfig
        from ..sim.scene import SceneConfig

        super().start()
        # The controller at 500 Hz in real time, as the console's (docs/sim.md).
        self.cell = Cell(CellConfig(scene=SceneConfig(cups=self.options.cups), substeps=1))
        self.cell.reset(self.options.seed)
        self.target: Pose | None = None
        self.speed = 0.0
        self.watchdog = Watchdog(self.options.watchdog)
        self.stops = 0
        self._gripper = self.bus.publisher(topics.GRIPPER)
        self._cups = [self.bus.publisher(n) for n in topics.CUPS[: self.options.cups]]
        self.bus.subscribe(topics.SHARED_TARGET, self._on_target)
        self.bus.subscribe(topics.SHARED_CONFIDENCE, self._on_speed)

    def _on_target(self, _: float | None, values: Any) -> None:
        if self._finite(values):
            pose = Pose(values[:3], values[3:])
            with self.lock:
                self.target = pose
                self.watchdog.feed(time.monotonic())

    def _on_speed(self, _: float | None, value: float) -> None:
        self.speed = value if math.isfinite(value) else 0.0

    def new_episode(self, mode: Mode) -> None:
        self.cell.reset(self.options.seed + self.episodes)
        self.target, self.speed = None, 0.0
        self.watchdog.reset()

    def run(self, stop: threading.Event) -> None:
        """Step the cell in real time until ``stop`` is set."""
        dt = self.cell.dt
        every = max(1, round(1.0 / (dt * self.options.state_rate_hz)))
        report = round(0.5 / dt)
        start = time.monotonic()
        tick = 0
        while not stop.is_set():
            with self.lock:
                was_stale = self.watchdog.stale
                speed = self.watchdog.speed(
                    time.monotonic(), self.speed, self.cell.controller.speed_fraction
                )
                if self.watchdog.stale and not was_stale:
                    self.stops += 1
                    print(
                        f"sim_ros_interface: stale input: no /aa_shared/target for "
                        f"{self.options.input_timeout_s:g} s, stopping", flush=True,
                    )  # fmt: skip
                self.cell.follow(self.target, speed)
                tick += 1
                if tick % every == 0:
                    now = self.bus.now()
                    self._publish(self._gripper, self.cell.tcp_pose(), now)
                    for pub, cup in zip(self._cups, self.cell.cup_poses(), strict=False):
                        self._publish(pub, cup, now)
                if tick % report == 0:
                    g = self.cell.tcp_position().tolist()
                    c = self.cell.cup_poses()[0].position.tolist()
                    xyz = " ".join(f"{v:.4f}" for v in g), " ".join(f"{v:.4f}" for v in c)
                    print(f"gripper {xyz[0]} cup {xyz[1]}", flush=True)
            lag = tick * dt - (time.monotonic() - start)
            if lag > 0:
                time.sleep(lag)

    @staticmethod
    def _publish(pub: Any, pose: Pose, stamp: float) -> None:
        pub.pose((*pose.position.tolist(), *pose.wxyz.tolist()), stamp)


class VrRigNode(_Node):
    """/vr_rig without a console (the console publishes as /vr_rig itself): a simulated
    focused operator reaching for the first cup that sim_ros_interface publishes, at
    ``sample_rate_hz``, head and proxy stamped alike with the bus's clock. It waits for
    the scene; each new episode starts the reach again."""

    name = "vr_rig"
    subscribes: tuple[str, ...] = (
        topics.GRIPPER,
        *topics.CUPS,
        topics.MODE,
    )
    publishes: tuple[str, ...] = (
        topics.HEAD,
        topics.PROXY,
    )
    uses: tuple[str, ...] = (
        "seed",
        "sample_rate_hz",
    )

    def start(self) -> None:
        from ..operators import FocusedOperator

        super().start()
        self.robot = RobotView(self)
        self.operator = FocusedOperator()
        self._t0: float | None = None
        self._head = self.bus.publisher(topics.HEAD)
        self._proxy = self.bus.publisher(topics.PROXY)

    def new_episode(self, mode: Mode) -> None:
        self._t0 = None

    def run(self, stop: threading.Event) -> None:
        """Publish samples until ``stop`` is set."""
        period = 1.0 / self.options.sample_rate_hz
        while not stop.wait(period):
            now = self.bus.now()
            with self.lock:
                robot = self.robot.state(now)
                if robot is None:
                    continue
                if self._t0 is None:
                    self._t0 = now
                    rng = np.random.default_rng(self.options.seed + self.episodes)
                    self.operator.reset(robot, rng)
                s = self.operator.sample(now - self._t0, robot)
            for pub, pose in ((self._head, s.head), (self._proxy, s.proxy)):
                pub.pose((*pose.position.tolist(), *pose.wxyz.tolist()), now)
