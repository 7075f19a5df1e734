"""Replaying a bag through the pipeline, and batch inference on a bag."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..batch import BatchEstimate, infer_batch
from ..config import InferenceConfig
from ..errors import DataFormatError
from ..stages import UserStage
from .messages import msg_to_pose, pose_arrays
from .record import ReadReport, read_messages
from .topics import GRIPPER, HEAD, PROXY, USER_ALPHA, USER_TARGET

log = logging.getLogger("adaptive_autonomy.transport")


@dataclass(frozen=True)
class OperatorStream:
    """Head and proxy poses paired as the inference node pairs them: each proxy message
    with the latest head message at or before its stamp.

    Attributes:
        t: Stamps of the proxy messages, shape (N,), [s].
        head_pos, head_wxyz, proxy_pos, proxy_wxyz: Shapes (N, 3), (N, 4), (N, 3), (N, 4).
        recorded_alpha: The user_alpha recorded at each stamp (NaN where none).
        recorded_target: The user_target (the rubber target) position recorded at each
            stamp (NaN where none).
        gripper_pos: The gripper's position at each sample, shape (N, 3), [m]: the
            latest GripperPose the recorder got before the proxy message, as the
            inference node takes it for ``gaze_gripper`` (NaN before the first, or
            throughout for a bag without the topic).
    """

    t: np.ndarray
    head_pos: np.ndarray
    head_wxyz: np.ndarray
    proxy_pos: np.ndarray
    proxy_wxyz: np.ndarray
    recorded_alpha: np.ndarray
    recorded_target: np.ndarray
    gripper_pos: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))

    def __len__(self) -> int:
        return int(self.t.shape[0])


def operator_stream(path: str | Path, report: ReadReport | None = None) -> OperatorStream:
    """Read a bag's head and proxy topics (and any recorded inference outputs);
    ``report`` says whether the bag was unfinished or damaged and what was recovered.

    Raises:
        DataFormatError: if the bag has no proxy or no head messages.
    """
    heads: list[Any] = []
    proxies: list[Any] = []
    logged_at: dict[str, list[float]] = {HEAD: [], PROXY: []}  # when the recorder got each
    grippers: list[tuple[float, tuple[float, float, float]]] = []  # (log time, position)
    alphas: list[tuple[float, float]] = []  # (log time, value): Float64 has no stamp
    targets: list[tuple[float, float, tuple[float, float, float]]] = []  # log time, stamp
    for name, logged, msg in read_messages(path, report):
        if name == HEAD:
            heads.append(msg)
            logged_at[HEAD].append(logged)
        elif name == PROXY:
            proxies.append(msg)
            logged_at[PROXY].append(logged)
        elif name == GRIPPER:
            _, pose = msg_to_pose(msg)
            x, y, z = pose.position.tolist()
            grippers.append((logged, (x, y, z)))
        elif name == USER_ALPHA:
            alphas.append((logged, float(msg.data)))
        elif name == USER_TARGET:
            st, pose = msg_to_pose(msg)
            x, y, z = pose.position.tolist()
            targets.append((logged, st, (x, y, z)))
    # The node publishes, for each input, a target stamped with the input's stamp and then
    # an alpha: give each alpha the stamp of the target logged just before it.
    target = {round(st, 9): xyz for _, st, xyz in targets}
    logged_t = np.array([lg for lg, _, _ in targets])
    alpha: dict[float, float] = {}
    for lg, a in alphas:
        j = int(np.searchsorted(logged_t, lg + 1e-3, side="right")) - 1
        if j >= 0 and lg - logged_t[j] < 0.05:
            alpha[round(targets[j][1], 9)] = a
    if not proxies or not heads:
        raise DataFormatError(
            f"{path}: needs {HEAD} and {PROXY} messages; found {len(heads)} and {len(proxies)}"
        )
    th, hp, hq = pose_arrays(heads)
    tp, pp, pq = pose_arrays(proxies)
    fixed = _unset_stamps(path, {HEAD: th, PROXY: tp}, logged_at)
    th, tp = fixed[HEAD], fixed[PROXY]
    order = np.argsort(th, kind="stable")
    th, hp, hq = th[order], hp[order], hq[order]
    idx = np.searchsorted(th, tp, side="right") - 1
    keep = idx >= 0  # proxies before the first head have no head to pair with
    idx = idx[keep]
    tp, pp, pq = tp[keep], pp[keep], pq[keep]
    grip = np.full((tp.shape[0], 3), math.nan)
    if grippers:
        grippers.sort(key=lambda g: g[0])
        g_at = np.array([lg for lg, _ in grippers])
        g_xyz = np.array([xyz for _, xyz in grippers])
        at = np.searchsorted(g_at, np.asarray(logged_at[PROXY])[keep], side="left") - 1
        grip[at >= 0] = g_xyz[at[at >= 0]]
    rec_alpha = np.array([alpha.get(round(float(t), 9), math.nan) for t in tp])
    rec_target = np.array([target.get(round(float(t), 9), (math.nan,) * 3) for t in tp]).reshape(
        -1, 3
    )
    return OperatorStream(tp, hp[idx], hq[idx], pp, pq, rec_alpha, rec_target, grip)


def _unset_stamps(
    path: str | Path, stamps: dict[str, np.ndarray], logged: dict[str, list[float]]
) -> dict[str, np.ndarray]:
    """The head's and the proxy's stamps, each header stamp of exactly 0 that comes in a
    run of them on its topic (unset: a rig that never fills it in; a 0 alone, followed
    by later stamps, is a clock that starts there, as each episode of a recording may)
    taken at the time the recorder got the message, counted from the first such message
    of either topic, as the inference node takes such pairs at their arrival (said once
    per topic)."""
    unset = {}
    for name, t in stamps.items():
        z = t == 0.0
        run = z & (np.r_[False, z[:-1]] | np.r_[z[1:], False])  # (a zero beside a zero)
        if run.any():
            unset[name] = run
    if not unset:
        return stamps
    at = {name: np.asarray(logged[name], dtype=np.float64) for name in unset}
    origin = min(float(at[name][z][0]) for name, z in unset.items())
    out = dict(stamps)
    for name, z in unset.items():
        log.warning(
            "%s: %d of %d messages on %s have header.stamp 0 (unset): each is taken at the"
            " time the recorder got it, from the first one on, as the inference node takes"
            " such poses at their arrival",
            path, int(z.sum()), z.shape[0], name,
        )  # fmt: skip
        out[name] = np.where(z, at[name] - origin, stamps[name])
    return out


def infer_bag(
    path: str | Path,
    config: InferenceConfig | None = None,
    engine: str = "auto",
    report: ReadReport | None = None,
) -> tuple[OperatorStream, BatchEstimate]:
    """Batch inference over a bag's operator stream (``report``: as
    :func:`operator_stream`)."""
    s = operator_stream(path, report)
    est = infer_batch(
        s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz, config, engine, s.gripper_pos
    )
    return s, est


@dataclass(frozen=True)
class ReplayReport:
    """How a replay compares with what was recorded.

    Attributes:
        samples: Operator samples replayed.
        compared: Samples that had a recorded user_alpha to compare with.
        max_alpha_diff: Largest |recomputed - recorded| alpha.
        max_target_diff_m: Largest distance between recomputed and recorded user targets
            (rubber targets), [m].
        first_difference_t: Stamp of the first sample that differs by more than the
            tolerance, or None.
        bag: What reading the bag found (an unfinished or damaged bag is recovered).
    """

    samples: int
    compared: int
    max_alpha_diff: float
    max_target_diff_m: float
    first_difference_t: float | None
    bag: ReadReport = field(default_factory=ReadReport)


def replay(
    path: str | Path,
    config: InferenceConfig | None = None,
    tolerance: float = 1e-9,
    settle_s: float = 0.0,
) -> ReplayReport:
    """Run a bag's operator stream through a fresh user inference (the pipeline's user
    stage), as fast as possible, and compare its outputs with the recorded ones.

    Args:
        settle_s: Do not compare the first ``settle_s`` seconds of the bag. A recording
            that started while the node was already running misses samples that the
            node's window held; one window length later they agree again.
    """
    bag = ReadReport()
    s = operator_stream(path, bag)
    user = UserStage(config)
    alpha = np.empty(len(s))
    target = np.empty((len(s), 3))
    head = np.concatenate([s.head_pos, s.head_wxyz], axis=1).tolist()
    proxy = np.concatenate([s.proxy_pos, s.proxy_wxyz], axis=1).tolist()
    grip = s.gripper_pos.tolist()
    for i, t in enumerate(s.t.tolist()):
        est = user.step(t, head[i], proxy[i], grip[i])
        alpha[i] = est.alpha
        target[i] = est.floats[6:9]
    have = np.isfinite(s.recorded_alpha)
    if len(s):
        have &= s.t >= s.t[0] + settle_s
    da = np.abs(alpha - s.recorded_alpha)
    dt = np.linalg.norm(target - s.recorded_target, axis=1)
    bad = have & ((da > tolerance) | (np.nan_to_num(dt, nan=0.0) > tolerance))
    if len(s) and not have.any():
        bad[:] = False
    first = float(s.t[np.flatnonzero(bad)[0]]) if bad.any() else None
    return ReplayReport(
        samples=len(s),
        compared=int(have.sum()),
        max_alpha_diff=float(da[have].max()) if have.any() else 0.0,
        max_target_diff_m=float(np.nanmax(dt[have])) if have.any() else 0.0,
        first_difference_t=first,
        bag=bag,
    )
