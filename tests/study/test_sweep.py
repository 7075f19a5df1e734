"""aa sweep on local worker processes: the spec's grid and list, the keys, a resumed sweep
equal to one run straight through (also after a torn last line), the summary's bootstrap
intervals, and clear errors for bad specs. (The Ray executor: tests/integration/
test_sweep_ray.py.)"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pyarrow")

import pyarrow.parquet as pq

from adaptive_autonomy.cli import main
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.study.executors import LocalExecutor
from adaptive_autonomy.study.sweep import (
    axis_label,
    bootstrap_mean,
    bootstrap_ratio,
    parse_spec,
    plan,
    read_rows,
    run_sweep,
    tick_label,
)

#: 2 presets x 2 latencies x 2 seeds, one subject of two trials each: 16 trials.
SMALL = """
[base.study]
subjects = 1
trials = 2
modes = ["D", "I"]
distractor_probability = 0.5
[grid]
preset = ["thesis", "recommended"]
latency = [0.05, 0.3]
seed = [11, 12]
[sweep]
floors = false
chunk = 3
bootstrap = 200
"""


def test_the_grid_makes_every_combination_and_each_trial_a_key() -> None:
    spec = parse_spec(SMALL)
    assert len(spec.points) == 8
    assert spec.swept == ("preset", "latency", "seed")
    assert {(p.preset_name, p.config.latency.mean_s, p.config.seed) for p in spec.points} == {
        (a, b, c) for a in ("thesis", "recommended") for b in (0.05, 0.3) for c in (11, 12)
    }
    for p in spec.points:  # the preset's inference, and no study-level variants
        assert p.behaviour.inference.confidence == ("gaze" if p.preset_name == "recommended"
                                                    else "thesis")  # fmt: skip
        assert not p.config.calibrate and not p.config.recommended
    jobs = plan(spec)
    assert len(jobs) == 16
    assert len({j[0] for j in jobs}) == 16  # one key per trial
    assert [j[0] for j in plan(parse_spec(SMALL))] == [j[0] for j in jobs]  # stable


def test_listed_points_cross_the_grid_and_options_reach_the_inference() -> None:
    spec = parse_spec(
        """
        [base]
        preset = "recommended"
        [[points]]
        "inference.window_s" = 0.2
        [[points]]
        "inference.window_s" = 0.4
        operator = "glance"
        [grid]
        mode = ["D", "I"]
        """
    )
    assert len(spec.points) == 4
    assert [p.behaviour.inference.window_s for p in spec.points] == [0.2, 0.2, 0.4, 0.4]
    assert [p.config.modes for p in spec.points] == [("D",), ("I",)] * 2
    assert spec.points[2].config.operators == ("glance",)
    assert spec.points[0].behaviour.inference.confidence == "gaze"  # the base preset


def test_a_population_range_is_a_parameter_like_any_other() -> None:
    spec = parse_spec(
        """
        [base.study]
        subjects = 2
        trials = 2
        [grid]
        "population.head_noise_rad" = [[0.005, 0.017], 0.03]
        """
    )
    assert [p.config.population["head_noise_rad"] for p in spec.points] == [
        (0.005, 0.017), (0.03, 0.03)
    ]  # fmt: skip
    assert spec.points[0].config.population["reach_s"] == (2.5, 6.0)  # the rest as it was
    keys = [j[0] for j in plan(spec)]
    assert len(set(keys)) == len(keys) == 8  # the range is in each trial's key
    noisy = [j[2].params.head_noise_rad for j in plan(spec) if j[1] == 1]
    assert noisy == [0.03] * 4


def test_a_range_is_labelled_short_on_the_figures() -> None:
    assert tick_label("0.005235987755982988,0.017453292519943295") == "0.00524-0.0175"
    assert tick_label("glance") == "glance"
    assert tick_label("D,I") == "D,I"
    assert tick_label("0.3") == "0.3"


def test_a_swept_parameter_is_labelled_with_the_unit_its_name_gives() -> None:
    assert axis_label("latency") == "latency [s]"  # latency.mean_s
    assert axis_label("latency.sd_s") == "latency.sd_s [s]"
    assert axis_label("study.distractor_azimuth_deg") == "study.distractor_azimuth_deg [deg]"
    assert axis_label("study.sample_rate_hz") == "study.sample_rate_hz [Hz]"
    assert axis_label("population.drift_mps") == "population.drift_mps [m/s]"
    assert axis_label("population.endpoint_sd_m") == "population.endpoint_sd_m [m]"
    assert axis_label("population.head_noise_rad") == "population.head_noise_rad [rad]"
    for bare in ("faults.loss", "preset", "cups", "operator", "point", "inference.rays"):
        assert axis_label(bare) == bare


def test_a_figure_draws_a_line_for_each_value_of_the_other_parameters_but_the_seed() -> None:
    from adaptive_autonomy.study.sweep import _line_key, _split_by

    spec = parse_spec(
        '[grid]\n"study.distractor_azimuth_deg" = [[70, 290], [50, 70]]\n'
        '"inference.gaze_return_deg" = [15.0, 0.0]\nseed = [1, 2]\n'
    )
    rows = [
        {"p_study_distractor_azimuth_deg": az, "p_inference_gaze_return_deg": r, "p_seed": s,
         "mode": m}
        for az in ("70,290", "50,70") for r in (15.0, 0.0) for s in (1, 2) for m in "DI"
    ]  # fmt: skip
    split = _split_by(spec, rows, "study.distractor_azimuth_deg")
    assert split == ["inference.gaze_return_deg"]  # the seeds are replicates: pooled
    keys = {_line_key(split)(r) for r in rows}
    assert keys == {(f"inference.gaze_return_deg={v}", m) for v in ("15.0", "0.0") for m in "DI"}
    assert _split_by(spec, rows, "inference.gaze_return_deg") == ["study.distractor_azimuth_deg"]
    assert _line_key(["study.distractor_azimuth_deg"])(rows[0])[0] == (
        "study.distractor_azimuth_deg=70-290"
    )
    # The preset is a line by its name, as before; a parameter of one value is no line.
    presets = parse_spec("[grid]\npreset = ['thesis', 'recommended']\nlatency = [0.1, 0.2]\n")
    rows = [{"p_preset": p, "p_latency": x, "mode": "I"}
            for p in ("thesis", "recommended") for x in (0.1, 0.2)]  # fmt: skip
    assert _split_by(presets, rows, "latency") == ["preset"]
    assert _line_key(["preset"])(rows[0]) == ("thesis", "I")
    assert _split_by(presets, [r for r in rows if r["p_latency"] == 0.1], "preset") == []


@pytest.mark.parametrize(
    "path", sorted((Path(__file__).resolve().parents[2] / "examples").glob("sweep-*.toml"))
)
def test_the_example_specs_parse(path: Path) -> None:
    spec = parse_spec(path.read_text())
    assert len(spec.points) >= 2 and spec.swept
    assert len({j[0] for j in plan(spec)}) == len(plan(spec))


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[grid]\nlatncy = [0.1]", "unknown sweep parameter 'latncy'"),
        ("[grid]\nlatency = []", "non-empty list"),
        ("[grid]\npreset = ['fast']", "unknown preset 'fast'"),
        ("[grid]\nsubjects = [0]", "subjects must be an int >= 1"),
        ("[grid]\n'inference.window_z' = [0.1]", "unknown inference options ['window_z']"),
        ("[sweeps]\nchunk = 2", "unknown tables ['sweeps']"),
        ("[sweep]\nchunk = 0", "chunk must be a whole number >= 1"),
        ("[sweep]\nbootstraps = 9", "valid keys: floors, chunk, bootstrap, figures"),
        ("[grid\n", "not valid TOML"),
        ("", "the spec sweeps nothing"),
        ("[base]\npreset = 'thesis'\n[grid]\n", "the spec sweeps nothing"),
        ("[grid]\n'population.head_noise' = [0.01]", "unknown [population] parameters"),
        ("[grid]\n'population.reaction_s' = [[0.6, 0.2]]", "finite low <= high"),
        ("[grid]\nseed = [1, 2, 1]", "[grid] seed lists 1 twice"),
        ("[[points]]\nlatency = 0.1\n[[points]]\nlatency = 0.1", "points 0 and 1 are the same"),
    ],
)
def test_a_bad_spec_is_a_clear_error(text: str, words: str) -> None:
    with pytest.raises(ConfigError) as e:
        parse_spec(text)
    assert words in str(e.value)


def test_the_cli_refuses_a_bad_spec_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text("[grid]\nlatency = 0.1\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "[grid] latency must be a non-empty list" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing ran


def test_a_dry_run_counts_the_trials_and_the_floors_and_runs_none(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL.replace("floors = false", "floors = true"))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    floors = sum(1 for j in plan(parse_spec(spec.read_text())) if j[6])
    out = capsys.readouterr().out
    assert out.startswith(f"aa sweep: 8 points, 16 trials and {floors} floors\n") and floors
    assert out.count("  point ") == 8 and not (tmp_path / "out").exists()


def _table(folder: Path) -> list[dict]:
    return pq.read_table(folder / "trials.parquet").to_pylist()


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """The small sweep run straight through on 2 local worker processes."""
    out = tmp_path_factory.mktemp("straight")
    result = run_sweep(parse_spec(SMALL), out, LocalExecutor(2, chunk=3))
    assert (result.trials, result.ran, result.reused) == (16, 16, 0)
    return out, _table(out)


def test_the_table_has_every_trial_with_its_point(straight: tuple[Path, list[dict]]) -> None:
    out, rows = straight
    assert len(rows) == 16
    assert [r["point"] for r in rows] == sorted(r["point"] for r in rows)  # plan order
    for r in rows:
        assert r["p_preset"] == r["variant"]
        assert r["p_latency"] in (0.05, 0.3) and r["p_seed"] in (11, 12)
        assert r["mode"] in ("D", "I") and r["success"] in (0, 1)
        assert math.isfinite(r["completion_time_s"])
    # The thesis preset and the recommended one ran the same trials (same plan, seeds).
    by = {(r["p_latency"], r["p_seed"], r["trial"], r["p_preset"]): r for r in rows}
    for (lat, seed, trial, name), r in by.items():
        other = by[(lat, seed, trial, "thesis" if name == "recommended" else "recommended")]
        assert (r["mode"], r["distractor"], r["seed"]) == (
            other["mode"], other["distractor"], other["seed"]
        )  # fmt: skip
    # Summary and figures.
    summary = (out / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("point,p_preset,p_latency,p_seed,mode,trials,success_rate,")
    assert len(summary) - 1 == len({(r["point"], r["mode"]) for r in rows})
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert "path_ratio_to_D_vs_latency.png" in figures and "success_rate_vs_preset.png" in figures
    assert "false_alarm_share_vs_latency.png" in figures
    assert len(figures) == 3 * 6
    # The false alarms: each focused trial's share of samples below 0.5, none for the
    # distracted ones, and the summary's mean of them per point and mode.
    for r in rows:
        share = r["false_alarm_share"]
        assert (share is None) if r["distractor"] else (0.0 <= share <= 1.0), r
    head = summary[0].split(",")
    for line in summary[1:]:
        cell = dict(zip(head, line.split(","), strict=True))
        mine = [r["false_alarm_share"] for r in rows if r["point"] == int(cell["point"])
                and r["mode"] == cell["mode"] and not r["distractor"]]  # fmt: skip
        if mine:
            assert float(cell["false_alarm_share"]) == pytest.approx(sum(mine) / len(mine))
        else:
            assert cell["false_alarm_share"] == ""


#: Points that each set another parameter (examples/sweep-faults.toml, small).
LISTED = """
[base.study]
subjects = 1
trials = 2
modes = ["D", "I"]
[[points]]
"faults.loss" = 0.3
[[points]]
"faults.duplicate" = 0.3
[[points]]
"inference.window_s" = 0.2
[sweep]
floors = false
bootstrap = 200
"""


def test_points_that_set_different_parameters_keep_every_column(tmp_path: Path) -> None:
    """Each row and summary line has every swept parameter, the point's own value or its
    study's (before, the table took its columns from the first row and lost the others,
    and the figures raised KeyError); the figures are drawn against the points."""
    run_sweep(parse_spec(LISTED), tmp_path, LocalExecutor(1, chunk=2))
    rows = _table(tmp_path)
    cols = ("p_faults_loss", "p_faults_duplicate", "p_inference_window_s")
    # (the recommended preset's window is 0.3 s)
    want = {0: (0.3, 0.0, 0.3), 1: (0.0, 0.3, 0.3), 2: (0.0, 0.0, 0.2)}
    assert {r["point"] for r in rows} == {0, 1, 2}
    for r in rows:
        assert tuple(r[c] for c in cols) == want[r["point"]], r
    head = (tmp_path / "summary.csv").read_text().splitlines()[0].split(",")
    assert all(c in head for c in cols)
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures and all(name.endswith("_vs_point.png") for name in figures), figures


def test_each_floor_runs_once_and_every_trial_of_it_has_it(tmp_path: Path) -> None:
    """Points that differ only in the preset share their floors (the oracle runs the
    trial in D with the tracking stopped): each runs once, and every distracted trial
    gets the value that trial's own floor has."""
    from adaptive_autonomy.study.runner import run_floor

    spec = parse_spec(SMALL.replace("floors = false", "floors = true"))
    jobs = plan(spec)
    keys = {job[0]: job for job in jobs}
    distracted = [j for j in jobs if j[2].distraction is not None]
    assert distracted and all(j[6] != (j[7] is not None) for j in distracted)
    assert not any(j[6] or j[7] for j in jobs if j[2].distraction is None)
    for j in distracted:
        if j[7] is not None:  # the same trial, at the same latency, of the other preset
            src = keys[j[7]]
            assert src[6] and src[4] != j[4] and src[3].latency == j[3].latency
            assert (src[2].seed, src[2].trial) == (j[2].seed, j[2].trial)
    assert sum(j[6] for j in jobs) == len(distracted) // 2
    run_sweep(spec, tmp_path, LocalExecutor(2, chunk=3))
    rows = _table(tmp_path)
    for r, j in zip(rows, jobs, strict=True):
        if j[2].distraction is None:
            assert r["floor_path_m"] is None
        else:
            assert r["floor_path_m"] == run_floor(j[2], j[3])


def test_a_trial_stored_without_its_floor_runs_again_when_it_is_first_to_need_it(
    tmp_path: Path,
) -> None:
    """A trial whose floor another preset's trial ran is stored without it; a later
    sweep in the same folder without that other preset runs it again, floor and all."""
    from adaptive_autonomy.study.runner import run_floor

    both = SMALL.replace("floors = false", "floors = true")
    run_sweep(parse_spec(both), tmp_path, LocalExecutor(2, chunk=3))
    alone = parse_spec(both.replace('"thesis", "recommended"', '"recommended"'))
    jobs = plan(alone)
    result = run_sweep(alone, tmp_path, LocalExecutor(2, chunk=3))
    distracted = sum(1 for j in jobs if j[2].distraction is not None)
    assert distracted and (result.ran, result.reused) == (distracted, len(jobs) - distracted)
    for r, j in zip(_table(tmp_path), jobs, strict=True):
        want = None if j[2].distraction is None else run_floor(j[2], j[3])
        assert r["floor_path_m"] == want


def test_an_interrupted_sweep_resumed_gives_the_same_table(
    tmp_path: Path, straight: tuple[Path, list[dict]]
) -> None:
    spec = parse_spec(SMALL)
    calls = []

    def stop_after_five(done: int, total: int) -> None:
        calls.append(done)
        if done >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, LocalExecutor(1, chunk=3), stop_after_five)
    saved = read_rows(tmp_path)
    assert len(saved) == 5 and not (tmp_path / "trials.parquet").exists()
    with (tmp_path / "rows.jsonl").open("a") as fh:  # a crash mid-write: a torn line
        fh.write('{"key": "abc", "row": {"succ')
    result = run_sweep(spec, tmp_path, LocalExecutor(2, chunk=3))
    assert (result.ran, result.reused) == (11, 5)
    assert _table(tmp_path) == straight[1]
    again = run_sweep(spec, tmp_path, LocalExecutor(2, chunk=3))  # nothing left to run
    assert (again.ran, again.reused) == (0, 16)
    lines = (tmp_path / "rows.jsonl").read_text().splitlines()
    assert sum(1 for line in lines if _parses(line)) == 16


def test_the_environment_that_computed_each_row_is_recorded(
    straight: tuple[Path, list[dict]],
) -> None:
    from adaptive_autonomy.study.sweep import environment, environment_id, read_environments

    out, _ = straight
    env = environment()
    assert {"python", "numpy", "mujoco", "numba", "adaptive-autonomy"} <= set(env)
    assert env["numpy"] == np.__version__
    assert read_environments(out) == {environment_id(env): env}
    entries = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines()]
    assert len(entries) == 16 and {e["env"] for e in entries} == {environment_id(env)}


def test_rows_of_another_environment_are_counted_and_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A sweep resumed after an upgrade (or on a cluster whose workers differ) mixes rows
    whose last bits may differ: the result counts them per environment, and aa sweep
    warns, naming the versions that differ."""
    from adaptive_autonomy.study import sweep
    from adaptive_autonomy.study.sweep import environment, environment_id

    spec = parse_spec(SMALL)
    here = environment()
    old = {**here, "mujoco": "0.0-old"}
    monkeypatch.setattr(sweep, "_environment", lambda: tuple(old.items()))

    def stop_after_five(done: int, total: int) -> None:
        if done >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, LocalExecutor(1, chunk=3), stop_after_five)
    monkeypatch.undo()
    result = run_sweep(spec, tmp_path, LocalExecutor(2, chunk=3))
    assert (result.ran, result.reused) == (11, 5)
    assert result.environments == {environment_id(old): 5, environment_id(here): 11}
    # Rows of a folder written before environments were recorded are "unknown".
    lines = (tmp_path / "rows.jsonl").read_text().splitlines()
    entries = [json.loads(line) for line in lines]
    for e in entries[:2]:
        del e["env"]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(e) + "\n" for e in entries))
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL)
    assert main(["sweep", str(spec_file), "--out", str(tmp_path), "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert "warning: the table's rows come from 3 environments" in err
    assert f"11 rows with mujoco {here['mujoco']}" in err
    assert "3 rows with mujoco 0.0-old" in err
    assert "2 rows written before environments were recorded" in err


def test_one_environment_gives_no_warning(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL.replace("seed = [11, 12]", "seed = [11]"))
    assert main(["sweep", str(spec_file), "--out", str(tmp_path / "o"), "--jobs", "2"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    assert "environment.json" in captured.out and (tmp_path / "o" / "environment.json").exists()


def _parses(line: str) -> bool:
    try:
        json.loads(line)
    except json.JSONDecodeError:
        return False
    return True


def test_the_bootstrap_interval_holds_the_mean_and_is_seeded() -> None:
    x = np.random.default_rng(1).normal(2.0, 1.0, size=40).tolist()
    m, lo, hi = bootstrap_mean(x, 2000, np.random.default_rng(5))
    assert m == pytest.approx(float(np.mean(x)))
    assert lo < m < hi
    assert hi - lo == pytest.approx(2 * 1.96 * np.std(x) / math.sqrt(40), rel=0.2)
    assert bootstrap_mean(x, 2000, np.random.default_rng(5)) == (m, lo, hi)
    assert all(math.isnan(v) for v in bootstrap_mean([], 100, np.random.default_rng(0)))
    r, rlo, rhi = bootstrap_ratio([1.0, 1.2, 0.8], [2.0, 2.2, 1.8], 500, np.random.default_rng(2))
    assert r == pytest.approx(0.5) and rlo < 0.5 < rhi
    assert math.isnan(bootstrap_ratio([1.0], [0.0], 100, np.random.default_rng(0))[0])


def _square(x: int) -> int:
    return x * x


def test_executors_give_results_in_order_whatever_finishes_first() -> None:
    from adaptive_autonomy.study.executors import make_executor, ordered

    jobs = list(range(23))
    for executor in (LocalExecutor(1, chunk=4), LocalExecutor(2, chunk=3)):
        done: list[int] = []
        progress = lambda d, n, seen=done: seen.append(d)  # noqa: E731
        assert ordered(executor, _square, jobs, progress) == [x * x for x in jobs]
        assert done == list(range(24))  # 0 first: the clock of the rate starts
    with pytest.raises(ConfigError, match="chunk must be >= 1"):
        make_executor(2, None, chunk=0)


class _Wrapped(Exception):
    """Stands for Ray's task error: the worker's exception as its ``cause``."""

    def __init__(self, text: str, cause: BaseException | None):
        super().__init__(text)
        self.cause = cause


def test_a_failed_ray_task_is_one_line_and_a_trials_own_error_stays_itself() -> None:
    from adaptive_autonomy.cli import EXIT_ENVIRONMENT, exit_code
    from adaptive_autonomy.errors import ClusterError, TrialError
    from adaptive_autonomy.study.executors import _task_error

    own = TrialError("subject 1, trial 2, operator kind 'x', mode D: ValueError: no")
    assert _task_error(_Wrapped("ray::_run_chunk() ...\nTraceback ...", own)) is own
    system = _Wrapped("System error: No module named 'lab_ops'\ntraceback: Traceback ...", None)
    err = _task_error(_Wrapped("At least one of the input arguments ...", system))
    assert isinstance(err, ClusterError) and "\n" not in str(err)
    assert exit_code(err) == EXIT_ENVIRONMENT
    assert str(err).startswith("a task failed on the Ray cluster: System error: No module named")
    assert "pass it with --import" in str(err)
    plain = _task_error(_Wrapped("ray::_run_chunk()\n  worker died", None))
    assert str(plain) == "a task failed on the Ray cluster: ray::_run_chunk()"


def test_import_gives_the_files_a_cluster_must_ship(tmp_path: Path, monkeypatch) -> None:
    import sys

    from adaptive_autonomy.cli.common import import_modules

    tmp_path = tmp_path.resolve()
    (tmp_path / "file_ops.py").write_text("X = 1\n")
    (tmp_path / "pkg_ops").mkdir()
    (tmp_path / "pkg_ops" / "__init__.py").write_text("Y = 2\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    for name in ("file_ops", "pkg_ops"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    sources = import_modules([str(tmp_path / "file_ops.py"), "pkg_ops", "json"])
    # the file, the package's folder; json is the interpreter's own: not shipped
    assert sources == [str(tmp_path / "file_ops.py"), str(tmp_path / "pkg_ops")]
    for name in ("file_ops", "pkg_ops"):
        sys.modules.pop(name, None)
