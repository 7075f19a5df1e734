"""Which look aways alpha catches late, and why: for every distracted trial of a study on
a tuning seed (never a reported one), the time from the head's first turning sample to
alpha < 0.5 (the study's drop, ``study.goals.turn_latencies``), split by the path the
head's ray takes. A turn that first comes nearer the work (the gaze angle, to the hand or
its ray as the preset takes it, falls by more than ``--dip`` degrees before alpha falls)
gives the confidence nothing to read until it has passed the work: no head-based alpha
can fall sooner. Per operator kind.

    .venv/bin/python benchmarks/turn_paths.py --seed 7
    .venv/bin/python benchmarks/turn_paths.py --seed 7 --import examples/operator_apart.py \\
        --config examples/operator-apart-above.toml
    .venv/bin/python benchmarks/turn_paths.py --seed 7 --import examples/operator_apart.py \\
        --config examples/operator-apart-above.toml --param gaze_ray_m=0
    .venv/bin/python benchmarks/turn_paths.py --seed 7 --import examples/operator_apart.py \\
        --config examples/operator-apart-above.toml --trial 2-10

``--trial SUBJECT-TRIAL`` prints that distracted trial's samples from its turn's start
to alpha's fall instead: the time since the turn began, alpha and the gaze angle.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import defaultdict
from dataclasses import replace

from adaptive_autonomy.attention import work_angle
from adaptive_autonomy.cli.common import (
    UsageError,
    add_import_option,
    import_modules,
    parse_params,
    progress_bar,
)
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import closest_scalar, forward_scalar
from adaptive_autonomy.presets import preset
from adaptive_autonomy.quaternion import parse_axis, unit_quaternion
from adaptive_autonomy.study.runner import cell_for, run_trial
from adaptive_autonomy.trials.config import load_config
from adaptive_autonomy.trials.protocol import plan_trials


def angle_of(cfg: InferenceConfig, head, proxy) -> float:  # type: ignore[no-untyped-def]
    """The gaze angle as the inference takes it (inference.py): to the proxy, or to its
    ray's point nearest the head's ray within ``gaze_ray_m``, [deg]."""
    axis = parse_axis(cfg.forward_axis)
    hq, pq = unit_quaternion(*head.wxyz.tolist()), unit_quaternion(*proxy.wxyz.tolist())
    assert hq is not None and pq is not None  # the study's operators send valid poses
    hp, pp = tuple(head.position.tolist()), tuple(proxy.position.tolist())
    vh, vp = forward_scalar(*hq, axis), forward_scalar(*pq, axis)
    u = closest_scalar(hp, vh, pp, vp, cfg.rays, cfg.parallel_tol)[1]
    return math.degrees(work_angle(*hp, vh, *pp, vp, u, cfg.gaze_ray_m))


def turn_of(spec, config, behaviour, cell):  # type: ignore[no-untyped-def]
    """A distracted trial's samples from its turn's start to alpha's first fall below
    0.5: (time since the turn began [s], alpha, gaze angle [deg]) each; None if alpha
    never fell while the operator looked away, or the trial ended before."""
    seen: list[tuple[float, float, float]] = []

    def listen(sample, command, robot) -> None:  # type: ignore[no-untyped-def]
        theta = angle_of(behaviour.inference, sample.head, sample.proxy)
        seen.append((sample.t, command.user.alpha, theta))

    row = run_trial(spec, config, "turns", behaviour, cell=cell, listeners=[listen]).row
    if row.get("distraction_start_s", "") == "":
        return None
    start = float(row["distraction_start_s"])
    after = [(t - start, a, th) for t, a, th in seen if t >= start]
    low = next((i for i, s in enumerate(after) if s[1] < 0.5), None)
    return None if low is None else after[: low + 1]


def turns(config, behaviour):  # type: ignore[no-untyped-def]
    """Per distracted trial that alpha caught: (kind, drop [s], how far the gaze angle
    fell below its value at the turn's start before alpha fell [deg])."""
    specs = [s for s in plan_trials(config) if s.distractor]
    cell = cell_for(config.cups)
    out = []
    progress_bar("distracted trials", 0, len(specs))
    for n, spec in enumerate(specs, start=1):
        samples = turn_of(spec, config, behaviour, cell)
        progress_bar("distracted trials", n, len(specs))
        if samples is None:  # never caught, or over before the look away (as the goals count)
            continue
        angles = [s[2] for s in samples]
        out.append((spec.kind, samples[-1][0], angles[0] - min(angles)))
    return out


def table(rows, dip: float) -> str:  # type: ignore[no-untyped-def]
    """Markdown: per kind, the drop's median over all caught turns, over those that
    first come nearer the work, and over the rest."""

    def med(xs: list[float]) -> str:
        return f"{statistics.median(xs):.3f}" if xs else "-"

    by: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for kind, drop, fell in rows:
        by[kind].append((drop, fell))
        by["all"].append((drop, fell))
    lines = [
        f"| kind | turns caught | drop, median [s] | turns that first come nearer the work "
        f"(> {dip:g}°) | their drop | the others' drop |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind in [*sorted(k for k in by if k != "all"), "all"]:
        xs = by[kind]
        near = [d for d, f in xs if f > dip]
        rest = [d for d, f in xs if f <= dip]
        lines.append(
            f"| {kind} | {len(xs)} | {med([d for d, _ in xs])} | {len(near)} | {med(near)} "
            f"| {med(rest)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7, help="the plan's seed (default 7)")
    ap.add_argument("--config", help="a study TOML (default: the default study)")
    ap.add_argument("--param", action="append", default=[], metavar="OPTION=VALUE",
                    help="an InferenceConfig option over the recommended preset's")  # fmt: skip
    ap.add_argument("--dip", type=float, default=3.0,
                    help="degrees the angle must fall to count as nearer (default 3)")  # fmt: skip
    ap.add_argument("--trial", metavar="SUBJECT-TRIAL",
                    help="print one distracted trial's samples through its turn")  # fmt: skip
    add_import_option(ap)
    args = ap.parse_args(argv)
    if args.seed in (2020, 2021):
        ap.error("2020 and 2021 are the reported seeds: look on others")
    try:
        import_modules(args.imports)
        behaviour = preset("recommended")
        over = parse_params(args.param)
        inference = InferenceConfig(**{**behaviour.inference.to_dict(), **over})
        config = replace(load_config(args.config), seed=args.seed, calibrate=False)
    except (TypeError, ConfigError, UsageError, OSError) as exc:
        ap.error(str(exc))
    behaviour = replace(behaviour, inference=inference)
    extra = f" with {', '.join(args.param)}" if args.param else ""
    print(f"seed {args.seed}, {args.config or 'the default study'}, recommended{extra}")
    if args.trial is None:
        print(table(turns(config, behaviour), args.dip))
        return 0
    spec = next((s for s in plan_trials(config) if f"{s.subject}-{s.trial}" == args.trial), None)
    if spec is None or not spec.distractor:
        ap.error(f"--trial {args.trial}: no distracted trial of that subject and number")
    samples = turn_of(spec, config, behaviour, cell_for(config.cups))
    print(f"subject {spec.subject}, trial {spec.trial} ({spec.kind}, mode {spec.mode.value})")
    if samples is None:
        print("alpha did not fall while the operator looked away")
        return 0
    print("| since the turn began [s] | alpha | gaze angle [deg] |")
    print("| --- | --- | --- |")
    for t, a, th in samples:
        print(f"| {t:.3f} | {a:.3f} | {th:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
