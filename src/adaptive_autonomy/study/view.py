"""A session as a Rerun recording (``aa view``; extra ``[view]``: rerun-sdk), for the
viewer researchers already use: the arm's body poses with its geoms, the head and proxy
rays, the inferred and rubber targets, the cups, and alpha and the speed on the
timeline ``t`` (seconds).

Two sources:

- a trial of a results folder (``aa experiment``): the trial is a pure function of its
  spec and seed, so it is run again in the simulator with the same variant, and the
  re-run is checked against the folder's trials.csv row;
- a bag (``aa console --record``, ``aa experiment --record``, ``aa record``): the topics it
  has (head, proxy, targets, alpha, speed, gripper, cups; a bag carries no arm joints, so
  the arm is the gripper's pose only).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, DataFormatError
from ..geometry import Pose

#: How far the head and proxy rays are drawn, [m] (as in the console).
RAY_M = 2.5


def _rr() -> Any:
    try:
        import rerun as rr
    except ImportError:
        raise ModuleNotFoundError(
            "aa view needs rerun-sdk (pip install 'adaptive-autonomy[view]')", name="rerun"
        ) from None
    return rr


def _xyzw(wxyz: Any) -> list[float]:
    w, x, y, z = (float(v) for v in wxyz)
    return [x, y, z, w]


class _Log:
    """Writes the entities of one session to a recording stream."""

    def __init__(self, out: Path, name: str):
        rr = self.rr = _rr()
        self.rec = rr.RecordingStream("adaptive-autonomy", recording_id=name)
        self.rec.save(str(out))
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def time(self, t: float) -> None:
        self.rec.set_time("t", duration=float(t))

    def arm_geoms(self, model: Any) -> list[tuple[int, str]]:
        """The cell's geoms as static shapes under one entity per body; returns the
        bodies (id, entity) whose poses are then logged."""
        import mujoco

        from ..sim.geoms import scene_geoms

        rr = self.rr
        bodies: dict[int, str] = {}
        for k, g in enumerate(scene_geoms(model)):
            b = g["body"]
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            path = bodies.setdefault(b, f"world/cell/{name}")
            gp = f"{path}/g{k}"
            colour = [int(255 * min(1.0, max(0.0, c))) for c in g["rgba"]]
            self.rec.log(gp, rr.Transform3D(translation=g["pos"],
                                            quaternion=rr.Quaternion(xyzw=_xyzw(g["wxyz"]))),
                         static=True)  # fmt: skip
            a, b_, c = g["size"]
            if g["type"] == "box":
                shape = rr.Boxes3D(half_sizes=[[a, b_, c]], colors=[colour])
            elif g["type"] == "sphere":
                shape = rr.Ellipsoids3D(half_sizes=[[a, a, a]], colors=[colour])
            elif g["type"] == "capsule":  # rerun's starts at its origin, MuJoCo's is centred
                shape = rr.Capsules3D(lengths=[2 * b_], radii=[a], translations=[[0, 0, -b_]],
                                      colors=[colour])  # fmt: skip
            else:
                shape = rr.Cylinders3D(lengths=[2 * b_], radii=[a], colors=[colour])
            self.rec.log(gp, shape, static=True)
        return sorted(bodies.items())

    def bodies(self, entities: list[tuple[int, str]], xpos: Any, xquat: Any) -> None:
        rr = self.rr
        for b, path in entities:
            q = rr.Quaternion(xyzw=_xyzw(xquat[b]))
            self.rec.log(path, rr.Transform3D(translation=xpos[b], quaternion=q))

    def ray(self, name: str, pose: Pose, colour: tuple[int, int, int]) -> None:
        if not pose.is_valid():
            return
        rr = self.rr
        self.rec.log(
            f"world/{name}",
            rr.Arrows3D(origins=[pose.position], vectors=[RAY_M * pose.forward()],
                        colors=[colour], radii=[0.004]),
        )  # fmt: skip

    def point(self, name: str, p: Any, colour: tuple[int, int, int], r: float = 0.02) -> None:
        p = np.asarray(p, dtype=np.float64)
        if np.all(np.isfinite(p)):
            self.rec.log(f"world/{name}", self.rr.Points3D([p], colors=[colour], radii=[r]))

    def scalar(self, name: str, value: float) -> None:
        if math.isfinite(value):
            self.rec.log(f"plots/{name}", self.rr.Scalars(float(value)))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


HEAD, PROXY = (66, 135, 245), (245, 166, 35)
INFERRED, RUBBER, CUP = (220, 40, 40), (40, 180, 70), (240, 240, 240)


def view_trial(
    folder: str | Path, subject: int, trial: int, variant: str, out: str | Path
) -> dict[str, Any]:
    """Run one trial of a results folder again and write it as a Rerun recording.

    Returns the re-run's trials.csv row, checked against the folder's.

    Raises:
        ConfigError: for a trial or variant the folder does not have.
        DataFormatError: when the re-run differs from the folder's row (another version
            of the code, or another config.toml).
    """
    from ..presets import preset
    from ..trials.config import load_config
    from ..trials.protocol import plan_trials
    from .runner import cell_for, run_trial, with_scales

    folder = Path(folder)
    if not (folder / "config.toml").exists():
        row = _recorded_row(folder, variant, subject, trial)
        who = row.get("operator", "") if row is not None else ""
        hint = ""
        if who not in ("", "simulated"):
            hint = (f" (trial {subject}-{trial}'s operator is {who}: a folder of aa sim "
                    "--trace, whose recordings play again with aa sim --trace)")  # fmt: skip
        raise DataFormatError(
            f"{folder} has no config.toml, the plan a trial is run again from: it is not a "
            "folder of aa experiment" + hint
        )
    config = load_config(folder / "config.toml")
    specs = [s for s in plan_trials(config) if (s.subject, s.trial) == (subject, trial)]
    if not specs:
        raise ConfigError(f"{folder} has no trial {subject}-{trial} (its plan: config.toml)")
    spec = specs[0]
    thesis = replace(preset("thesis"), inference=config.inference)
    if variant == "thesis":
        behaviour = thesis
    elif variant == "recommended":
        behaviour = replace(preset("recommended"), inference=config.recommended_inference)
    elif variant == "calibrated":
        cal = json.loads((folder / "calibration.json").read_text())
        behaviour = with_scales(thesis, float(cal["d0"]), float(cal["s0"]))
    else:
        raise ConfigError(f"unknown variant {variant!r}: thesis, calibrated or recommended")
    cell = cell_for(config.cups)
    log = _Log(Path(out), f"{folder.name}-{variant}-{subject}-{trial}")
    entities = log.arm_geoms(cell.model)

    def listener(sample: Any, command: Any, robot: Any) -> None:
        log.time(sample.t)
        log.bodies(entities, cell.data.xpos, cell.data.xquat)
        log.ray("head", sample.head, HEAD)
        log.ray("proxy", sample.proxy, PROXY)
        u = command.user
        log.point("targets/inferred", u.target, INFERRED, 0.025)
        log.point("targets/rubber", u.rubber.position, RUBBER)
        log.scalar("alpha", u.alpha)
        log.scalar("speed", command.speed)

    try:
        outcome = run_trial(spec, config, variant, behaviour, cell=cell, listeners=[listener])
    finally:
        log.close()
    row = outcome.row
    recorded = _recorded_row(folder, variant, subject, trial)
    if recorded is not None:
        for col in ("success", "completion_time_s"):
            if str(recorded.get(col, "")) != _text(row.get(col, "")):
                raise DataFormatError(
                    f"the re-run of trial {subject}-{trial} ({variant}) differs from "
                    f"{folder / 'trials.csv'}: {col} {row.get(col)!r} vs "
                    f"{recorded.get(col)!r} (another version of the code or of config.toml)"
                )
    return row


def _text(v: Any) -> str:
    from ..trials.meter import cell_text

    return str(cell_text(v))


def _recorded_row(folder: Path, variant: str, subject: int, trial: int) -> dict[str, str] | None:
    path = folder / "trials.csv"
    if not path.exists():
        return None
    with path.open(newline="") as fh:
        for r in csv.DictReader(fh):
            if (r.get("variant"), r.get("subject"), r.get("trial")) == (
                variant, str(subject), str(trial),
            ):  # fmt: skip
                return r
    return None


def view_bag(bag: str | Path, out: str | Path) -> int:
    """Write a bag's topics as a Rerun recording; returns the messages written."""
    from ..transport import topics
    from ..transport.messages import msg_to_pose
    from ..transport.record import ReadReport, read_messages

    log = _Log(Path(out), Path(bag).name)
    poses = {topics.HEAD: "head", topics.PROXY: "proxy"}
    points = {
        topics.INFERRED_TARGET: ("targets/inferred", INFERRED, 0.025),
        topics.USER_TARGET: ("targets/rubber", RUBBER, 0.02),
        topics.GRIPPER: ("gripper", (90, 90, 90), 0.03),
        **{c: (f"cups/{k + 1}", CUP, 0.04) for k, c in enumerate(topics.CUPS)},
    }
    values = {topics.USER_ALPHA: "alpha", topics.SHARED_CONFIDENCE: "speed"}
    n = 0
    try:
        for topic, stamp, msg in read_messages(bag, ReadReport()):
            if topic in poses or topic in points:
                t, pose = msg_to_pose(msg)
                log.time(t if math.isfinite(t) and t > 0 else stamp)
                if topic in poses:
                    log.ray(poses[topic], pose, HEAD if topic == topics.HEAD else PROXY)
                else:
                    name, colour, r = points[topic]
                    log.point(name, pose.position, colour, r)
            elif topic in values:
                log.time(stamp)
                log.scalar(values[topic], float(msg.data))
            else:
                continue
            n += 1
    finally:
        log.close()
    return n
