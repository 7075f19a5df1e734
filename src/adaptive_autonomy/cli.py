"""The ``aa`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import AdaptiveAutonomyError


def _infer(args: argparse.Namespace) -> int:
    import numpy as np

    from .batch import infer_batch
    from .config import InferenceConfig
    from .samples_io import read_samples, write_estimates
    from .status import REJECTED

    cfg = InferenceConfig(
        window_s=args.window,
        max_samples=args.max_samples,
        distance_scale=args.distance_scale,
        sigma_scale=args.sigma_scale,
        rays=args.rays,
        forward_axis=args.forward_axis,
    )
    source = Path(args.input)
    if source.is_dir() or source.suffix in (".mcap", ".bag", ".db3"):
        from .transport.replay import infer_bag

        _, est = infer_bag(source, cfg, engine=args.engine)
    else:
        samples = read_samples(source)
        est = infer_batch(
            samples.t,
            samples.head_pos,
            samples.head_wxyz,
            samples.proxy_pos,
            samples.proxy_wxyz,
            config=cfg,
            engine=args.engine,
        )
    progress = None
    if sys.stderr.isatty() and len(est) > 200_000:

        def progress(done: int, total: int) -> None:
            print(f"\rwriting {done}/{total} rows", end="", file=sys.stderr, flush=True)

    write_estimates(args.output, est, progress)
    if progress is not None:
        print(file=sys.stderr)
    rejected = int(np.count_nonzero(est.status & REJECTED))
    mean_alpha = float(est.alpha.mean()) if len(est) else 0.0
    print(f"{len(est)} samples -> {args.output}: {rejected} rejected, mean alpha {mean_alpha:.3f}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(seed=args.seed, speed=0.0 if args.fast else args.speed)
    return 0


def _sim(args: argparse.Namespace) -> int:
    try:
        from .sim import Cell, Session, SessionConfig, write_png
    except ImportError as exc:
        raise _UsageError(str(exc)) from None
    from .operators.latency import LatencyModel
    from .operators.scripted import ScriptedReach

    latency = LatencyModel() if args.latency else LatencyModel(0.0, 0.0)
    config = SessionConfig(mode=args.mode, seconds=args.seconds, latency=latency)
    cell = Cell()
    progress = None
    if sys.stderr.isatty() and args.seconds > 30:

        def progress(done: float, total: float) -> None:
            print(f"\rsimulated {done:6.1f} / {total:.1f} s", end="", file=sys.stderr, flush=True)

    recorder = None
    if args.record:
        from .transport.record import BagRecorder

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


def _progress_bar(stage: str, done: int, total: int) -> None:
    if not sys.stderr.isatty():  # a log: one line per stage
        if done == total:
            print(f"{stage}: {total} trials done", file=sys.stderr, flush=True)
        return
    width = 30
    full = int(width * done / max(total, 1))
    end = "\n" if done == total else ""
    bar = "#" * full + "." * (width - full)
    print(f"\r{stage:<12} [{bar}] {done}/{total}", end=end, file=sys.stderr, flush=True)


def _experiment(args: argparse.Namespace) -> int:
    import time

    from .study.config import load_config
    from .study.experiment import run_experiment

    config = load_config(args.config)
    if args.subjects or args.trials:
        from dataclasses import replace

        config = replace(
            config,
            subjects=args.subjects or config.subjects,
            trials=args.trials or config.trials,
        )
    if args.no_calibration:
        from dataclasses import replace

        config = replace(config, calibrate=False)
    t0 = time.monotonic()
    summary = run_experiment(
        config, args.out, jobs=args.jobs, progress=_progress_bar, record=args.record
    )
    took = time.monotonic() - t0
    _print_summary(summary)
    print(f"wrote {args.out}/: trials.csv, samples.csv, summary.json, report.html ({took:.1f} s)")
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from .study.analysis import analyze

    folder = Path(args.folder)
    if not (folder / "trials.csv").exists():
        raise _UsageError(f"{folder} has no trials.csv (run aa experiment first)")
    summary = analyze(folder, figures=not args.no_figures)
    _print_summary(summary)
    print(f"wrote {folder}/summary.json" + ("" if args.no_figures else " and report.html"))
    return 0


def _print_summary(summary: dict) -> None:
    for name, v in summary["variants"].items():
        ct = {(t["a"], t["b"]): t for t in v["completion_time"]}
        ma = {(t["a"], t["b"]): t for t in v["mean_alpha"]}
        t_11 = ct[("1D", "1I")]
        a_01 = ma[("0I", "1I")]
        auc = v.get("auc")
        auc_text = f"{auc:.3f}" if isinstance(auc, float) else "-"

        def f(x: object, fmt: str) -> str:
            return format(x, fmt) if isinstance(x, (int, float)) else "-"

        sa = v["safety"]
        print(
            f"[{name}] {v['trials']} trials {v['counts']}: completion 1D "
            f"{f(t_11['mean_a'], '.2f')} s vs 1I {f(t_11['mean_b'], '.2f')} s "
            f"(p {f(t_11['p_student'], '.3g')}); mean alpha 0I {f(a_01['mean_a'], '.3f')} vs "
            f"1I {f(a_01['mean_b'], '.3f')} (p {f(a_01['p_student'], '.3g')}); detection AUC "
            f"{auc_text}; distracted path 1I {f(sa['path_1I_mean_m'], '.3f')} m vs 1D "
            f"{f(sa['path_1D_mean_m'], '.3f')} m"
        )


def _replay(args: argparse.Namespace) -> int:
    from .config import InferenceConfig
    from .transport.replay import replay

    report = replay(
        args.bag, mode=args.mode, config=InferenceConfig(window_s=args.window), settle_s=args.settle
    )
    same = report.first_difference_t is None and report.compared > 0
    print(
        f"{args.bag}: {report.samples} samples replayed, {report.compared} compared with the "
        f"recording: max |alpha diff| {report.max_alpha_diff:.3g}, max target diff "
        f"{report.max_target_diff_m:.3g} m; "
        + (
            "identical"
            if same
            else "nothing recorded to compare with"
            if report.first_difference_t is None
            else f"first difference at t = {report.first_difference_t:.6f} s"
        )
    )
    return 0 if same or not args.strict else 1


def _ros1(args: argparse.Namespace) -> int:
    from .transport import ros1

    if args.ros1_command == "doctor":
        try:
            d = ros1.doctor(fix=True)
        except AdaptiveAutonomyError as exc:
            raise _UsageError(str(exc)) from None

        def state(missing: tuple[str, ...]) -> str:
            return "ok" if not missing else "missing " + ", ".join(missing)

        lines = [
            f"Debian ROS packages: {state(d.missing_debian)}",
            f"pip modules (the [ros1] extra): {state(d.missing_pip)}",
            f"commands: {state(d.missing_commands)}",
            f"shim: {d.shim or 'not installed'}",
            f"rospy importable: {'yes' if d.importable else 'no'}",
        ]
        print("\n".join(lines))
        if d.missing_debian or d.missing_commands:
            print(
                "install with: apt-get install -y ros-core python3-rospy python3-rosbag "
                "python3-geometry-msgs python3-std-msgs"
            )
        if d.missing_pip:
            print("install with: pip install 'adaptive-autonomy[ros1]'")
        return 0 if d.ok else 1
    try:
        ros1.run_node(args.node)
    except AdaptiveAutonomyError as exc:
        raise _UsageError(str(exc)) from None
    return 0


def _zenoh(args: argparse.Namespace) -> int:
    from .config import InferenceConfig

    try:
        from .transport.zenoh_nodes import run_nodes
    except ImportError as exc:
        raise _UsageError(f"{exc}: pip install 'adaptive-autonomy[zenoh]'") from None
    cfg = InferenceConfig(
        window_s=args.window, distance_scale=args.distance_scale, sigma_scale=args.sigma_scale
    )
    cup = tuple(float(v) for v in args.cup.split(","))
    if len(cup) != 3:
        raise _UsageError("--cup takes x,y,z")
    run_nodes(
        args.nodes,
        args.listen or [],
        args.connect or [],
        args.mode,
        cfg,
        (cup[0], cup[1], cup[2]),
        sync=args.sync,
    )
    return 0


def _record(args: argparse.Namespace) -> int:
    try:
        from .transport.zenoh_nodes import record
    except ImportError as exc:
        raise _UsageError(f"{exc}: pip install 'adaptive-autonomy[zenoh,record]'") from None
    n = record(args.output, args.listen or [], args.connect or [], args.mode, args.seconds)
    print(f"recorded {n} messages to {args.output}")
    return 0


class _UsageError(Exception):
    """A problem with the command line or the environment, reported without a traceback."""


def _console(args: argparse.Namespace) -> int:
    from .config import InferenceConfig
    from .console import Console, ConsoleConfig

    cfg = ConsoleConfig(
        host=args.host,
        port=args.port,
        token=args.token,
        mode=args.mode,
        operator=args.operator,
        seed=args.seed,
        inference=InferenceConfig(distance_scale=args.distance_scale, sigma_scale=args.sigma_scale),
        experiment=args.experiment,
        trials=args.trials,
        results=args.results,
        record=args.record,
        shadows=args.shadows,
        publish=args.publish,
        zenoh_listen=tuple(args.listen),
        zenoh_connect=tuple(args.connect),
    )
    console = Console(cfg).start()
    try:
        what = "experiment mode" if cfg.experiment else f"live, mode {console.pipeline.mode.value}"
        print(f"aa console ({what}, operator: {cfg.operator}): open {console.url}", flush=True)
        if console.token is not None:
            print("  the token is required in the URL; keep it secret", flush=True)
        print("  press Ctrl-C to stop", flush=True)
        console.wait(args.seconds)
    finally:
        console.stop()
    if cfg.experiment and console.experiment is not None and console.experiment.rows:
        print(f"{len(console.experiment.rows)} trials appended to {cfg.results}/trials.csv")
    if cfg.record:
        print(f"recorded to {cfg.record}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``aa`` (also used to check the docs)."""
    parser = argparse.ArgumentParser(
        prog="aa",
        description=(
            "adaptive-autonomy: infer where a teleoperator intends to go from where their "
            "head and hand point, score how far they can be trusted (alpha), and slow the "
            "robot when they are distracted."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "infer",
        help="run the head-hand inference over a CSV of samples or a bag",
        description=(
            "Run the head-hand inference over a CSV of operator samples (or the head and "
            "proxy topics of a bag) and write the "
            "per-sample estimates (inferred point, line distance d, inferred target, "
            "sigma_n, alpha, rubber target, status) as CSV. Input columns: t, head_x, "
            "head_y, head_z, head_qw, head_qx, head_qy, head_qz, proxy_x, ..., proxy_qz "
            "(metres, seconds, quaternions w x y z). The defaults are the thesis's method."
        ),
    )
    p.add_argument(
        "input", type=Path, help="samples CSV, or a bag (ROS 2 folder, .mcap, ROS 1 .bag)"
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="estimates CSV to write")
    p.add_argument("--window", type=float, default=0.5, help="window length [s] (default 0.5)")
    p.add_argument("--max-samples", type=int, default=None, help="cap on samples in the window")
    p.add_argument(
        "--distance-scale", type=float, default=1.0, help="d0 in erf(d0/d) [m] (default 1)"
    )
    p.add_argument(
        "--sigma-scale", type=float, default=1.0, help="s0 in erf(s0/sigma_n) [m] (default 1)"
    )
    p.add_argument(
        "--rays", action="store_true", help="keep closest points in front of head and proxy"
    )
    p.add_argument(
        "--forward-axis", default="+x", help="forward axis of the poses: +x (default), -z, +z, ..."
    )
    p.add_argument(
        "--engine",
        default="auto",
        choices=("auto", "numpy", "compiled"),
        help="batch engine: numpy, compiled (needs the [fast] extra: numba), or auto "
        "(compiled for long files when numba is installed; the default)",
    )
    p.set_defaults(func=_infer)

    d = sub.add_parser(
        "demo",
        help="show the inference live on a built-in synthetic operator",
        description=(
            "Replay a built-in synthetic operator session (a focused reach, then a "
            "distracted stretch) through the inference and print alpha, d and sigma_n live."
        ),
    )
    d.add_argument("--seed", type=int, default=0, help="seed of the synthetic session")
    d.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    d.add_argument("--fast", action="store_true", help="no waiting: run as fast as possible")
    d.set_defaults(func=_demo)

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
    sm.add_argument("--camera", default="front", help="front (default), side or top")
    sm.add_argument("--width", type=int, default=640, help="image width (default 640)")
    sm.add_argument("--height", type=int, default=480, help="image height (default 480)")
    sm.set_defaults(func=_sim)

    rc = sub.add_parser(
        "record",
        help="record the thesis's topics from Zenoh to a ROS 2 MCAP bag",
        description=(
            "Subscribe to every topic of the thesis's graph on Zenoh and write them to a new "
            "ROS 2 MCAP bag (crash-safe: at most the last second is lost) until Ctrl-C or "
            "--seconds. ROS 1 graphs record with rosbag record; aa replay reads both."
        ),
    )
    rc.add_argument("-o", "--output", required=True, help="new bag folder")
    rc.add_argument("--listen", action="append", help="endpoint to listen on")
    rc.add_argument("--connect", action="append", help="endpoint to connect to")
    rc.add_argument("--mode", default="peer", choices=("peer", "client", "router"))
    rc.add_argument("--seconds", type=float, help="stop after this long")
    rc.set_defaults(func=_record)

    rp = sub.add_parser(
        "replay",
        help="replay a bag through the pipeline and compare with what it recorded",
        description=(
            "Read the head and proxy poses of a bag (a ROS 2 MCAP or SQLite bag folder, a "
            ".mcap file, or a ROS 1 .bag), run them through a fresh pipeline as fast as "
            "possible, and report where the recomputed user_alpha and user_target differ "
            "from the recorded ones."
        ),
    )
    rp.add_argument("bag", help="bag folder, .mcap or .bag file")
    rp.add_argument("--mode", default="I", help="pipeline mode (default I)")
    rp.add_argument("--window", type=float, default=0.5, help="inference window [s]")
    rp.add_argument("--strict", action="store_true", help="exit 1 if anything differs")
    rp.add_argument(
        "--settle",
        type=float,
        default=0.0,
        help="skip comparing the first SETTLE seconds (a bag that started mid-stream "
        "differs until one window has passed)",
    )
    rp.set_defaults(func=_replay)

    r1 = sub.add_parser(
        "ros1",
        help="ROS 1 nodes with the thesis's names and topics",
        description=(
            "ROS 1 interoperability. 'doctor' makes Debian's rospy importable from this "
            "environment (a narrow shim) and says what is missing; 'run NODE' runs one of "
            "the thesis's nodes (aa_user_inference, aa_auto_inference, aa_shared, "
            "sim_ros_interface, vr_rig) "
            "against ROS_MASTER_URI (default http://127.0.0.1:11311); node parameters are "
            "private rosparams, e.g. _window_s:=0.3."
        ),
    )
    r1sub = r1.add_subparsers(dest="ros1_command", metavar="ROS1_COMMAND", required=True)
    r1sub.add_parser("doctor", help="set up the rospy shim, or say what is missing")
    rn = r1sub.add_parser("run", help="run a node")
    rn.add_argument(
        "node",
        choices=(
            "aa_user_inference",
            "aa_auto_inference",
            "aa_shared",
            "sim_ros_interface",
            "vr_rig",
        ),
    )
    rn.add_argument("ros_args", nargs=argparse.REMAINDER, help="ROS remappings and _param:=value")
    r1.set_defaults(func=_ros1)

    zn = sub.add_parser(
        "zenoh",
        help="run nodes over Zenoh, to spread the parts over machines without ROS",
        description=(
            "Run one or more of the thesis's nodes (vr_rig, aa_user_inference, "
            "aa_auto_inference, aa_shared, sim_ros_interface) in one process over one Zenoh "
            "session, with the topics laid out as rmw_zenoh does (docs/deploy.md). Endpoints "
            "are explicit: nothing listens on every interface, and multicast scouting is off."
        ),
    )
    znsub = zn.add_subparsers(dest="zenoh_command", metavar="ZENOH_COMMAND", required=True)
    zr = znsub.add_parser("run", help="run nodes")
    zr.add_argument("nodes", nargs="+", help="node names")
    zr.add_argument(
        "--listen", action="append", help="endpoint to listen on, e.g. tcp/10.0.0.2:7447"
    )
    zr.add_argument("--connect", action="append", help="endpoint to connect to")
    zr.add_argument("--mode", default="peer", choices=("peer", "client", "router"))
    zr.add_argument("--window", type=float, default=0.5, help="inference window [s]")
    zr.add_argument("--distance-scale", type=float, default=1.0, help="d0 [m]")
    zr.add_argument("--sigma-scale", type=float, default=1.0, help="s0 [m]")
    zr.add_argument(
        "--cup", default="0.7,0.2,0.1", help="vr_rig: where the operator reaches, x,y,z"
    )
    zr.add_argument(
        "--sync",
        default="exact",
        choices=("exact", "latest"),
        help="aa_user_inference: pair head and proxy by equal stamps (exact, the default) "
        "or each proxy with the latest head (latest)",
    )
    zn.set_defaults(func=_zenoh)

    co = sub.add_parser(
        "console",
        help="the operator console in the browser: drive the simulated UR10 (viser)",
        description=(
            "Serve the operator console: the MuJoCo work cell, the pipeline and the controls "
            "in the browser. Your view is the operator's head; drag the gizmo (the "
            "interaction proxy), turn Tracking on and the arm follows. --experiment runs the "
            "thesis's protocol for a subject (20 trials, hidden conditions, bell and "
            "distractor, Likert questions) and appends to RESULTS/trials.csv. Needs the "
            "[console] and [sim] extras."
        ),
    )
    co.add_argument("--host", default="127.0.0.1", help="address (default 127.0.0.1)")
    co.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    co.add_argument(
        "--token",
        help="secret required in the URL (default: none on loopback, a random one elsewhere)",
    )
    co.add_argument("--mode", default="I", help="starting mode: D, I or S (default I)")
    co.add_argument(
        "--operator",
        default="human",
        choices=("human", "simulated"),
        help="who drives: the browser (default) or a simulated operator while you watch",
    )
    co.add_argument("--seed", type=int, default=0, help="seed of the cups and the protocol")
    co.add_argument(
        "--distance-scale", type=float, default=1.0, help="d0 in erf(d0/d) [m] (default 1)"
    )
    co.add_argument(
        "--sigma-scale", type=float, default=1.0, help="s0 in erf(s0/sigma_n) [m] (default 1)"
    )
    co.add_argument("--experiment", action="store_true", help="run the protocol for a subject")
    co.add_argument("--trials", type=int, default=20, help="trials per subject (default 20)")
    co.add_argument(
        "--results",
        default="console-results",
        help="experiment output folder (default console-results/)",
    )
    co.add_argument("--record", metavar="BAG", help="record every topic to a new MCAP bag folder")
    co.add_argument(
        "--no-shadows",
        dest="shadows",
        action="store_false",
        help="no shadows: faster in a browser without a GPU (lower input latency)",
    )
    co.add_argument(
        "--publish",
        choices=("ros1", "zenoh"),
        help="also be the /vr_rig node: publish the head and proxy poses on ROS 1 or Zenoh",
    )
    co.add_argument(
        "--listen", action="append", default=[], help="with --publish zenoh: endpoint to listen on"
    )
    co.add_argument(
        "--connect",
        action="append",
        default=[],
        help="with --publish zenoh: endpoint to connect to",
    )
    co.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    co.set_defaults(func=_console)

    ex = sub.add_parser(
        "experiment",
        help="run the thesis's 2x2 study on simulated operators and write a report",
        description=(
            "Run the thesis's study in silico: simulated subjects x trials with the "
            "conditions (distractor 0/1 x mode D/I) drawn at random per trial and hidden "
            "from the operator model, in the MuJoCo cell; calibrate d0 and s0 on separate "
            "trials; write trials.csv, samples.csv, summary.json, figures and report.html. "
            "Needs the [sim] and [study] extras."
        ),
    )
    ex.add_argument("--config", help="study TOML (default: the built-in thesis study)")
    ex.add_argument("--out", default="results", help="results folder (default results/)")
    ex.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ex.add_argument("--subjects", type=int, help="override the number of subjects")
    ex.add_argument("--trials", type=int, help="override the trials per subject")
    ex.add_argument("--no-calibration", action="store_true", help="skip the calibrated variant")
    ex.add_argument(
        "--record", action="store_true", help="also record every trial to a bag under OUT/bags/"
    )
    ex.set_defaults(func=_experiment)

    an = sub.add_parser(
        "analyze",
        help="rerun the statistics and the report on a results folder",
        description=(
            "Read trials.csv (and samples.csv) of a results folder, from aa experiment or "
            "from the console's experiment mode, and write summary.json, figures and "
            "report.html."
        ),
    )
    an.add_argument("folder", help="results folder with trials.csv")
    an.add_argument("--no-figures", action="store_true", help="statistics only (no matplotlib)")
    an.set_defaults(func=_analyze)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``aa``. Returns the exit code: 0 ok, 2 bad input or usage."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except _UsageError as exc:
        print(f"aa {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (AdaptiveAutonomyError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        where = (
            f"{args.input}: "
            if isinstance(exc, AdaptiveAutonomyError) and hasattr(args, "input")
            else ""
        )
        print(f"aa {args.command}: error: {where}{exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = {
            "mujoco": "sim",
            "matplotlib": "study",
            "rosbags": "record",
            "mcap": "record",
            "zenoh": "zenoh",
            "numba": "fast",
            "rospy": "ros1",
            "viser": "console",
            "trimesh": "console",
        }.get(exc.name or "", "")
        hint = f": pip install 'adaptive-autonomy[{extra}]'" if extra else ""
        print(f"aa {args.command}: error: needs the module {exc.name!r}{hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
