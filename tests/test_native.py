"""The compiled modules (``aa native``, mypyc): the same numbers as the Python sources,
bit for bit, and a stale build never runs in place of the sources.

The integration tests build a copy of the package in a temporary folder (a minute or
two: mypyc and gcc) and run it in subprocesses, with the build and with ``AA_NATIVE=0``
(the sources), so they do not depend on whether this checkout is built."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from adaptive_autonomy import native
from tests.conftest import require_or_skip

ROOT = Path(__file__).resolve().parents[1]

# What the subprocesses print: study trials of both presets (every mode, with and without
# a distractor) and the streaming inference of every preset on the synthetic session,
# every float as repr (so equal text is equal bits), and which compiled modules ran.
_PROBE = r"""
import json, sys
from adaptive_autonomy import HeadHandInference, native
from adaptive_autonomy.presets import preset, preset_names
from adaptive_autonomy.study import StudyConfig
from adaptive_autonomy.study.runner import run_trials
from adaptive_autonomy.synthetic import synthetic_session
from adaptive_autonomy.trials.protocol import plan_trials

out = {"rows": {}, "stream": {}}
cfg = StudyConfig()
specs = plan_trials(cfg)[:12]
for name in ("thesis", "recommended"):
    rows = [o.row for o in run_trials(specs, cfg, name, preset(name))]
    out["rows"][name] = json.dumps(rows, sort_keys=True, default=repr)
s = synthetic_session().samples
head = [(*p, *q) for p, q in zip(s.head_pos.tolist(), s.head_wxyz.tolist())]
proxy = [(*p, *q) for p, q in zip(s.proxy_pos.tolist(), s.proxy_wxyz.tolist())]
for name in preset_names():
    inf = HeadHandInference(preset(name).inference)
    est = [inf.update_values(t, h, p) for t, h, p in zip(s.t.tolist(), head, proxy)]
    out["stream"][name] = [repr((e.alpha, e.status.value, *e.floats)) for e in est]
# The pipeline's answers to bad input (a status and a hold, never a TypeError) and its
# records, still Python classes: frozen, with a __dict__, Pose's arrays read-only.
import dataclasses
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.pipeline import Pipeline, RobotState, Sample
nan = float("nan")
good = (Pose((0.0, 0.0, 1.6)), Pose((0.4, -0.5, 1.0), (0.92388, 0.0, 0.0, 0.38268)))
out["bad"] = []
for mode in ("D", "I", "S"):
    pipe = Pipeline.from_preset("recommended", mode)
    for sample, robot in [
        (Sample("soon", *good), None),
        (Sample(0.0, *good, tracking=1, gripper_closed=None), RobotState("t", "x", ("x",))),
        (Sample(0.1, Pose((nan, 0.0, 1.6)), good[1]), RobotState(0.1, good[1], (good[0], 3))),
        (Sample(0.2, *good), RobotState(0.2, Pose((1e9, 0.0, 0.0)), ())),
    ]:
        c = pipe.step(sample, robot)
        out["bad"].append(repr((c.user.status.value, c.speed, c.hold_reason, c.dropped,
                                c.target.position.tolist(), c.target.wxyz.tolist())))
sample = Sample(0.0, *good)
out["records"] = [type(sample).__module__, hasattr(sample, "__dict__"),
                  dataclasses.replace(sample, t=1.0).t, good[0].position.flags.writeable]
try:
    sample.t = 2.0
except dataclasses.FrozenInstanceError:
    out["records"].append("frozen")
# Pickled and deep-copied mid-run, a pipeline of each preset and mode goes on as the one
# it was copied from, and so do the cell, its controller, a rollout and a session (a
# compiled class copies as its source does).
import copy, pickle
import mujoco
import numpy as np
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.sim import Cell
from adaptive_autonomy.trials.rollout import Rollout
from adaptive_autonomy.trials.session import Session
out["copies"] = []
robot = RobotState(0.0, good[1], (good[1],))
moving = [Sample(i / 90, good[0], Pose((0.4 + 0.004 * i, -0.5, 1.0))) for i in range(41)]
for name in ("thesis", "recommended"):
    for mode in ("D", "I", "S"):
        pipe = Pipeline.from_preset(name, mode)
        for sample in moving[:30]:
            pipe.step(sample, robot)
        twins = [pipe, pickle.loads(pickle.dumps(pipe)), copy.deepcopy(pipe)]
        goes_on = {repr([p.step(x, robot).user for x in moving[30:]]) for p in twins}
        out["copies"].append(len(goes_on))
cell = Cell()
for twin in (cell, pickle.loads(pickle.dumps(cell)), copy.deepcopy(cell)):
    twin.controller.step(np.array([0.6, 0.2, 0.3]), np.array([1.0, 0.0, 0.0, 0.0]), 1.0, 0.002)
    for _ in range(5):
        mujoco.mj_step(twin.model, twin.data)
    out["copies"].append(repr(twin.tcp_pose().position.tolist()))
twins = [copy.deepcopy(Rollout(cell, Pipeline("I"))), copy.deepcopy(Session(cell, ScriptedReach()))]
out["copies"].append([type(t).__name__ for t in twins] + [type(twins[0].cell).__name__])
import importlib
for module in native.MODULES:  # (the few a study does not import, imported here)
    importlib.import_module("adaptive_autonomy." + module.replace("/", "."))
out["in_use"] = native.in_use()
print(json.dumps(out))
"""


def _copy_package(dest: Path) -> Path:
    src = dest / "src"
    shutil.copytree(
        ROOT / "src" / "adaptive_autonomy",
        src / "adaptive_autonomy",
        ignore=shutil.ignore_patterns("__pycache__", "*.so", "_native.json"),
    )
    return src


def _run(src: Path, code: str, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {**os.environ, "PYTHONPATH": str(src), "MUJOCO_GL": "egl", **env}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environ,
        cwd=src.parent, timeout=900, check=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A copy of the package with its compiled modules built (skips without mypyc or a C
    compiler, fails in CI)."""
    require_or_skip(
        importlib.util.find_spec("mypyc") is not None and shutil.which("cc") is not None,
        "building the compiled modules needs mypyc (the [test] extra) and a C compiler",
    )
    src = _copy_package(tmp_path_factory.mktemp("native"))
    done = _run(src, "from adaptive_autonomy import native; native.build()")
    assert done.returncode == 0, done.stderr[-3000:]
    return src


def test_the_compiled_modules_give_the_sources_numbers_bit_for_bit(built):
    pytest.importorskip("mujoco")
    compiled = _run(built, _PROBE)
    assert compiled.returncode == 0, compiled.stderr[-3000:]
    sources = _run(built, _PROBE, AA_NATIVE="0")
    assert sources.returncode == 0, sources.stderr[-3000:]
    a, b = json.loads(compiled.stdout), json.loads(sources.stdout)
    assert a["in_use"] == list(native.MODULES)  # every one compiled and run
    assert b["in_use"] == []
    assert a["rows"] == b["rows"]
    assert a["stream"] == b["stream"]
    assert a["bad"] == b["bad"] and len(a["bad"]) == 12
    records = ["adaptive_autonomy.pipeline", True, 1.0, False, "frozen"]
    assert a["records"] == b["records"] == records
    copies = a["copies"]
    assert copies == b["copies"] and len(copies) == 10
    assert copies[:6] == [1] * 6  # each twin stepped as the pipeline copied
    assert copies[7] == copies[8]  # the cell's twins moved alike (MuJoCo's copy of its
    # data differs from the original in the last bits after a step, on the sources too)
    assert copies[9] == ["Rollout", "Session", "Cell"]
    assert "stale" not in compiled.stderr


def test_a_source_changed_after_the_build_sets_the_build_aside(built):
    probe = (
        "import json; from adaptive_autonomy import native; import adaptive_autonomy.inference "
        "as m; print(json.dumps([native.in_use(), m.__file__.endswith('.py')]))"
    )
    fresh = _run(built, probe)
    used, from_source = json.loads(fresh.stdout)
    assert "inference" in used and set(used) <= set(native.MODULES) and not from_source
    path = built / "adaptive_autonomy" / "attention.py"
    text = path.read_text()
    try:
        path.write_text(text + "\n# an edit after the build\n")
        stale = _run(built, probe)
        assert stale.returncode == 0, stale.stderr
        assert json.loads(stale.stdout) == [[], True]
        assert "compiled modules are stale (attention.py changed since the build)" in (stale.stderr)
    finally:
        path.write_text(text)
    again = _run(built, probe)
    assert again.stdout == fresh.stdout and "stale" not in again.stderr


def _fake_package(tmp_path: Path, monkeypatch) -> Path:
    pkg = tmp_path / "adaptive_autonomy"
    for module in native.MODULES:
        (pkg / (module + ".py")).parent.mkdir(parents=True, exist_ok=True)
        (pkg / (module + ".py")).write_text(f"# {module}\n")
    monkeypatch.setattr(native, "_PACKAGE", pkg)
    monkeypatch.setattr(native, "_MANIFEST", pkg / "_native.json")
    return pkg


def _manifest(pkg: Path, **change: object) -> None:
    data = {
        "python": sys.implementation.cache_tag,
        "sources": {m: native._digest(pkg / (m + ".py")) for m in native.MODULES},
    }
    data.update(change)
    (pkg / "_native.json").write_text(json.dumps(data))


def test_the_manifest_says_when_a_build_is_current_or_stale(tmp_path, monkeypatch):
    pkg = _fake_package(tmp_path, monkeypatch)
    assert native._state() == (None, [])  # not built: nothing to set aside
    assert native.status().startswith("not built")
    (tmp_path / f"{native.GROUP}__mypyc.cpython-311-x86_64-linux-gnu.so").write_bytes(b"")
    assert native._state()[1] == ["compiled files lie beside the sources without a manifest"]
    _manifest(pkg)
    assert native._state()[1] == []
    assert native.status().startswith("built")
    (pkg / "trials" / "session.py").write_text("# edited\n")
    assert native._state()[1] == ["trials/session.py changed since the build"]
    assert "trials/session.py changed" in native.status()
    _manifest(pkg, python="cpython-39")
    assert native._state()[1] == [
        f"it was built for cpython-39, this is {sys.implementation.cache_tag}"
    ]
    (pkg / "_native.json").write_text("{not json")
    assert "unreadable" in native._state()[1][0]


def test_set_aside_the_sources_are_imported(tmp_path, monkeypatch):
    pkg = _fake_package(tmp_path, monkeypatch)
    spec = native._Sources().find_spec("adaptive_autonomy.trials.session")
    assert spec is not None and spec.origin == str(pkg / "trials" / "session.py")
    assert native._Sources().find_spec("adaptive_autonomy.stamps") is None
    assert native._Sources().find_spec("numpy") is None


def test_clean_removes_the_build(tmp_path, monkeypatch):
    pkg = _fake_package(tmp_path, monkeypatch)
    _manifest(pkg)
    (pkg / "attention.cpython-311-x86_64-linux-gnu.so").write_bytes(b"")
    (pkg / "sim" / "cell.cpython-311-x86_64-linux-gnu.so").write_bytes(b"")
    (tmp_path / f"{native.GROUP}__mypyc.cpython-311-x86_64-linux-gnu.so").write_bytes(b"")
    assert native.clean() == 4
    assert native._state() == (None, []) and not list(tmp_path.rglob("*.so"))


def test_aa_native_status_says_what_runs(tmp_path, monkeypatch, capsys):
    from adaptive_autonomy.cli import main

    pkg = _fake_package(tmp_path, monkeypatch)
    assert main(["native"]) == 0
    assert capsys.readouterr().out.startswith("not built: the Python sources run")
    _manifest(pkg)
    (pkg / "inference.py").write_text("# edited\n")
    assert main(["native", "status"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("stale (inference.py changed since the build)"), out
    with pytest.raises(SystemExit) as exc:
        main(["native", "rebuild"])
    assert exc.value.code == 2
