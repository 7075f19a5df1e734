"""``aa sim``: a scripted reach, or recorded operators, in the simulated UR10 work cell."""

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
    progress_bar,
    seed_number,
)


def run(args: argparse.Namespace) -> int:
    try:
        from ..sim import Cell, write_png
        from ..sim.cell import MAX_RENDER, render_size_error
        from ..trials.session import Session, SessionConfig
    except ImportError as exc:
        raise MissingTool(f"{exc}: pip install 'adaptive-autonomy[sim]'") from None
    from ..modes import Mode
    from ..operators.latency import LatencyModel

    modes = _modes(args.mode)
    if args.trace is None and (
        args.label
        or args.cup
        or args.frame != "ros"
        or args.out
        or args.jobs != 1
        or args.kind_by_folder
    ):
        raise UsageError(
            "--label, --cup, --frame, --out, --jobs and --kind-by-folder are for recorded "
            "operators (--trace)"
        )
    if (args.render or args.record) and (len(modes) > 1 or args.trace is not None):
        raise UsageError("--render and --record are for one scripted episode (one --mode)")
    if args.render and not (args.width <= MAX_RENDER[0] and args.height <= MAX_RENDER[1]):
        raise UsageError(render_size_error(args.width, args.height))  # (before the episode)
    latency = LatencyModel() if args.latency else LatencyModel(0.0, 0.0)
    base = SessionConfig.from_preset(args.preset, seconds=args.seconds or 10.0,
                                     latency=latency)  # fmt: skip
    base = replace(base, inference=inference_config(args))
    cell = Cell()
    if args.trace is not None:
        _recordings(args, cell, base, modes)
        cell.close()
        return 0
    from ..operators.scripted import ScriptedReach

    for mode in modes:
        config = replace(base, mode=Mode.parse(mode))
        _episode(args, cell, config, ScriptedReach(), Session)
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


def _resolution(t: Any) -> str:
    """The least positive step between times, as text: the clock's resolution, [s]."""
    steps = np.diff(t)
    steps = steps[steps > 0.0]
    return f"{float(steps.min()):.3g} s" if steps.size else "-"


def _recordings(args: argparse.Namespace, cell: Any, base: Any, modes: list[str]) -> None:
    """Each --trace in each mode (and its floor, when it looks away); with --out, the
    trials and samples of them all into a folder that ``aa analyze`` reads."""
    from ..operators.recorded import invalid_poses, repeated_times
    from ..presets import preset
    from ..samples_io import axis_hints, jitter_hints
    from ..study.recorded import KIND, is_bag, read_recording, run_recordings
    from ..trials.session import MAX_EPISODE_S

    frame = None if args.frame == "ros" else args.frame
    if all(is_bag(path) for path in args.trace) and (args.label or frame):
        raise UsageError("--label and --frame are for samples files (CSV, Parquet): a bag has "
                         "no label column and its poses are in our frame already")  # fmt: skip
    recordings = [
        read_recording(path, None, None)
        if is_bag(path)
        else read_recording(path, args.label, frame)
        for path in args.trace
    ]
    behaviour = replace(preset(args.preset), inference=base.inference)
    jobs, heads = [], []
    for i, recording in enumerate(recordings):
        step = float(np.median(np.diff(recording.t)))
        repeats = repeated_times(recording)
        if repeats:  # a coarse clock: its rows' mean rate, not the clock's step
            step = recording.duration / (recording.t.size - 1)
            print(
                f"aa sim: warning: {recording.source}: {repeats} of {recording.t.size} samples "
                f"repeat the time of the one before (stamps {_resolution(recording.t)} apart "
                f"at the least: a clock coarser than the samples' rate?): each repeated time "
                f"plays its last sample, at the rows' mean rate, {1.0 / step:.4g} Hz",
                file=sys.stderr,
            )
        rate = round(1.0 / step, 6)
        if not 1.0 <= rate <= 1000.0:
            raise UsageError(
                f"{recording.source}: its samples are a median {step:.3g} apart in t, read as "
                "seconds (a tracker samples every 1 ms to 1 s): convert t to seconds if it is "
                "in other units"
            )
        bad_head, bad_proxy = invalid_poses(recording)
        if bad_head or bad_proxy:
            print(
                f"aa sim: warning: {recording.source}: of {recording.t.size} samples, "
                f"{bad_head} have a head pose and {bad_proxy} a proxy pose that the pipeline "
                "rejects (a position or quaternion not finite, or a zero quaternion): the "
                "arm holds while it gets them",
                file=sys.stderr,
            )
        head, cup = _cup(args, cell, recording, rate)
        for hint in (
            *axis_hints(
                base.inference.axis, recording.head_pos, recording.head_wxyz, recording.proxy_pos
            ),
            *jitter_hints(base.inference, recording.head_wxyz, recording.t),
        ):
            print(f"aa sim: warning: {recording.source}: {hint}", file=sys.stderr)
        seconds = args.seconds or recording.duration + TRACE_TAIL_S
        if seconds > MAX_EPISODE_S:
            raise UsageError(
                f"{recording.source}: {seconds:.0f} s to play (the recording's"
                f" {recording.duration:.0f} s and {TRACE_TAIL_S:g} s), over an episode's"
                f" {MAX_EPISODE_S:.0f} s (a day): split the recording, or give --seconds"
            )
        config = replace(base, seconds=seconds, sample_rate_hz=rate, cup=cup)
        kind = KIND
        if args.kind_by_folder:
            kind = Path(recording.source).resolve().parent.name or KIND
        jobs.append((recording, config, modes, behaviour, args.preset, i + 1, args.seed + i, kind))
        heads.append(head)
    progress = None
    if len(jobs) > 1:

        def progress(done: int, total: int) -> None:
            progress_bar("recordings", done, total)

    results = run_recordings(jobs, args.jobs, progress)
    outcomes = []
    for head, job, (trials, floor) in zip(heads, jobs, results, strict=True):
        print(head)
        for mode, tr in zip(modes, trials, strict=True):
            _say(mode, job[6], tr.result)
            outcomes.append(tr.outcome)
        recording = job[0]
        if floor is not None:
            _compare(modes, trials, floor)
        elif recording.away is not None:
            print(f"  the label {args.label!r} marks no sample as looking away: no path "
                  "while away")  # fmt: skip
    if args.out:
        _write_study(Path(args.out), outcomes)


def _cup(
    args: argparse.Namespace, cell: Any, recording: Any, rate: float
) -> tuple[str, tuple[float, float]]:
    """The recording's header line and its cup (--cup, else its own), checked to be
    within the arm's reach."""
    from ..operators.recorded import cup_from

    cup = args.cup if args.cup is not None else cup_from(recording)
    where = "the proxy's last position"
    if args.cup is not None:
        where = "--cup"
    elif recording.cup is not None:
        where = "the recording's"
    away = recording.interval()
    n = recording.looks_away()
    told = ""
    if away is not None:
        span = (f"{away[0]:.2f}-{away[1]:.2f} s" if math.isfinite(away[1])
                else f"from {away[0]:.2f} s to the end")  # fmt: skip
        told = (f", looks away {span} ('{args.label}'"
                + (f"; the first of {n}" if n > 1 else "") + ")")  # fmt: skip
    head = (f"trace {recording.source}: {len(recording.t)} samples over "
            f"{recording.duration:.2f} s at {rate:.5g} Hz{told}; cup at ({cup[0]:.3f}, "
            f"{cup[1]:.3f}) m ({where})")  # fmt: skip
    if away is not None and not math.isfinite(away[1]):
        head += ("\n  (it ends while the operator looks away: the hand rests there with the "
                 "head turned, so I and S hold the arm for good, by design; a recording that "
                 "goes on until the operator has looked back says more)")  # fmt: skip
    z = float(cell.cup_pose().position[2])
    _, out = cell.controller.clamp(np.array([cup[0], cup[1], z]))
    if out:
        raise UsageError(
            f"{recording.source}: the cup at ({cup[0]:.3f}, {cup[1]:.3f}) m is out of the "
            "arm's reach: is the recording in our frame (z up, metres, the robot's base at "
            "the origin; --frame), and where is its cup (--cup X,Y)?"
        )
    return head, cup


def _say(mode: str, seed: int, result: Any) -> None:
    outcome = "success" if result.success else "no success"
    print(
        f"mode {mode}, seed {seed}: {outcome} after {result.time_s:.3f} s; "
        f"gripper path {result.path_length_m:.3f} m, peak speed {result.peak_speed_mps:.3f} m/s, "
        f"mean alpha {result.mean_alpha:.3f} over {result.samples} samples"
    )


def _episode(
    args: argparse.Namespace, cell: Any, config: Any, operator: Any, session_cls: Any
) -> None:
    """One scripted episode, its line printed (and its bag recorded, with --record)."""
    progress = None
    if sys.stderr.isatty() and config.seconds > 30:

        def progress(done: float, total: float) -> None:
            print(f"\rsimulated {done:6.1f} / {total:.1f} s", end="", file=sys.stderr, flush=True)

    recorder = None
    if args.record:
        from ..transport.record import BagRecorder

        recorder = BagRecorder(args.record)
    try:
        result = session_cls(cell, operator, config, recorder).run(
            seed=args.seed, progress=progress
        )
    finally:
        if recorder is not None:
            recorder.close()
            print(f"recorded {recorder.message_count} messages to {args.record}")
    if progress is not None:
        print(file=sys.stderr)
    _say(str(config.mode), args.seed, result)


def _compare(modes: list[str], trials: list[Any], floor: float) -> None:
    """A recording that looks away: each mode's path while away, beside the floor (an
    oracle stopping the arm when the look away begins, in D) and D's."""
    paths = {
        m: float(tr.outcome.row["distracted_path_m"]) for m, tr in zip(modes, trials, strict=True)
    }
    d_path = paths.get("D")
    print("  gripper path while the operator looks away (the label's first look away):")
    rows = [("floor (D, stopped when the look away begins)", floor)]
    rows += [(f"mode {m}", path) for m, path in paths.items()]
    for name, path in rows:
        ratio = f"  {path / d_path:.3f} of D's" if d_path else ""
        print(f"    {name:<46} {path:.3f} m{ratio}")


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _write_study(folder: Path, outcomes: list[Any]) -> None:
    """trials.csv and samples.csv of the recordings' trials, then ``aa analyze``'s
    summary, figures and report."""
    from ..study.analysis import analyze
    from ..study.experiment import MAYBE_WRITTEN
    from ..study.runner import write_samples, write_trials
    from .experiment import print_summary

    folder.mkdir(parents=True, exist_ok=True)
    for name in MAYBE_WRITTEN:  # an earlier study's here: not to be analysed with these
        (folder / name).unlink(missing_ok=True)
    write_trials(folder / "trials.csv", outcomes)
    write_samples(folder / "samples.csv", outcomes)
    summary = analyze(folder)
    print_summary(summary)
    for name, v in summary["variants"].items():
        for kind, sg in v.get("safety_goals_by_kind", {}).items():
            g = sg["goals"]
            bits = ", ".join(
                f"{label} {g[key]['value']:.3f}"
                for key, label in (
                    ("path_I_over_D", "path I / D"),
                    ("path_S_over_D", "S / D"),
                    ("auc", "AUC"),
                )
                if key in g and _finite(g[key]["value"])
            )
            print(f"  [{name}] kind {kind}: {sg['met']}/{sg['of']} goals met; {bits}")
    print("  (open loop: read the paths while away and the confidence's figures; completion "
          "times and success need an operator who sees this arm: docs/sim.md)")  # fmt: skip
    print(f"wrote {folder}/: trials.csv, samples.csv, summary.json, report.html")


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
            "each mode's gripper path while away beside teleoperation's and the floor's, "
            "and with --out it writes the recordings' trials and holds them to the study's "
            "goals. "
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
    sm.add_argument(
        "--seed", type=seed_number, default=0, help="seed of the cup pose, noise, latency"
    )
    sm.add_argument(
        "--no-latency",
        dest="latency",
        action="store_false",
        help="no delay on the operator link (default: mean 140.9 ms, sd 70.2 ms)",
    )
    sm.add_argument(
        "--trace", metavar="FILE", nargs="+",
        help="recorded operators to play instead of the scripted reach, one after the "
        "other: samples CSV or Parquet files (aa infer's columns) or bags of the /vr_rig "
        "topics (ROS 2: a folder, .mcap, .db3; ROS 1: .bag), in our frame (z up, the "
        "robot's base at the origin)",
    )  # fmt: skip
    sm.add_argument(
        "--out", metavar="DIR",
        help="with --trace: write the recordings' trials.csv and samples.csv to DIR, "
        "one trial per recording and mode, and analyse them as aa analyze does (the "
        "study's goals, report.html)",
    )  # fmt: skip
    sm.add_argument(
        "--jobs", type=positive_int, default=1,
        help="with --trace: worker processes for the recordings (default 1)",
    )  # fmt: skip
    sm.add_argument(
        "--kind-by-folder", action="store_true",
        help="with --trace --out: each recording's operator kind is its folder's name "
        "(recordings/glance/a.csv: glance), and the goals are given per kind too",
    )  # fmt: skip
    sm.add_argument(
        "--label", metavar="COLUMN",
        help="with --trace: a 0/1 column saying when the operator looked away (the path "
        "while away is its first look away's; every one counts in the confidence's figures)",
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
