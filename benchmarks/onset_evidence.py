"""What a head tracker shows in the first 0.1 s of a look away, against focused work: why
the detection AUC's remaining loss (docs/study.md, "Which goals are not met") is not a
filter's to win.

Runs every trial of a study seed with the recommended preset, keeps each sample the
pipeline received (head and proxy poses, alpha, the distracted label), and prints:
- the gaze angle between the head's ray and the proxy, and the head's angular speed over
  one and three samples: their percentiles on focused samples and on the samples of the
  first 0.1 s of each look away ("onset");
- the AUC of alpha as it is, and for each size k of a penalty on the head's speed w over
  one sample (alpha x (1 - k clip((w - w0) / w1, 0, 1)), the best of 6 settings of w0
  and w1) the AUC it gives after the fact, with its focused samples' mean alpha and
  share below 0.5 ("focused": every sample outside a look away, in any trial): the
  price of each point of AUC, and the ceiling.

Defaults to the tuning seeds 7 and 11 (docs/study.md, "Calibration"); the reported seeds
2020 and 2021 are refused, as by tune_preset.py.

    .venv/bin/python benchmarks/onset_evidence.py [--seed 7 --seed 11] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from adaptive_autonomy.presets import preset
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trial
from adaptive_autonomy.study.stats import detection_auc
from adaptive_autonomy.trials.protocol import TrialSpec, plan_trials

REPORTED = (2020, 2021)
ONSET_S = 0.1


def _config(seed: int) -> StudyConfig:
    return dataclasses.replace(StudyConfig(), seed=seed, calibration_seed=seed + 1000)


def trial_stream(job: tuple[TrialSpec, StudyConfig]) -> tuple[bool, np.ndarray]:
    """One trial's received samples: (focused trial?, rows of t, head position (3), head
    wxyz (4), proxy position (3), alpha, distracted)."""
    spec, cfg = job
    rows: list[list[float]] = []

    def listen(s, _c, _r) -> None:  # type: ignore[no-untyped-def]
        rows.append([s.t, *s.head.position.tolist(), *s.head.wxyz.tolist(),
                     *s.proxy.position.tolist()])  # fmt: skip

    out = run_trial(spec, cfg, "recommended", preset("recommended"), listeners=[listen])
    table = np.asarray(rows, dtype=np.float64)
    return spec.distraction is None, np.column_stack([table, out.samples[:, 1], out.samples[:, 4]])


def features(a: np.ndarray) -> dict[str, np.ndarray]:
    """Per sample: the gaze angle to the proxy [deg] and the head's angular speed over 1
    and 3 samples [deg/s] (0 for the first samples)."""
    t, head, q, proxy = a[:, 0], a[:, 1:4], a[:, 4:8], a[:, 8:11]
    w, x, y, z = q.T
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    fwd = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    d = proxy - head
    theta = np.degrees(
        np.arctan2(np.linalg.norm(np.cross(fwd, d), axis=1), np.einsum("ij,ij->i", fwd, d))
    )
    out = {"gaze angle [deg]": theta}
    for k in (1, 3):
        c = np.clip(np.einsum("ij,ij->i", fwd[k:], fwd[:-k]), -1.0, 1.0)
        speed = np.degrees(np.arccos(c)) / np.maximum(t[k:] - t[:-k], 1e-9)
        out[f"head speed over {k} sample{'s' if k > 1 else ''} [deg/s]"] = np.concatenate(
            [np.zeros(k), speed]
        )
    return out


def report(seed: int, jobs: int) -> str:
    cfg = _config(seed)
    specs = plan_trials(cfg)
    with ProcessPoolExecutor(jobs) as pool:
        streams = list(pool.map(trial_stream, [(s, cfg) for s in specs], chunksize=4))
    feats: dict[str, list[np.ndarray]] = {}
    alpha, label, onset, focused_trial = [], [], [], []
    for focused, a in streams:
        for name, v in features(a).items():
            feats.setdefault(name, []).append(v)
        lab = a[:, 12] > 0.5
        first = np.zeros(len(a), dtype=bool)
        if lab.any():
            t0 = a[np.argmax(lab), 0]
            first = (a[:, 0] >= t0) & (a[:, 0] < t0 + ONSET_S)
        alpha.append(a[:, 11])
        label.append(lab)
        onset.append(first)
        focused_trial.append(np.full(len(a), focused))
    al, lab, on = np.concatenate(alpha), np.concatenate(label), np.concatenate(onset)
    foc = ~lab
    lines = [
        f"Seed {seed}: {len(streams)} trials, {al.size:,} samples, {lab.sum():,} while "
        f"looking away, {on.sum():,} of them in the first {ONSET_S:g} s.",
        "",
        "| feature | focused p50 | p90 | p99 | onset p10 | p50 | p90 |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    cat = {name: np.concatenate(v) for name, v in feats.items()}
    for name, v in cat.items():
        f = np.percentile(v[foc], [50, 90, 99])
        o = np.percentile(v[on], [10, 50, 90])
        lines.append(f"| {name} | " + " | ".join(f"{x:.1f}" for x in (*f, *o)) + " |")
    base = detection_auc(al, lab)
    speed = cat["head speed over 1 sample [deg/s]"]
    below = float(np.mean(al[foc] < 0.5))
    lines += [
        "",
        f"AUC {base:.4f} as it is: focused mean alpha {al[foc].mean():.4f}, "
        f"{below * 100:.2f} % of focused samples below 0.5 (most of them while alpha comes "
        "back after a look away). The best head-speed penalty of each size k "
        "(alpha x (1 - k clip((w - w0) / w1, 0, 1)), w0 in 20, 40, 60 deg/s, w1 in 60, 150 "
        "deg/s):",
        "",
        "| k | w0 [deg/s] | w1 [deg/s] | AUC | focused mean alpha | focused below 0.5 |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for k in (0.005, 0.02, 0.05, 0.1, 0.2, 0.4):
        best = None
        for w0, w1 in itertools.product((20.0, 40.0, 60.0), (60.0, 150.0)):
            a2 = al * (1.0 - k * np.clip((speed - w0) / w1, 0.0, 1.0))
            auc = detection_auc(a2, lab)
            if best is None or auc > best[0]:
                best = (auc, w0, w1, float(a2[foc].mean()), float(np.mean(a2[foc] < 0.5)))
        assert best is not None
        auc, w0, w1, mean_focused, fa = best
        lines.append(
            f"| {k:g} | {w0:g} | {w1:g} | {auc:.4f} | {mean_focused:.4f} | {fa * 100:.2f} % |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, action="append", help="study seed (repeatable)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    seeds = args.seed or [7, 11]
    if any(s in REPORTED for s in seeds):
        print(f"error: seeds {REPORTED} are the reported ones; use others", file=sys.stderr)
        return 2
    for s in seeds:
        print(report(s, args.jobs), "\n", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
