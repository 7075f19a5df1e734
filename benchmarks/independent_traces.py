"""The recommended preset on labelled traces made without ``operators/``: a head and a
hand written here from scratch, so that what the confidence does on them is not what it
was tuned to. Scores each condition with ``study.stats.detection``, as ``aa infer
--label`` does, and prints one markdown table. Writes nothing.

Each trace is 30 trials of 8 s: a hand that reaches (minimum jerk, 0.9-1.6 s) to three
cups in turn and dwells 0.3-0.8 s at each; a head at a fixed place that looks where the
hand goes (the eyes lead the hand: it turns to each cup over 0.2-0.3 s from 0.1-0.4 s
before the reach to it starts), with a slow drift and white noise on its yaw and pitch;
one look away a trial, at 1-4.5 s, turning 60-140° to either side in 0.25-0.5 s (minimum
jerk), 0.4-2 s away, and back the same way; in half the trials the hand stops
while the head is away, in the other half it runs on. The label is the look away, from
the turn's start to the end of the turn back. Trials are 3 s apart in time (a new
episode by the stamps' jump). The conditions vary one thing at a time from the base
(90 Hz, 1° of noise, the proxy's ray on its goal): the rate, the noise, the proxy's
orientation (on the goal, pointing down as a gripper, fixed), and stamps jittered by up
to 0.3 of a sample's step, the head 1 m further from the work or 0.4 m nearer, looks
away of only 30-60° or 45-70°, 5 % of the head's poses lost (NaN: each is rejected,
so the arm holds and it scores as a sample below 0.5), and the head's noise smoothed, as
a camera's head-pose filter smooths it (a first-order low-pass of 0.1 s, the noise's own
size kept: each sample's noise is then nearly the last one's, and the tracker reads
quiet though the head's ray wanders by degrees over a tenth of a second). Each with the recommended
preset's lead as it is, following the tracker's jitter and wander (``gaze_lead_adapt``
and ``gaze_lead_wander``), following the jitter alone (``gaze_lead_wander`` off), and,
with ``gaze_lead_adapt`` off, counted whole (``gaze_lead_noise`` 0), beyond twice the
tracker's noise (2), and with no lead (``gaze_lead_gain`` 0).

    .venv/bin/python benchmarks/independent_traces.py [--seed 1] [--trials 30] [--only TEXT]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from typing import Any

import numpy as np

from adaptive_autonomy import infer_batch
from adaptive_autonomy.presets import preset
from adaptive_autonomy.samples_io import head_jitter_deg
from adaptive_autonomy.status import Status
from adaptive_autonomy.study.stats import detection


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _look(d: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """The (w, x, y, z) rotation whose +x is along ``d``, its y level."""
    x = d / np.linalg.norm(d)
    y = np.cross(up, x)
    if np.linalg.norm(y) < 1e-6:
        y = np.cross((0.0, 1.0, 0.0), x)
    y /= np.linalg.norm(y)
    m = np.stack([x, y, np.cross(x, y)], axis=1)
    w = math.sqrt(max(0.0, 1.0 + m.trace())) / 2.0
    if w > 1e-3:
        return np.array([w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
                         (m[1, 0] - m[0, 1]) / (4 * w)])  # fmt: skip
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    r = math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) / 2.0
    q = np.empty(4)
    q[0] = (m[k, j] - m[j, k]) / (4 * r)
    q[1 + i], q[1 + j], q[1 + k] = r, (m[j, i] + m[i, j]) / (4 * r), (m[k, i] + m[i, k]) / (4 * r)
    return q


def _rot(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * np.dot(axis, v) * (1 - c)


UP = np.array([0.0, 0.0, 1.0])


def _gaze(eye: np.ndarray, points: list[np.ndarray], starts: list[float], leads: list[float],
          shift_s: float, clock: float) -> np.ndarray:  # fmt: skip
    """Where the head looks on the work: at the cup of the reach to come from ``lead``
    before it starts, its direction moving there from the last cup over ``shift_s``
    (minimum jerk); at the hand's start before the first."""
    seen = points[0]
    for k, (s0, lead) in enumerate(zip(starts, leads, strict=True)):
        a = _min_jerk((clock - (s0 - lead)) / shift_s)
        if a <= 0.0:
            break
        u, w = seen - eye, points[k + 1] - eye
        u, w = u / np.linalg.norm(u), w / np.linalg.norm(w)
        v = (1.0 - a) * u + a * w
        seen = eye + v / np.linalg.norm(v)
    d = seen - eye
    return d / np.linalg.norm(d)


def trial(rng: np.random.Generator, rate: float, noise_deg: float, proxy: str, jitter: bool,
          runs_on: bool, t0: float, back: float = 0.0, turn: tuple[float, float] = (60.0, 140.0),
          lost: float = 0.0, smooth_s: float = 0.0) -> list[list[float]]:  # fmt: skip
    """One trial's rows: t, head pose (7), proxy pose (7), away (0/1). ``back`` moves the
    head that far further from the work [m], ``turn`` is the look away's range [deg],
    ``lost`` the share of samples whose head pose the tracker loses (NaN), ``smooth_s``
    the time constant of a first-order low-pass on the head's noise (0: white) [s], its
    standard deviation kept."""
    n = int(8.0 * rate)
    t = np.arange(n) / rate
    if jitter:
        t = np.sort(t + rng.uniform(-0.3, 0.3, n) / rate)
    away_from = np.array([-0.3, -0.7, 0.0]) / math.hypot(0.3, 0.7)  # (the work is at +x+y)
    eye = np.array([-0.3, -0.7, 0.5]) + back * away_from + rng.normal(0.0, 0.03, 3)
    cups = [np.array([rng.uniform(0.35, 0.75), rng.uniform(-0.3, 0.3), 0.05]) for _ in range(3)]
    points = [np.array([0.05, -0.35, 0.25]), *cups]
    durations = [rng.uniform(0.9, 1.6) for _ in cups]
    starts, at = [], 0.4
    for d in durations:
        starts.append(at)
        at += d + rng.uniform(0.3, 0.8)
    leads = [rng.uniform(0.1, 0.4) for _ in cups]  # the eyes go to the cup this early
    shift_s = rng.uniform(0.2, 0.3)
    turn_at, turn_s = rng.uniform(1.0, 4.5), rng.uniform(0.25, 0.5)
    back_at = turn_at + turn_s + rng.uniform(0.4, 2.0)
    yaw = math.radians(rng.uniform(*turn)) * rng.choice([-1.0, 1.0])
    lift = math.radians(rng.uniform(-15.0, 15.0))
    sd = math.radians(noise_deg)
    drift = np.zeros(2)
    # Smoothed: the low-pass's state, started stationary (drawn only then, so that the
    # white conditions' draws are what they were).
    noise = rng.normal(0.0, sd, 2) if smooth_s > 0.0 else np.zeros(2)
    rows, hand_clock, last = [], t[0], t[0]
    last_noise = t[0]
    for ti in t:
        away = turn_at <= ti < back_at + turn_s
        if runs_on or not away:
            hand_clock += ti - last
        last = ti
        pos, goal = points[-1].copy(), points[-1]
        for k, (s0, d) in enumerate(zip(starts, durations, strict=True)):
            if hand_clock < s0:
                pos, goal = points[k].copy(), points[k + 1]
                break
            if hand_clock < s0 + d:
                a = _min_jerk((hand_clock - s0) / d)
                pos = points[k] + a * (points[k + 1] - points[k])
                pos[2] += 0.08 * math.sin(math.pi * a)
                goal = points[k + 1]
                break
        proxy_p = pos + rng.normal(0.0, 0.003, 3)
        if proxy == "goal":
            aim = goal - pos if np.linalg.norm(goal - pos) > 0.05 else np.array([0.3, 0.2, -0.3])
            proxy_q = _look(aim)
        elif proxy == "down":
            proxy_q = _look(np.array([0.01, 0.0, -1.0]), up=(1.0, 0.0, 0.0))
        else:
            proxy_q = _look(np.array([1.0, 0.4, 0.0]))
        proxy_q = proxy_q + rng.normal(0.0, 0.01, 4)
        f = 0.0
        if turn_at <= ti < turn_at + turn_s:
            f = _min_jerk((ti - turn_at) / turn_s)
        elif turn_at + turn_s <= ti < back_at:
            f = 1.0
        elif back_at <= ti < back_at + turn_s:
            f = 1.0 - _min_jerk((ti - back_at) / turn_s)
        v = _gaze(eye, points, starts, leads, shift_s, hand_clock)
        v = _rot(v, UP, yaw * f)
        v = _rot(v, np.cross(v, UP), lift * f)
        drift = 0.98 * drift + rng.normal(0.0, 0.2 * sd, 2)
        if smooth_s > 0.0:
            a = math.exp(-(ti - last_noise) / smooth_s) if ti > last_noise else 1.0
            noise = a * noise + math.sqrt(1.0 - a * a) * rng.normal(0.0, sd, 2)
        else:
            noise = rng.normal(0.0, sd, 2)
        last_noise = ti
        v = _rot(v, UP, drift[0] + noise[0])
        v = _rot(v, np.cross(v, UP), drift[1] + noise[1])
        head_p = eye + rng.normal(0.0, 0.002, 3)
        row = [t0 + ti, *head_p, *_look(v), *proxy_p, *proxy_q, float(away)]
        if lost and rng.random() < lost:
            row[1:8] = [math.nan] * 7  # (the pipeline rejects it: the arm holds, alpha 0)
        rows.append(row)
    return rows


def trace(seed: int, trials: int, rate: float = 90.0, noise_deg: float = 1.0,
          proxy: str = "goal", jitter: bool = False, **more: Any) -> np.ndarray:  # fmt: skip
    """``trials`` trials of :func:`trial` in a row, 3 s apart; ``more`` goes to each."""
    rng = np.random.default_rng(seed)
    rows: list[list[float]] = []
    t0 = 0.0
    for _ in range(trials):
        rows += trial(rng, rate, noise_deg, proxy, jitter, bool(rng.random() < 0.5), t0, **more)
        t0 = rows[-1][0] + 3.0
    return np.array(rows)


CONDITIONS: tuple[tuple[str, dict[str, object]], ...] = (
    ("base: 90 Hz, 1° of head noise, the proxy on its goal", {}),
    *((f"{r:g} Hz", {"rate": r}) for r in (30.0, 60.0, 120.0, 250.0)),
    ("stamps jittered by 0.3 of a step", {"jitter": True}),
    ("the proxy pointing down", {"proxy": "down"}),
    ("the proxy at a fixed heading", {"proxy": "fixed"}),
    *((f"{s:g}° of head noise", {"noise_deg": s}) for s in (0.3, 2.0, 2.5, 3.0, 4.0, 5.0)),
    ("the head 1 m further from the work", {"back": 1.0}),
    ("the head 0.4 m nearer the work", {"back": -0.4}),
    ("looks away of 30-60°", {"turn": (30.0, 60.0)}),
    ("looks away of 45-70°", {"turn": (45.0, 70.0)}),
    ("5 % of head poses lost (NaN)", {"lost": 0.05}),
    *(
        (f"{s:g}° of head noise, smoothed over 0.1 s", {"noise_deg": s, "smooth_s": 0.1})
        for s in (2.0, 3.0, 5.0)
    ),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--only", metavar="TEXT", help="only the conditions whose label has TEXT")
    args = ap.parse_args()
    base = preset("recommended").inference
    print("| traces | noise read [deg] | the lead | AUC | focused below 0.5 "
          "| of them after the recovery | drop, median [s] | looks never caught |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, kw in CONDITIONS:
        if args.only and args.only not in label:
            continue
        m = trace(args.seed, args.trials, **kw)  # type: ignore[arg-type]
        read = head_jitter_deg((1.0, 0.0, 0.0), m[:, 4:8])
        fixed = replace(base, gaze_lead_adapt=False)
        for lead, cfg in (
            ("following the jitter and wander (the preset)", base),
            ("following the jitter alone", replace(base, gaze_lead_wander=False)),
            ("whole", fixed),
            ("beyond 2x the noise", replace(fixed, gaze_lead_noise=2.0)),
            ("none", replace(fixed, gaze_lead_gain=0.0)),
        ):
            est = infer_batch(m[:, 0], m[:, 1:4], m[:, 4:8], m[:, 8:11], m[:, 11:15], cfg)
            taken = (est.status & int(Status.BAD_TIME)) == 0  # as aa infer --label scores
            d = detection(m[taken, 0], est.alpha[taken], m[taken, 15] > 0.5)
            never = sum(1 for x in d.drop_s if math.isinf(x))
            print(f"| {label} | {read:.2f} | {lead} | {d.auc:.3f} | {100 * d.false_alarms:.1f} % "
                  f"| {100 * d.settled_false_alarms:.1f} % | {d.median_drop_s:.3f} "
                  f"| {never} of {d.looks} |")  # fmt: skip


if __name__ == "__main__":
    main()
