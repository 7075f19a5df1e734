"""What ``gaze_lead_noise`` does on hand-made traces (tests/test_attention.py's reaches at
90 Hz, the head's tracker noise white a sample): the share of a focused reach's samples
with alpha below 0.5, and how soon after a 90 deg head turn (0.3 s, min-jerk) alpha falls
below 0.5, per tracker noise and k, the recommended preset otherwise. Writes nothing.

    .venv/bin/python benchmarks/lead_noise.py [--reaches 5]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from adaptive_autonomy import HeadHandInference, Pose
from test_attention import RECOMMENDED, reach, stream


def settled_rms(cfg, noise: float) -> float:  # type: ignore[no-untyped-def]
    """The filter's running RMS of the lead's growth at the end of an 8 s focused reach,
    [deg]."""
    t, hp, hq, pp, pq = reach(8.0, noise_deg=noise)
    inf = HeadHandInference(cfg)
    for i in range(len(t)):
        inf.update(t[i], Pose(hp[i], hq[i]), Pose(pp[i], pq[i]))
    return math.degrees(math.sqrt(inf._attention._noise2))  # type: ignore[union-attr]


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--reaches", type=int, default=5, help="reaches of each (default 5)")
    args = ap.parse_args()
    print(
        "| tracker noise | gaze_lead_noise | focused samples below 0.5 | drop after the turn [s] "
        "| the lead's RMS after 8 s [deg] |"
    )
    print("| --- | --- | --- | --- | --- |")
    for noise in (0.3, 0.6, 2.0, 4.0, 6.0):
        for k in (0.0, 2.0, 3.0):
            cfg = replace(RECOMMENDED, gaze_lead_noise=k)
            low, drops = [], []
            for seed in range(args.reaches):
                est = stream(cfg, *reach(8.0, seed=seed, noise_deg=noise))
                low.append(np.mean([e.alpha < 0.5 for e in est]))
                t, *rest = reach(4.0, turn_at=1.5, seed=seed, noise_deg=noise)
                alpha = np.array([e.alpha for e in stream(cfg, t, *rest)])
                drops.append(t[np.flatnonzero((t >= 1.5) & (alpha < 0.5))[0]] - 1.5)
            rms = f"{settled_rms(cfg, noise):.2f}" if k > 0 else ""
            print(
                f"| {noise:g} deg | {k:g} | {100 * np.mean(low):.1f} % (at most "
                f"{100 * max(low):.1f} %) | median {np.median(drops):.3f}, at most "
                f"{max(drops):.3f} | {rms} |"
            )


if __name__ == "__main__":
    main()
