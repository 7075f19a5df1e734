"""The nodes of the thesis's graph, written once against the bus interface
(:class:`~adaptive_autonomy.transport.bus.Bus`): ROS 1 and Zenoh run the very same
objects. Each inference node hosts one stage of :mod:`~adaptive_autonomy.stages`, fed
what arrives for one sample stamp, so that the graph gives the in-process pipeline's
numbers.

Every node takes a :class:`~.options.NodeOptions`; its defaults are the only ones. The
nodes that stand in for the world (the simulator, a simulated operator) are in
``world.py``.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
from collections.abc import Hashable
from typing import Any

from ..errors import ConfigError
from ..geometry import Pose
from ..modes import Mode
from ..pipeline import RobotState
from ..samples_io import AxisWatch, JitterWatch
from ..stages import ArbitrationStage, AutonomyStage, UserStage
from ..status import Status
from ..transport import topics
from ..transport.bus import Bus
from .join import Join
from .options import BAD_STAMP_STREAK, UNPAIRED_LIMIT, NodeOptions

log = logging.getLogger("adaptive_autonomy.graph")


def _is_finite(values: Any) -> bool:
    return all(map(math.isfinite, values))


class _Node:
    """What every node shares: its bus, its options, a lock, episodes."""

    name = ""
    #: Topics in and out, and the NodeOptions fields the node reads (for the docs).
    subscribes: tuple[str, ...] = ()
    publishes: tuple[str, ...] = ()
    uses: tuple[str, ...] = ()

    def __init__(self, bus: Bus, options: NodeOptions | None = None):
        self.bus = bus
        self.options = options if options is not None else NodeOptions()
        self.lock = threading.Lock()
        self.dropped = 0
        self.episodes = 0
        self._bad_modes: set[str] = set()
        self._not_finite = 0

    def start(self) -> None:
        """Subscribe to the node's inputs (and to /aa_shared/mode)."""
        self.bus.subscribe(topics.MODE, self._on_mode)

    def _on_mode(self, _: float | None, text: Any) -> None:
        try:
            mode = Mode.parse(text)
        except ConfigError as e:
            self.dropped += 1
            said = str(text)[:40]
            if said not in self._bad_modes:  # (once a text: a publisher repeats itself)
                self._bad_modes.add(said)
                log.warning("%s: %s on %s: ignored, the episode goes on", self.name, e, topics.MODE)
            return
        with self.lock:
            self.episodes += 1
            self.new_episode(mode)

    def new_episode(self, mode: Mode) -> None:
        """Start a new episode in ``mode`` (under the node's lock)."""

    def _finite(self, values: Any) -> bool:
        if _is_finite(values):
            return True
        self.dropped += 1
        self._not_finite += 1
        n = self._not_finite
        if n in (1, 10, 100) or n % 1000 == 0:  # (said, not flooded: a rig that lost tracking)
            log.warning("%s: %d message%s with a value that is not a finite number dropped so"
                        " far (tracking lost?)", self.name, n, "" if n == 1 else "s")  # fmt: skip
        return False


class UserInferenceNode(_Node):
    """/aa_user_inference: head and proxy in (and the gripper's pose, for the
    inference's ``gaze_gripper``: the latest one with each pair, as the pipeline takes
    the robot state's); out, stamped as the input: user_target (the rubber target),
    inferred_target (the window's mean, with the proxy's orientation) and user_alpha.
    Hosts a :class:`~adaptive_autonomy.stages.UserStage`."""

    name = "aa_user_inference"
    subscribes: tuple[str, ...] = (
        topics.HEAD,
        topics.PROXY,
        topics.MODE,
        topics.GRIPPER,
    )
    publishes: tuple[str, ...] = (
        topics.USER_TARGET,
        topics.INFERRED_TARGET,
        topics.USER_ALPHA,
    )
    uses: tuple[str, ...] = (
        "inference",
        "sync",
    )

    def start(self) -> None:
        super().start()
        self.stage = UserStage(self.options.inference)
        # The first pairs tell whether the poses look along the configured axis: a rig in
        # another convention (WebXR's -z) would keep alpha low without a word.
        self._axes: AxisWatch | None = AxisWatch(self.options.inference.axis)
        # And whether the head jitters more than the gaze lead copes with (a camera's
        # head-pose estimate would raise false alarms).
        self._jitter: JitterWatch | None = JitterWatch(self.options.inference)
        pub = self.bus.publisher
        self._target, self._inferred, self._alpha = (
            pub(topics.USER_TARGET), pub(topics.INFERRED_TARGET), pub(topics.USER_ALPHA)
        )  # fmt: skip
        self._head: Any = None  # the latest head (sync latest)
        self.join = Join(("head", "proxy"), self._on_pair)
        # "latest"; "equal" once a pair of equal stamps has formed; "waiting" until then
        # (sync auto and exact), counting the head and proxy messages that came.
        self.pairing = "latest" if self.options.sync == "latest" else "waiting"
        self._counts = [0, 0]
        self._bad_stamps = 0  # samples dropped for their stamps, in a row
        self._zero_at: float | None = None  # when the first pair stamped 0 came
        self._unset_said = False
        self.bus.subscribe(topics.HEAD, self._on_head)
        self.bus.subscribe(topics.PROXY, self._on_proxy)
        self.robot = RobotView(self, cups=False)
        self._gaze_gripper = self.options.inference.gaze_gripper

    def _unset_time(self) -> float:
        """The time of a pair stamped 0. The first of an episode is taken at 0 (a clock
        may start there); once another comes, the rig leaves header.stamp unset, and
        each such pair is taken at its arrival on the bus's clock, as the time since the
        first (said once), so that the rig is answered instead of every pair after its
        first being dropped as a repeated stamp."""
        now = self.bus.now()
        if self._zero_at is None:
            self._zero_at = now
            return 0.0
        if not self._unset_said:
            self._unset_said = True
            log.warning(
                "%s: head and proxy poses keep coming with header.stamp 0 (unset): each"
                " pair is taken at its arrival on this node's clock, from the first one on"
                " (the rig should fill in header.stamp; a stamp at the poses' capture is"
                " better than their arrival)",
                self.name,
            )  # fmt: skip
        return now - self._zero_at

    def _on_head(self, stamp: float | None, head: Any) -> None:
        pairing = self.pairing
        if pairing == "equal":
            self.join.offer("head", stamp, head)
            return
        self._head = head
        if pairing == "waiting":
            counts = self._counts
            counts[0] += 1
            self.join.offer("head", stamp, head)
            if self.pairing == "waiting" and min(counts) >= UNPAIRED_LIMIT:
                self._stamped_apart()

    def _on_proxy(self, stamp: float | None, proxy: Any) -> None:
        pairing = self.pairing
        if pairing == "equal":
            self.join.offer("proxy", stamp, proxy)
        elif pairing == "latest":
            self._on_latest_proxy(stamp, proxy)
        else:
            counts = self._counts
            counts[1] += 1
            self.join.offer("proxy", stamp, proxy)
            if self.pairing == "waiting" and min(counts) >= UNPAIRED_LIMIT:
                self._stamped_apart()
                if self.pairing == "latest":  # (this proxy too, with the latest head)
                    self._on_latest_proxy(stamp, proxy)

    def _stamped_apart(self) -> None:
        """The rig's head and proxy have not shared a stamp yet: say so, once, and (sync
        auto) pair each proxy with the latest head from now on."""
        heads, proxies = self._counts
        said = (
            f"{self.name}: {heads} head and {proxies} proxy messages without one pair of"
            " equal stamps: the rig stamps them apart"
        )
        if self.options.sync == "auto":
            log.warning(
                "%s; pairing each proxy with the latest head from now on (set sync to"
                " latest to say so, or to exact to wait for equal stamps)", said,
            )  # fmt: skip
            self.pairing = "latest"
        else:
            log.warning(
                "%s; sync is exact, so nothing is inferred until two do (sync latest"
                " pairs each proxy with the latest head)", said,
            )  # fmt: skip
            self.pairing = "equal"

    def _on_latest_proxy(self, stamp: float | None, proxy: Any) -> None:
        head = self._head
        if head is not None and stamp is not None:
            self._on_pair(stamp, {"head": head, "proxy": proxy})

    def _on_pair(self, stamp: Hashable, parts: dict[str, Any]) -> None:
        if self.pairing == "waiting":
            self.pairing = "equal"  # (equal stamps: the join is right for this rig)
        head, proxy = parts["head"], parts["proxy"]
        if not self._finite(head + proxy):
            return
        t = float(stamp)  # type: ignore[arg-type]
        if t == 0.0:
            t = self._unset_time()
        if self._axes is not None:
            said = self._axes.add(head, proxy)
            if said is not None:
                log.warning("%s: %s", self.name, said)
            if self._axes.done:
                self._axes = None
        if self._jitter is not None:
            said = self._jitter.add(head, t)
            if said is not None:
                log.warning("%s: %s", self.name, said)
            if self._jitter.done:
                self._jitter = None
        with self.lock:
            gate = self.stage.inference.stamps
            newest, resyncs = gate.last, gate.resyncs
            g = self.robot.gripper if self._gaze_gripper else None
            est = self.stage.step(t, head, proxy, None if g is None else g[:3])
            if gate.resyncs != resyncs:
                log.warning(
                    "%s: the source's clock restarted (stamp %.6f after %.6f): window reset",
                    self.name, t, newest,
                )  # fmt: skip
        if est.status & Status.BAD_TIME:
            # A duplicate, late or far-future stamp: dropped, and nothing published, so
            # that the last command stands (as Pipeline.step leaves it).
            self.dropped += 1
            self._bad_stamps += 1
            if self._bad_stamps == BAD_STAMP_STREAK:  # (once a streak: a rig's bug, not noise)
                log.warning(
                    "%s: %d samples in a row dropped for their stamps (the last %.6f, the"
                    " newest taken %.6f): a stamp must increase from one sample to the"
                    " next; does the rig fill in header.stamp?",
                    self.name, self._bad_stamps, t, self.stage.inference.stamps.last,
                )  # fmt: skip
            return
        self._bad_stamps = 0
        f = est.floats
        self._target.pose(f[6:], t)
        self._alpha.value(est.alpha, t)
        # Last, and only when read: a latency-bound consumer of the thesis's two topics
        # does not wait for it.
        if self._inferred.wanted():
            self._inferred.pose((*f[3:6], *f[9:13]), t)

    def new_episode(self, mode: Mode) -> None:
        self.stage.reset()
        self.join.clear()
        self._zero_at = None  # (a new episode's clock may start at 0 again)
        if self.pairing == "equal":  # (another rig may stamp otherwise; "latest" stays)
            self.pairing, self._counts = "waiting", [0, 0]


class RobotView:
    """The latest gripper and cup poses the sim node published."""

    def __init__(self, node: _Node, cups: bool = True):
        self.gripper: tuple[float, ...] | None = None
        self.cups: dict[int, Pose] = {}
        self._node = node
        node.bus.subscribe(topics.GRIPPER, self._on_gripper)
        for i, name in enumerate(topics.CUPS if cups else ()):
            node.bus.subscribe(name, functools.partial(self._on_cup, i))

    def _on_gripper(self, _: float | None, values: Any) -> None:
        if self._node._finite(values):
            self.gripper = values

    def _on_cup(self, index: int, _: float | None, values: Any) -> None:
        if self._node._finite(values):
            self.cups[index] = Pose(values[:3], values[3:])

    def cup_list(self) -> tuple[Pose, ...]:
        return tuple(self.cups[k] for k in sorted(self.cups))

    def state(self, t: float) -> RobotState | None:
        g = self.gripper
        if g is None or not self.cups:
            return None
        return RobotState(t, Pose(g[:3], g[3:]), self.cup_list())


class AutoInferenceNode(_Node):
    """/aa_auto_inference: for each sample (proxy, inferred_target and user_alpha of one
    stamp) with the latest gripper and cups, auto_target and auto_alpha, stamped as the
    sample. Hosts an :class:`~adaptive_autonomy.stages.AutonomyStage`. Before the scene is
    known it publishes auto_alpha 0 (no prediction) with the proxy as auto_target, so
    that aa_shared is never left waiting."""

    name = "aa_auto_inference"
    subscribes: tuple[str, ...] = (
        topics.PROXY,
        topics.INFERRED_TARGET,
        topics.USER_ALPHA,
        topics.GRIPPER,
        *topics.CUPS,
        topics.MODE,
    )
    publishes: tuple[str, ...] = (
        topics.AUTO_TARGET,
        topics.AUTO_ALPHA,
    )
    uses: tuple[str, ...] = ("autonomy",)

    def start(self) -> None:
        super().start()
        self.stage = AutonomyStage(self.options.autonomy)
        self.robot = RobotView(self)
        self._target = self.bus.publisher(topics.AUTO_TARGET)
        self._alpha = self.bus.publisher(topics.AUTO_ALPHA)
        fifo = {} if self.bus.float_stamps else {"alpha": "inferred"}
        self.join = Join(("proxy", "inferred", "alpha"), self._on_sample, fifo)
        for part, name in (
            ("proxy", topics.PROXY), ("inferred", topics.INFERRED_TARGET),
            ("alpha", topics.USER_ALPHA),
        ):  # fmt: skip
            self.bus.subscribe(name, functools.partial(self.join.offer, part))

    def _on_sample(self, stamp: Hashable, parts: dict[str, Any]) -> None:
        proxy, inferred = parts["proxy"], parts["inferred"]
        alpha = float(parts["alpha"])
        if not self._finite((*proxy, *inferred)):
            return
        t = float(stamp)  # type: ignore[arg-type]
        grip = self.robot.gripper
        with self.lock:
            est = self.stage.step(
                t, proxy, inferred[:3], alpha, None if grip is None else grip[:3],
                self.robot.cup_list(),
            )  # fmt: skip
        if est is None:
            self._target.pose(proxy, t)
            self._alpha.value(0.0, t)
            return
        tgt = est.target
        self._target.pose((*tgt.position.tolist(), *tgt.wxyz.tolist()), t)
        self._alpha.value(est.alpha, t)

    def new_episode(self, mode: Mode) -> None:
        self.stage.reset()
        self.join.clear()


class SharedNode(_Node):
    """/aa_shared: for each sample (proxy, user_target, user_alpha and, in mode S,
    auto_target and auto_alpha of one stamp), /aa_shared/target and
    /aa_shared/confidence (the speed scale). Hosts an
    :class:`~adaptive_autonomy.stages.ArbitrationStage`; its mode is the ``mode`` option
    until /aa_shared/mode sets another."""

    name = "aa_shared"
    subscribes: tuple[str, ...] = (
        topics.PROXY,
        topics.USER_TARGET,
        topics.USER_ALPHA,
        topics.AUTO_TARGET,
        topics.AUTO_ALPHA,
        topics.GRIPPER,
        topics.MODE,
    )
    publishes: tuple[str, ...] = (
        topics.SHARED_TARGET,
        topics.SHARED_CONFIDENCE,
    )
    uses: tuple[str, ...] = (
        "policy",
        "mode",
    )

    def start(self) -> None:
        super().start()
        self.stage = ArbitrationStage(self.options.policy, self.options.inference_policy)
        self.robot = RobotView(self, cups=False)
        self._target = self.bus.publisher(topics.SHARED_TARGET)
        self._conf = self.bus.publisher(topics.SHARED_CONFIDENCE)
        self.joins = {
            False: self._join(("proxy", "user_target", "user_alpha")),
            True: self._join(("proxy", "user_target", "user_alpha", "auto_target", "auto_alpha")),
        }
        self.mode = self.options.mode
        for part, name in (
            ("proxy", topics.PROXY), ("user_target", topics.USER_TARGET),
            ("user_alpha", topics.USER_ALPHA), ("auto_target", topics.AUTO_TARGET),
            ("auto_alpha", topics.AUTO_ALPHA),
        ):  # fmt: skip
            self.bus.subscribe(name, functools.partial(self._offer, part))

    def _join(self, parts: tuple[str, ...]) -> Join:
        fifo = {"user_alpha": "user_target", "auto_alpha": "auto_target"}
        fifo = {} if self.bus.float_stamps else {k: v for k, v in fifo.items() if k in parts}
        return Join(parts, self._on_sample, fifo)

    def _offer(self, part: str, stamp: float | None, value: Any) -> None:
        join = self.joins[self.mode is Mode.SHARED]
        if part in join.parts:
            join.offer(part, stamp, value)

    def _on_sample(self, stamp: Hashable, parts: dict[str, Any]) -> None:
        t = float(stamp)  # type: ignore[arg-type]
        proxy, rubber = parts["proxy"], parts["user_target"]
        auto = parts.get("auto_target")
        if not self._finite((*proxy, *rubber, *(auto or ()))):
            return
        g = self.robot.gripper
        with self.lock:
            d = self.stage.step(
                self.mode,
                Pose(proxy[:3], proxy[3:]),
                Pose(rubber[:3], rubber[3:]),
                float(parts["user_alpha"]),
                None if auto is None else Pose(auto[:3], auto[3:]),
                float(parts.get("auto_alpha", 0.0)),
                None if g is None else Pose(g[:3], g[3:]),
            )
        self._target.pose((*d.target.position.tolist(), *d.target.wxyz.tolist()), t)
        self._conf.value(d.speed, t)

    def new_episode(self, mode: Mode) -> None:
        self.mode = mode
        self.stage.reset()
        for join in self.joins.values():
            join.clear()
