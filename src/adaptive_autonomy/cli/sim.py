"""``aa sim``: a scripted reach in the simulated UR10 work cell."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..sim.scene import CAMERAS
from .common import (
    MissingTool,
    UsageError,
    add_inference_options,
    inference_config,
    positive_float,
    positive_int,
)


def run(args: argparse.Namespace) -> int:
    try:
        from ..sim import Cell, write_png
        from ..trials.session import Session, SessionConfig
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[sim]'") from None
    from ..modes import Mode
    from ..operators.latency import LatencyModel

    modes = _modes(args.mode)
    if len(modes) > 1 and (args.render or args.record):
        raise UsageError("--render and --record take one --mode (a bag or a frame per run)")
    if args.trace is None and (args.label or args.cup or args.frame != "ros"):
        raise UsageError("--label, --cup and --frame are for a recorded operator (--trace)")
    trace = _trace(args) if args.trace is not None else None
    seconds = args.seconds
    if seconds is None:
        seconds = trace[0].recording.duration + TRACE_TAIL_S if trace is not None else 10.0
    latency = LatencyModel() if args.latency else LatencyModel(0.0, 0.0)
    base = SessionConfig.from_preset(args.preset, seconds=seconds, latency=latency)
    base = replace(base, inference=inference_config(args))
    if trace is not None:
        base = replace(base, sample_rate_hz=trace[1], cup=trace[2])
    cell = Cell()
    if trace is not None:
        _check_cup(cell, trace[2])
    results: dict[str, Any] = {}
    for mode in modes:
        config = replace(base, mode=Mode.parse(mode))
        results[mode] = _episode(args, cell, config, trace, Session)
    if trace is not None and trace[0].recording.interval() is not None:
        _compare(args, cell, base, trace, results, Session)
    elif args.label is not None:
        print(f"the label {args.label!r} marks no sample as looking away: no path while away")
    if args.render:
        path = Path(args.render)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_png(path, cell.render(args.camera, args.width, args.height))
        print(f"wrote {path} ({args.width}x{args.height}, camera {args.camera})")
    cell.close()
    return 0


#: With --trace and no --seconds, the episode runs this long past the recording's end:
#: the arm's time to arrive where the hand stopped, [s].
TRACE_TAIL_S = 1.0


def _xy(text: str) -> tuple[float, float]:
    """An argparse type: two finite numbers, "X,Y"."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"two numbers X,Y [m], got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"two finite numbers X,Y [m], got {text!r}")
    return x, y


def _modes(text: str) -> list[str]:
    """``--mode``: one of D, I, S, or several with commas (each its own episode)."""
    modes = [m.strip().upper() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in ("D", "I", "S")]
    if bad or not modes or len(set(modes)) != len(modes):
        raise UsageError(
            f"--mode: the valid modes are D, I and S, or several with commas (D,I,S); got {text!r}"
        )
    return modes


def _trace(args: argparse.Namespace) -> tuple[Any, float, tuple[float, float]]:
    """The recorded operator of --trace, the sample rate to play it at (its own) and its
    cup (--cup, else the recording's)."""
    from ..operators.recorded import RecordedOperator, cup_from, read_recording

    recording = read_recording(args.trace, args.label, None if args.frame == "ros" else args.frame)
    rate = round(1.0 / float(np.median(np.diff(recording.t))), 6)
    if not 0.0 < rate <= 1000.0:
        raise UsageError(f"{args.trace}: its samples come at {rate:g} Hz; 1000 Hz at the most")
    cup = args.cup if args.cup is not None else cup_from(recording)
    where = (
        "--cup"
        if args.cup is not None
        else ("the recording's" if recording.cup is not None else "the proxy's last position")
    )
    away = recording.interval()
    told = (f", looks away {away[0]:.2f}-{away[1]:.2f} s ('{args.label}'"
            + (f"; the first of {recording.looks_away()}" if recording.looks_away() > 1 else "")
            + ")") if away is not None else ""  # fmt: skip
    print(f"trace {args.trace}: {len(recording.t)} samples over {recording.duration:.2f} s at "
          f"{rate:g} Hz{told}; cup at ({cup[0]:.3f}, {cup[1]:.3f}) m ({where})")  # fmt: skip
    return RecordedOperator(recording), rate, cup


def _check_cup(cell: Any, cup: tuple[float, float]) -> None:
    """A cup the arm can reach, or a usage error that says what may be wrong."""
    z = float(cell.cup_pose().position[2])
    _, out = cell.controller.clamp(np.array([cup[0], cup[1], z]))
    if out:
        raise UsageError(
            f"the cup at ({cup[0]:.3f}, {cup[1]:.3f}) m is out of the arm's reach: is the "
            "recording in our frame (z up, metres, the robot's base at the origin; --frame), "
            "and where is its cup (--cup X,Y)?"
        )


def _episode(args: argparse.Namespace, cell: Any, config: Any, trace: Any, session_cls: Any) -> Any:
    """One episode in a mode: its line printed, its result and path while away returned."""
    from ..operators.scripted import ScriptedReach
    from ..trials.meter import TrialMeter

    progress = None
    if sys.stderr.isatty() and config.seconds > 30:

        def progress(done: float, total: float) -> None:
            print(f"\rsimulated {done:6.1f} / {total:.1f} s", end="", file=sys.stderr, flush=True)

    recorder = None
    if args.record:
        from ..transport.record import BagRecorder

        recorder = BagRecorder(args.record)
    operator = trace[0] if trace is not None else ScriptedReach()
    meter = TrialMeter()
    try:
        result = session_cls(cell, operator, config, recorder).run(
            seed=args.seed, progress=progress, meter=meter
        )
    finally:
        if recorder is not None:
            recorder.close()
            print(f"recorded {recorder.message_count} messages to {args.record}")
    if progress is not None:
        print(file=sys.stderr)
    outcome = "success" if result.success else "no success"
    print(
        f"mode {config.mode}, seed {args.seed}: {outcome} after {result.time_s:.3f} s; "
        f"gripper path {result.path_length_m:.3f} m, peak speed {result.peak_speed_mps:.3f} m/s, "
        f"mean alpha {result.mean_alpha:.3f} over {result.samples} samples"
    )
    return result, meter.distracted_motion()[0]


def _compare(
    args: argparse.Namespace, cell: Any, base: Any, trace: Any, results: dict[str, Any],
    session_cls: Any,
) -> None:  # fmt: skip
    """With a labelled recording: each mode's path while the operator looks away, beside
    the floor (an oracle stopping the arm when the look away begins, in D) and D's."""
    from ..modes import Mode
    from ..study.runner import OracleStop
    from ..trials.meter import TrialMeter

    floor_cfg = replace(base, mode=Mode.TELEOPERATION, stop_after_look_away=True)
    meter = TrialMeter()
    session_cls(cell, OracleStop(trace[0]), floor_cfg).run(seed=args.seed, meter=meter)
    floor = meter.distracted_motion()[0]
    d_path = results["D"][1] if "D" in results else None
    print("gripper path while the operator looks away (the label), this seed's link:")
    rows = [("floor (D, stopped when the look away begins)", floor)]
    rows += [(f"mode {m}", r[1]) for m, r in results.items()]
    for name, path in rows:
        ratio = f"  {path / d_path:.3f} of D's" if d_path else ""
        print(f"  {name:<46} {path:.3f} m{ratio}")


def add(sub: argparse._SubParsersAction) -> None:
    sm = sub.add_parser(
        "sim",
        help="run a scripted reach, or a recorded operator, in the simulated UR10 work cell "
        "(MuJoCo)",
        description=(
            "Run a scripted, focused operator reaching for a cup in the MuJoCo work cell "
            "(a UR10 with a gripper) through the pipeline, on a simulated clock with the "
            "thesis's link latency, and print the outcome. With --trace, play a recording's "
            'head and proxy poses instead, open loop (docs/sim.md, "A recorded '
            'operator"): with a --label of when the operator looked away, it also prints '
            "each mode's gripper path while away beside teleoperation's and the floor's. "
            "Needs the [sim] extra."
        ),
    )
    sm.add_argument(
        "--mode", default="I",
        help="D (teleoperation), I (inference) or S (shared), or several with commas, each "
        "its own episode (D,I,S); default I",
    )  # fmt: skip
    sm.add_argument(
        "--seconds", type=positive_float, default=None,
        help="episode length [s] (default 10; with --trace the recording's length and 1 s)",
    )  # fmt: skip
    sm.add_argument("--seed", type=int, default=0, help="seed of the cup pose, noise, latency")
    sm.add_argument(
        "--no-latency",
        dest="latency",
        action="store_false",
        help="no delay on the operator link (default: mean 140.9 ms, sd 70.2 ms)",
    )
    sm.add_argument(
        "--trace", metavar="FILE",
        help="a recorded operator to play instead of the scripted reach: a samples CSV or "
        "Parquet file (aa infer's columns) or a ROS 2 bag of the /vr_rig topics, in our "
        "frame (z up, the robot's base at the origin)",
    )  # fmt: skip
    sm.add_argument(
        "--label", metavar="COLUMN",
        help="with --trace: a 0/1 column saying when the operator looked away (its first "
        "look away is measured)",
    )  # fmt: skip
    sm.add_argument(
        "--cup", metavar="X,Y", type=_xy, default=None,
        help="with --trace: where the goal cup stands on the table [m] (default: a bag's "
        "recorded cup, else where the proxy is at the recording's end)",
    )  # fmt: skip
    sm.add_argument(
        "--frame", default="ros", choices=("ros", "threejs", "unity"),
        help="with --trace: the convention of a samples file's poses (as for aa infer)",
    )  # fmt: skip
    sm.add_argument("--render", metavar="PNG", help="write the final frame to this PNG file")
    sm.add_argument(
        "--record", metavar="BAG", help="record every topic to a new ROS 2 MCAP bag folder"
    )
    sm.add_argument(
        "--camera", default="front", choices=CAMERAS, help="front (default), side or top"
    )
    sm.add_argument("--width", type=positive_int, default=640, help="image width (default 640)")
    sm.add_argument("--height", type=positive_int, default=480, help="image height (default 480)")
    add_inference_options(sm)
    sm.set_defaults(func=run)
