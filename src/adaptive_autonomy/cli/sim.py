"""``aa sim``: a scripted reach in the simulated UR10 work cell."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from ..sim.scene import CAMERAS
from .common import MissingTool, add_inference_options, inference_config, positive_int


def run(args: argparse.Namespace) -> int:
    try:
        from ..sim import Cell, write_png
        from ..trials.session import Session, SessionConfig
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[sim]'") from None
    from ..operators.latency import LatencyModel
    from ..operators.scripted import ScriptedReach

    latency = LatencyModel() if args.latency else LatencyModel(0.0, 0.0)
    config = SessionConfig.from_preset(args.preset, mode=args.mode, seconds=args.seconds,
                                       latency=latency)  # fmt: skip
    config = replace(config, inference=inference_config(args))
    cell = Cell()
    progress = None
    if sys.stderr.isatty() and args.seconds > 30:

        def progress(done: float, total: float) -> None:
            print(f"\rsimulated {done:6.1f} / {total:.1f} s", end="", file=sys.stderr, flush=True)

    recorder = None
    if args.record:
        from ..transport.record import BagRecorder

        recorder = BagRecorder(args.record)
    try:
        result = Session(cell, ScriptedReach(), config, recorder).run(
            seed=args.seed, progress=progress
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
    if args.render:
        path = Path(args.render)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_png(path, cell.render(args.camera, args.width, args.height))
        print(f"wrote {path} ({args.width}x{args.height}, camera {args.camera})")
    cell.close()
    return 0


def add(sub: argparse._SubParsersAction) -> None:
    sm = sub.add_parser(
        "sim",
        help="run a scripted reach in the simulated UR10 work cell (MuJoCo)",
        description=(
            "Run a scripted, focused operator reaching for a cup in the MuJoCo work cell "
            "(a UR10 with a gripper) through the pipeline, on a simulated clock with the "
            "thesis's link latency, and print the outcome. Needs the [sim] extra."
        ),
    )
    sm.add_argument(
        "--mode", default="I", help="D (teleoperation), I (inference) or S (shared); default I"
    )
    sm.add_argument("--seconds", type=float, default=10.0, help="episode length [s] (default 10)")
    sm.add_argument("--seed", type=int, default=0, help="seed of the cup pose, noise, latency")
    sm.add_argument(
        "--no-latency",
        dest="latency",
        action="store_false",
        help="no delay on the operator link (default: mean 140.9 ms, sd 70.2 ms)",
    )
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
