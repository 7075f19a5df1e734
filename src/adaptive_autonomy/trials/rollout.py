"""The one rollout loop's body: a pipeline driving a cell, with listeners on each sample
and each tick. Its drivers only pace it: :class:`~.session.Session` on simulated time
(through the link's latency), the console on the wall clock. Recording, metrics and
views are listeners, not code inside the loop."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from ..pipeline import Command, Pipeline, RobotState, Sample

FloatArray = npt.NDArray[np.float64]
SampleListener = Callable[[Sample, Command, RobotState], None]
"""``listener(sample, command, robot_state)`` after each pipeline step."""
TickListener = Callable[[float, FloatArray], None]
"""``listener(t, tcp_position)`` after each control tick ([s], [m])."""


class Rollout:
    """A pipeline driving a cell.

    Args:
        cell: The work cell (:class:`~adaptive_autonomy.sim.Cell`).
        pipeline: The pipeline.
    """

    def __init__(self, cell: Any, pipeline: Pipeline):
        self.cell = cell
        self.pipeline = pipeline
        self.command: Command | None = None
        self.sample_listeners: list[SampleListener] = []
        self.tick_listeners: list[TickListener] = []

    def deliver(self, sample: Sample, robot: RobotState | None = None) -> Command:
        """Step the pipeline on a sample that reached it, with the robot state it sees
        (the cell's now, when not given); the command drives the next ticks."""
        if robot is None:
            robot = self.cell.robot_state()
        command = self.pipeline.step(sample, robot)
        self.command = command
        for fn in self.sample_listeners:
            fn(sample, command, robot)
        return command

    def tick(self, t: float | None = None, gripper_closed: bool = False) -> FloatArray:
        """One control tick toward the latest command (holding where the gripper is
        before the first one); returns the TCP position. Tick listeners get ``t`` [s],
        the cell's clock when not given."""
        cell = self.cell
        if self.command is None:
            cell.follow(None, 0.0, gripper_closed)
        else:
            cell.step(self.command)
        tcp: FloatArray = cell.tcp_position()
        if self.tick_listeners:
            now = float(cell.t) if t is None else t
            for fn in self.tick_listeners:
                fn(now, tcp)
        return tcp
