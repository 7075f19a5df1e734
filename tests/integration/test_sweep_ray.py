"""aa sweep on a real local Ray cluster (2 workers) gives the same Parquet rows as local
worker processes, also when a Ray worker is killed in the middle; aa experiment --ray
gives the same trials.csv as local processes.

Ray's servers listen on every interface of the machine, so each cluster here runs in a
network namespace of its own (``unshare -rn``) whose only interface is loopback: nothing
it serves is reachable from outside, and it reaches nothing outside.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pyarrow")

import pyarrow.parquet as pq

from adaptive_autonomy.study.executors import LocalExecutor
from adaptive_autonomy.study.sweep import parse_spec, run_sweep

from ..conftest import require_or_skip

#: 2 presets x 2 latencies x 4 seeds, one trial each: 16 trials.
SPEC = """
[base.study]
subjects = 1
trials = 1
modes = ["D", "I"]
distractor_probability = 1.0
[grid]
preset = ["thesis", "recommended"]
latency = [0.05, 0.3]
seed = [21, 22, 23, 24]
[sweep]
floors = false
chunk = 1
bootstrap = 200
"""

#: Runs in the namespace: the sweep on Ray; with "kill", one busy worker is killed
#: (SIGKILL) as soon as the first trial is back, and Ray runs its task again.
DRIVER = textwrap.dedent(
    """
    import os, signal, sys
    import psutil
    from adaptive_autonomy.study.executors import RayExecutor
    from adaptive_autonomy.study.sweep import load_spec, run_sweep

    spec, out, kill = sys.argv[1], sys.argv[2], sys.argv[3] == "kill"
    ex = RayExecutor("local", chunk=1, cpus=2)
    killed = []

    def progress(done, total):
        if kill and done >= 1 and not killed:
            for p in psutil.process_iter(["cmdline"]):
                if "ray::_run_chunk" in " ".join(p.info["cmdline"] or []):
                    os.kill(p.pid, signal.SIGKILL)
                    killed.append(p.pid)
                    break

    try:
        result = run_sweep(load_spec(spec), out, ex, progress)
    finally:
        ex.close()
    print("killed", len(killed), "ran", result.ran)
    """
)


def _in_namespace(args: list[str], timeout: float = 600) -> subprocess.CompletedProcess:
    require_or_skip(shutil.which("unshare") is not None, "unshare (util-linux) is missing")
    require_or_skip(shutil.which("ip") is not None, "ip (iproute2) is missing")
    try:
        import ray  # noqa: F401
    except ModuleNotFoundError:
        require_or_skip(False, "ray is not installed (extra [ray])")
    probe = subprocess.run(["unshare", "-rn", "true"], capture_output=True, check=False)
    require_or_skip(probe.returncode == 0, f"cannot make a network namespace: {probe.stderr!r}")
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    cmd = ["unshare", "-rn", "sh", "-c", 'ip link set lo up && exec "$@"', "sh", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, check=False)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-6000:]
    return out


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "sweep.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    out = tmp_path_factory.mktemp("local")
    run_sweep(parse_spec(SPEC), out, LocalExecutor(2, chunk=1))
    rows = pq.read_table(out / "trials.parquet").to_pylist()
    assert len(rows) == 16
    return rows


def test_ray_gives_the_same_rows_as_local_processes(
    spec_file: Path, local_rows: list[dict], tmp_path: Path
) -> None:
    aa = str(Path(sys.executable).with_name("aa"))
    out = _in_namespace([aa, "sweep", str(spec_file), "--out", str(tmp_path), "--ray", "local",
                         "--jobs", "2"])  # fmt: skip
    assert "running on Ray at local (2 CPUs)" in out.stdout
    assert "ran 16 trials" in out.stdout
    assert pq.read_table(tmp_path / "trials.parquet").to_pylist() == local_rows


def test_a_killed_ray_worker_still_completes_the_sweep_with_the_same_rows(
    spec_file: Path, local_rows: list[dict], tmp_path: Path
) -> None:
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    out = _in_namespace(
        [sys.executable, str(driver), str(spec_file), str(tmp_path / "out"), "kill"]
    )
    assert "killed 1 ran 16" in out.stdout, out.stdout
    assert pq.read_table(tmp_path / "out" / "trials.parquet").to_pylist() == local_rows


def test_aa_experiment_on_ray_writes_the_trials_local_processes_write(tmp_path: Path) -> None:
    from adaptive_autonomy.cli import main

    common = ["experiment", "--subjects", "1", "--trials", "3", "--no-calibration", "--seed", "5"]
    assert main([*common, "--out", str(tmp_path / "local"), "--jobs", "2"]) == 0
    aa = str(Path(sys.executable).with_name("aa"))
    _in_namespace([aa, *common, "--out", str(tmp_path / "ray"), "--ray", "local", "--jobs", "2"])
    local = (tmp_path / "local" / "trials.csv").read_text()
    assert (tmp_path / "ray" / "trials.csv").read_text() == local
    assert len(local.splitlines()) == 1 + 2 * 3  # thesis and recommended, 3 trials each
