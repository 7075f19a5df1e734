"""Driving a running graph one sample at a time, and the in-process pipeline on the same
steps: what shows that the graph gives the study's numbers.

A *step* is what the pipeline saw for one sample: the sample and the robot state. The
driver plays the operator and the robot: for each step it publishes the gripper and cup
poses, then head and proxy, all stamped with the sample's time, and waits for
aa_shared's answer before the next one.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import AdaptiveAutonomyError
from ..modes import Mode
from ..pipeline import Pipeline, RobotState, Sample
from ..stages import ArbitrationStage, AutonomyStage
from ..transport import topics
from ..transport.bus import Bus
from .join import Join
from .options import NodeOptions


@dataclass(frozen=True)
class Outputs:
    """What the graph (or the pipeline) answered for one sample.

    Attributes:
        t: The sample's stamp, [s].
        user_alpha: /aa_user_inference/user_alpha.
        rubber: /aa_user_inference/user_target, seven floats.
        target: /aa_shared/target, seven floats.
        speed: /aa_shared/confidence.
    """

    t: float
    user_alpha: float
    rubber: tuple[float, ...]
    target: tuple[float, ...]
    speed: float


def _values(pose: Any) -> tuple[float, ...]:
    return (*pose.position.tolist(), *pose.wxyz.tolist())


def in_process(
    steps: Sequence[tuple[Sample, RobotState | None]],
    mode: str | Mode,
    options: NodeOptions | None = None,
) -> list[Outputs]:
    """The in-process pipeline's outputs for the steps (with the nodes' options)."""
    o = options if options is not None else NodeOptions()
    arbitration = ArbitrationStage(o.policy, o.inference_policy)
    pipe = Pipeline(mode, o.inference, AutonomyStage(o.autonomy), arbitration)
    out = []
    for sample, robot in steps:
        cmd = pipe.step(sample, robot)
        u = cmd.user
        out.append(Outputs(sample.t, u.alpha, u.floats[6:], _values(cmd.target), cmd.speed))
    return out


class GraphTimeout(AdaptiveAutonomyError):
    """The graph did not answer a sample in time."""


def drive(
    bus: Bus,
    steps: Sequence[tuple[Sample, RobotState | None]],
    mode: str | Mode,
    *,
    timeout_s: float = 10.0,
    settle_s: float = 0.5,
    robot_lead_s: float = 0.003,
) -> list[Outputs]:
    """Run the steps through the graph on ``bus`` (aa_user_inference,
    aa_auto_inference, aa_shared running elsewhere) and return its answers, in order.

    Args:
        bus: The driver's own bus.
        steps: The samples (stamps increasing) and the robot states they saw.
        mode: Published on /aa_shared/mode first: a new episode in that mode.
        timeout_s: How long to wait for one answer, [s].
        settle_s: The wait after the mode message, for every node to take it, [s].
        robot_lead_s: The wait between the robot state and the sample, so that the
            robot state is there before the sample reaches aa_auto_inference, [s].

    Raises:
        GraphTimeout: when an answer does not come.
    """
    got: dict[Hashable, Outputs] = {}
    ready = threading.Condition()

    def on_answer(stamp: Hashable, p: dict[str, Any]) -> None:
        with ready:
            got[stamp] = Outputs(
                float(stamp),  # type: ignore[arg-type]
                float(p["alpha"]), tuple(p["rubber"]), tuple(p["target"]), float(p["speed"]),
            )  # fmt: skip
            ready.notify_all()

    fifo = {} if bus.float_stamps else {"alpha": "rubber", "speed": "target"}
    join = Join(("alpha", "rubber", "target", "speed"), on_answer, fifo)
    for part, name in (
        ("alpha", topics.USER_ALPHA), ("rubber", topics.USER_TARGET),
        ("target", topics.SHARED_TARGET), ("speed", topics.SHARED_CONFIDENCE),
    ):  # fmt: skip
        bus.subscribe(name, functools.partial(join.offer, part))
    pub = {n: bus.publisher(n) for n in (topics.HEAD, topics.PROXY, topics.GRIPPER, *topics.CUPS)}
    bus.publisher(topics.MODE).text(Mode.parse(mode).value)
    if settle_s > 0:
        time.sleep(settle_s)
    out = []
    for sample, robot in steps:
        t = sample.t
        if robot is not None:
            pub[topics.GRIPPER].pose(_values(robot.gripper), t)
            for name, cup in zip(topics.CUPS, robot.cups, strict=False):
                pub[name].pose(_values(cup), t)
            if robot_lead_s > 0:
                time.sleep(robot_lead_s)
        pub[topics.HEAD].pose(_values(sample.head), t)
        pub[topics.PROXY].pose(_values(sample.proxy), t)
        with ready:
            if not ready.wait_for(functools.partial(got.__contains__, t), timeout_s):
                raise GraphTimeout(f"no answer for the sample at t = {t} s in {timeout_s} s")
            out.append(got.pop(t))
    return out
