"""The one rollout loop's body: a pipeline driving a cell, with listeners on each sample
and each tick. Its drivers only pace it: :class:`~.session.Session` on simulated time
(through the link's latency), the console on the wall clock. Recording, metrics and
views are listeners, not code inside the loop."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from ..native import mypyc_attr
from ..pipeline import Command, Pipeline, RobotState, Sample
from ..watchdog import Watchdog, WatchdogConfig

FloatArray = npt.NDArray[np.float64]
SampleListener = Callable[[Sample, Command, RobotState], None]
"""``listener(sample, command, robot_state)`` after each pipeline step."""
TickListener = Callable[[float, FloatArray], None]
"""``listener(t, tcp_position)`` after each control tick ([s], [m])."""


@mypyc_attr(serializable=True)  # (a compiled build pickles and copies it too)
class Rollout:
    """A pipeline driving a cell, behind an input watchdog.

    Args:
        cell: The work cell (:class:`~adaptive_autonomy.sim.Cell`).
        pipeline: The pipeline.
        watchdog: The input watchdog's options (:mod:`~adaptive_autonomy.watchdog`);
            None: the defaults.
    """

    def __init__(self, cell: Any, pipeline: Pipeline, watchdog: WatchdogConfig | None = None):
        self.cell = cell
        self.pipeline = pipeline
        self.watchdog = Watchdog(watchdog)
        self.command: Command | None = None
        self.applied_speed = 0.0
        self.sample_listeners: list[SampleListener] = []
        self.tick_listeners: list[TickListener] = []

    def deliver(
        self, sample: Sample, robot: RobotState | None = None, received: float | None = None
    ) -> Command:
        """Step the pipeline on a sample that reached it, with the robot state it sees
        (the cell's now, when not given); the command drives the next ticks.

        Args:
            sample: The sample.
            robot: The robot state the step sees.
            received: When the input this sample carries reached the driver, on the
                clock :meth:`tick` is given ([s]; the cell's clock when None). It feeds
                the watchdog unless the pipeline dropped the sample.
        """
        if robot is None:
            robot = self.cell.robot_state()
        command = self.pipeline.step(sample, robot)
        self.command = command
        if not command.dropped:
            self.watchdog.feed(float(self.cell.t) if received is None else received)
        for fn in self.sample_listeners:
            fn(sample, command, robot)
        return command

    def tick(
        self, t: float | None = None, gripper_closed: bool = False, now: float | None = None
    ) -> FloatArray:
        """One control tick toward the latest command (holding where the gripper is
        before the first one), at the speed the watchdog allows; returns the TCP
        position. Tick listeners get ``t`` [s], the cell's clock when not given;
        ``now`` is the watchdog's clock (the cell's when None)."""
        cell = self.cell
        command = self.command
        if command is None:
            cell.follow(None, 0.0, gripper_closed)
        else:
            clock = float(cell.t) if now is None else now
            speed = self.watchdog.speed(clock, command.speed, cell.controller.speed_fraction)
            self.applied_speed = speed
            if speed == command.speed:
                cell.step(command)
            else:
                cell.follow(command.target, speed, command.gripper_closed)
        tcp: FloatArray = cell.tcp_position()
        if self.tick_listeners:
            now = float(cell.t) if t is None else t
            for fn in self.tick_listeners:
                fn(now, tcp)
        return tcp
