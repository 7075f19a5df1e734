"""Benchmark of ``aa sweep``'s executors: the same sweep (the default study's 120 trials
at two presets, no floors: 240 trials) on 2 local worker processes and on a local Ray
cluster with 2 workers, each in a process of its own, in the same run. Prints trials/s,
Ray's start and Ray's overhead per trial over the local processes; writes
docs/performance.md.

Ray's servers listen on every interface, so the Ray run is in a network namespace of its
own (``unshare -rn``, loopback only), as in tests/integration/test_sweep_ray.py.

    .venv/bin/python benchmarks/bench_sweep.py [--rounds 2] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_inference import machine, write_block

SPEC = """
[grid]
preset = ["thesis", "recommended"]
[sweep]
floors = false
bootstrap = 200
"""

#: Runs one sweep and prints its timings as JSON: the executor's start (Ray's cluster)
#: and the sweep itself.
DRIVER = textwrap.dedent(
    """
    import json, sys, time
    from adaptive_autonomy.study.executors import LocalExecutor, RayExecutor
    from adaptive_autonomy.study.sweep import load_spec, run_sweep

    spec, out, kind = sys.argv[1], sys.argv[2], sys.argv[3]
    t0 = time.perf_counter()
    ex = RayExecutor("local", cpus=2) if kind == "ray" else LocalExecutor(2)
    if kind == "ray":
        import ray
        ray.get(ray.remote(lambda: 0).remote())  # the cluster is up and a worker answers
    started = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = run_sweep(load_spec(spec), out, ex)
    sweep = time.perf_counter() - t0
    ex.close()
    print(json.dumps({"start_s": started, "sweep_s": sweep, "trials": result.ran}))
    """
)


def run(kind: str, spec: Path, out: Path) -> dict[str, float]:
    cmd = [sys.executable, "-c", DRIVER, str(spec), str(out), kind]
    if kind == "ray":
        cmd = ["unshare", "-rn", "sh", "-c", 'ip link set lo up && exec "$@"', "sh", *cmd]
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{kind} sweep failed:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}")
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="runs of each, interleaved")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    local: list[dict[str, float]] = []
    ray: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.toml"
        spec.write_text(SPEC)
        for i in range(args.rounds):  # interleaved, so that drift falls on both alike
            local.append(run("local", spec, Path(tmp) / f"local{i}"))
            ray.append(run("ray", spec, Path(tmp) / f"ray{i}"))
    n = int(local[0]["trials"])
    loc = statistics.median(r["sweep_s"] for r in local)
    rs = statistics.median(r["sweep_s"] for r in ray)
    start = statistics.median(r["start_s"] for r in ray)
    rows = [
        (f"local, 2 worker processes: {n} trials", f"{loc:.1f} s = {n / loc:.2f} trials/s", "", ""),
        (f"Ray, local cluster of 2 workers: {n} trials", f"{rs:.1f} s = {n / rs:.2f} trials/s",
         "", ""),
        ("Ray's cluster start (ray.init to the first task's answer)", f"{start:.1f} s", "", ""),
        ("Ray's overhead per trial over the local processes (sweep time)",
         f"{(rs - loc) / n * 1000:+.1f} ms = {(rs / loc - 1) * 100:+.1f} %", "", ""),
    ]  # fmt: skip
    width = max(len(r[0]) for r in rows)
    for name, value, _, _ in rows:
        print(f"{name:<{width}}  {value}")
    if not args.no_write:
        note = (
            f"Measured on {machine()}, by `python benchmarks/bench_sweep.py` (the default "
            f"study at 2 presets without floors, {args.rounds} rounds of each, interleaved; "
            "medians; 4 trials per task)."
        )
        write_block("bench_sweep", note, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
