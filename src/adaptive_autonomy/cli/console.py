"""``aa console``: the operator console in the browser."""

from __future__ import annotations

import argparse

from ..watchdog import MAX_AGE_S, WatchdogConfig
from .common import (
    add_distro_option,
    add_inference_options,
    distro_of,
    domain_id,
    domain_of,
    inference_config,
    seed_number,
)


def run(args: argparse.Namespace) -> int:
    from ..console import Console, ConsoleConfig

    cfg = ConsoleConfig(
        host=args.host,
        port=args.port,
        token=args.token,
        mode=args.mode,
        operator=args.operator,
        seed=args.seed,
        inference=inference_config(args),
        preset=args.preset,
        experiment=args.experiment,
        trials=args.trials,
        practice=args.practice,
        modes=tuple(m.strip().upper() for m in args.modes.split(",") if m.strip()),
        results=args.results,
        record=args.record,
        shadows=args.shadows,
        publish=args.publish,
        zenoh_listen=tuple(args.listen),
        zenoh_connect=tuple(args.connect),
        zenoh_domain=domain_of(args) if args.publish == "zenoh" else 0,
        zenoh_distro=distro_of(args),
        watchdog=WatchdogConfig(max_age_s=args.input_timeout),
        tls_cert=args.tls_cert,
        tls_key=args.tls_key,
        tls_self_signed=args.tls_self_signed,
    )
    console = Console(cfg).start()
    try:
        what = "experiment mode" if cfg.experiment else f"live, mode {console.pipeline.mode.value}"
        urls = console.urls()
        print(f"aa console ({what}, operator: {cfg.operator}): open {urls[0]}", flush=True)
        for other in urls[1:]:
            print(f"  or, from another machine: {other}", flush=True)
        xr = console.urls(page="xr")
        print(f"  headset (WebXR) page: {xr[-1]}", flush=True)
        for other in xr[:-1]:
            print(f"    or: {other}", flush=True)
        _print_qr(xr[-1])
        if not cfg.tls and len(xr) > 1:
            print("  a headset on the network needs HTTPS for WebXR: add --tls-self-signed",
                  flush=True)  # fmt: skip
        if console.token is not None:
            print("  the token is required in the URL; keep it secret", flush=True)
        if console.fingerprint is not None:
            print(f"  TLS certificate SHA-256 fingerprint: {console.fingerprint}", flush=True)
        print("  press Ctrl-C to stop", flush=True)
        console.wait(args.seconds)
    finally:
        console.stop()
    if cfg.experiment and console.experiment is not None and console.experiment.rows:
        print(f"{len(console.experiment.rows)} trials appended to {cfg.results}/trials.csv")
    if cfg.record:
        print(f"recorded to {cfg.record}")
    return 0


def _print_qr(url: str) -> None:
    """The headset page's URL as a QR code in the terminal (when ``qrcode`` is installed
    and the URL is for another machine: a headset cannot open loopback)."""
    if "://127." in url or "://localhost" in url or "://[::1]" in url:
        return
    try:
        import qrcode
    except ImportError:
        return
    qr = qrcode.QRCode(border=1)
    qr.add_data(url)
    qr.print_ascii(invert=True)


def add(sub: argparse._SubParsersAction) -> None:
    co = sub.add_parser(
        "console",
        help="the operator console in the browser: drive the simulated UR10 (viser)",
        description=(
            "Serve the operator console: the MuJoCo work cell, the pipeline and the controls "
            "in the browser. Your view is the operator's head; drag the gizmo (the "
            "interaction proxy), turn Tracking on and the arm follows. --experiment runs the "
            "thesis's protocol for a subject (20 trials, hidden conditions, bell and "
            "distractor, Likert questions) and appends to RESULTS/trials.csv. A WebXR "
            "headset opens the printed /xr page instead: its head and right controller "
            "drive (grip: Tracking, trigger: gripper, B: recenter; docs/console.md, "
            "'Headset mode'). Needs the [console] and [sim] extras."
        ),
    )
    co.add_argument("--host", default="127.0.0.1", help="address (default 127.0.0.1)")
    co.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    co.add_argument(
        "--token",
        help="secret required in the URL, at least 16 characters (default: none on loopback, "
        "a random 128-bit one elsewhere)",
    )
    co.add_argument("--tls-cert", metavar="PEM", help="serve HTTPS with this certificate")
    co.add_argument("--tls-key", metavar="PEM", help="the certificate's private key")
    co.add_argument(
        "--tls-self-signed",
        action="store_true",
        help="serve HTTPS with a certificate made at start (its fingerprint is printed; "
        "a headset needs HTTPS for WebXR)",
    )
    co.add_argument("--mode", default="I", help="starting mode: D, I or S (default I)")
    co.add_argument(
        "--operator",
        default="human",
        choices=("human", "simulated"),
        help="who drives: the browser (default) or a simulated operator while you watch",
    )
    co.add_argument("--seed", type=seed_number, default=0, help="seed of the cups and the protocol")
    co.add_argument(
        "--input-timeout",
        type=float,
        default=MAX_AGE_S,
        metavar="SECONDS",
        help="stop the arm (a controlled stop) when the controlling browser has sent "
        f"nothing for this long (default {MAX_AGE_S:g}; the page sends a heartbeat)",
    )
    co.add_argument("--experiment", action="store_true", help="run the protocol for a subject")
    co.add_argument("--trials", type=int, default=20, help="trials per subject (default 20)")
    co.add_argument(
        "--practice",
        type=int,
        default=2,
        help="practice trials before them, in mode D, the second with the bell; written to "
        "RESULTS/practice.csv (default 2; 0: none)",
    )
    co.add_argument(
        "--modes",
        default="D,I",
        help="experiment mode's modes, comma-separated: D,I (the thesis's 2x2, default) or "
        "D,I,S (adds the shared mode)",
    )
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
    co.add_argument(
        "--domain",
        type=domain_id,
        metavar="ID",
        help="with --publish zenoh: the ROS domain id, 0-232 (default: $ROS_DOMAIN_ID, else 0)",
    )
    add_distro_option(co, "with --publish zenoh: ")
    co.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    add_inference_options(co)
    co.set_defaults(func=run)
