"""The terminal demo: the inference on the built-in synthetic session, live."""

from __future__ import annotations

import shutil
import sys
import time
from typing import TextIO

from .config import InferenceConfig
from .geometry import Pose
from .inference import HeadHandInference
from .synthetic import synthetic_session

#: The demo's second readout: an option set that separates focus from distraction on
#: this session: the recommended preset (the head's ray on the hand's work, attack and
#: release; docs/method.md, "Presets").
CALIBRATED = InferenceConfig.preset("recommended")


def bar(value: float, width: int = 20) -> str:
    """A bar of ``width`` cells for a value in [0, 1]."""
    value = min(max(value, 0.0), 1.0)
    full = round(value * width)
    return "#" * full + "." * (width - full)


def readout(
    t: float, phase: str, alpha: float, alpha_rec: float, d: float, sigma: float, columns: int
) -> str:
    """One line of the live read-out, fitted to a terminal ``columns`` wide: the bars
    shrink first, then d and sigma_n go (it is redrawn in place, so it must not wrap)."""
    tail = f" d={d:5.3f} m sigma_n={sigma:5.3f} m"
    head = f"t={t:5.2f}s {phase:<10}"
    fixed = len(head) + len(f" alpha {alpha:4.2f} || alpha* {alpha_rec:4.2f} ||")
    room = columns - 1 - fixed
    if room - len(tail) < 8:  # too narrow for both: keep the bars, drop d and sigma_n
        tail = ""
    width = max(2, min(20, (room - len(tail)) // 2))
    return (
        f"{head} alpha {alpha:4.2f} |{bar(alpha, width)}| alpha* {alpha_rec:4.2f} "
        f"|{bar(alpha_rec, width)}|{tail}"
    )


def run_demo(
    seed: int = 0,
    speed: float = 1.0,
    rate_hz: float = 20.0,
    out: TextIO | None = None,
) -> dict[str, float]:
    """Replay the synthetic session through two inferences and print a live readout.

    Args:
        seed: Seed of the synthetic session.
        speed: Playback speed; 1 is real time, 0 or less runs as fast as possible.
        rate_hz: Readout lines per simulated second.
        out: Where to print; stdout by default.

    Returns:
        Mean alpha of each inference over the focused and the distracted stretch.
    """
    out = out if out is not None else sys.stdout
    session = synthetic_session(seed)
    s = session.samples
    thesis = HeadHandInference()
    calibrated = HeadHandInference(CALIBRATED)
    live = out.isatty()
    columns = shutil.get_terminal_size((120, 24)).columns if live else 120
    every = max(1, round(90.0 / rate_hz))
    sums = {
        "thesis_focused": 0.0,
        "thesis_distracted": 0.0,
        "calibrated_focused": 0.0,
        "calibrated_distracted": 0.0,
    }
    counts = {"focused": 0, "distracted": 0}
    print(
        "adaptive-autonomy demo: head-hand inference on a synthetic operator "
        f"(seed {seed}).\nA focused reach to a cup for 6 s, then 6 s looking at a "
        "distractor and around.\n"
        "alpha: the thesis's formula (1 m scales); alpha*: the recommended preset "
        "(docs/method.md).\n",
        file=out,
    )
    start = time.monotonic()
    for i in range(len(s)):
        t = float(s.t[i])
        head = Pose(s.head_pos[i], s.head_wxyz[i])
        proxy = Pose(s.proxy_pos[i], s.proxy_wxyz[i])
        a = thesis.update(t, head, proxy)
        b = calibrated.update(t, head, proxy)
        phase = "distracted" if session.distracted[i] else "focused"
        counts[phase] += 1
        sums[f"thesis_{phase}"] += a.alpha
        sums[f"calibrated_{phase}"] += b.alpha
        if i % every:
            continue
        if speed > 0:
            delay = start + t / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        line = readout(t, phase, a.alpha, b.alpha, a.distance, a.sigma_n, columns)
        print(("\r" + line) if live else line, end="" if live else "\n", file=out, flush=True)
    result = {k: v / max(counts[k.split("_")[1]], 1) for k, v in sums.items()}
    print("\n" if live else "", file=out, end="")
    print(
        "\nmean alpha        focused  distracted\n"
        f"thesis (1 m)        {result['thesis_focused']:5.3f}   "
        f"{result['thesis_distracted']:5.3f}\n"
        f"recommended         {result['calibrated_focused']:5.3f}   "
        f"{result['calibrated_distracted']:5.3f}\n"
        "With the thesis's 1 m scales alpha barely falls: a known weakness it names. "
        "`aa infer --help` lists the options.",
        file=out,
    )
    return result
