"""``aa sweep``: the study over a grid or a list of parameter points (presets, inference
options, modes, operator kinds, link latency and faults, cups, seeds), on local worker
processes or a Ray cluster (:mod:`~.executors`); resumable. docs/sweep.md.

Each trial is a pure function of its point's study configuration, its preset and its
place in the plan (:func:`~adaptive_autonomy.trials.protocol.plan_trials`), and is keyed
by a hash of them: the rows are the same whatever runs them, and a trial already in the
results folder is not run again.

The results folder:

- ``rows.jsonl``: every finished trial, appended as its task returns (the resumable
  store; a half-written last line from a crash is ignored);
- ``trials.parquet``: the rows of this spec, one per trial (every trials.csv column, the
  point's parameters as ``p_<name>`` columns, ``point`` and ``key``), in plan order;
- ``summary.csv``: per point and mode, each figure with a bootstrap 95 % interval;
- ``figures/<figure>_vs_<parameter>.png``: each figure against each swept parameter;
- ``spec.toml``: the spec that made it;
- ``environment.json``: the versions that computed the rows (Python, numpy, MuJoCo, ...),
  by a short id that each row of ``rows.jsonl`` names: a trial's last bits depend on
  them, so a table whose rows come from more than one is flagged.
"""

from __future__ import annotations

import copy
import csv
import functools
import hashlib
import itertools
import json
import math
import platform
import sys
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..config import PRESETS, InferenceConfig
from ..errors import ConfigError
from ..modes import Mode
from ..presets import Preset, preset, preset_names
from ..textfiles import read_text
from ..trials.config import StudyConfig, config_from_dict
from ..trials.meter import TRIAL_COLUMNS
from ..trials.protocol import TrialSpec, plan_trials
from .executors import DEFAULT_CHUNK, Executor

#: Changes when what a trial computes changes, so that old rows are not taken as new.
SWEEP_VERSION = 1
#: Short names of parameters; any ``study.<key>``, ``latency.<key>``,
#: ``faults.<key>``, ``inference.<key>`` or ``population.<name>`` (a range [low, high]
#: or a number) may be swept too.
ALIASES = {
    "seed": "study.seed",
    "cups": "study.cups",
    "mode": "study.modes",
    "operator": "study.operators",
    "subjects": "study.subjects",
    "trials": "study.trials",
    "latency": "latency.mean_s",
}
TABLES = ("study", "latency", "faults", "inference", "population")
#: The summary's figures, and what each is over.
FIGURES = {
    "success_rate": "share of trials that succeeded",
    "completion_time_s": "completion time of successful trials without the distractor [s]",
    "distracted_path_m": "gripper path while the operator looks away [m]",
    "path_ratio_to_D": "distracted path over mode D's at the same point",
    "mean_alpha": "mean alpha of the trial",
    "false_alarm_share": "share of a trial's samples with alpha < 0.5, without the distractor",
}


@dataclass(frozen=True)
class SweepOptions:
    """The spec's ``[sweep]`` table.

    Attributes:
        floors: Also run each distracted trial's oracle floor (``floor_path_m``).
        chunk: Trials per task.
        bootstrap: Resamples for each confidence interval.
        figures: Draw the figures.
    """

    floors: bool = True
    chunk: int = DEFAULT_CHUNK
    bootstrap: int = 1000
    figures: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.floors, bool) or not isinstance(self.figures, bool):
            raise ConfigError("[sweep] floors and figures must be true or false")
        for name, low in (("chunk", 1), ("bootstrap", 100)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ConfigError(f"[sweep] {name} must be a whole number >= {low}, got {v!r}")


@dataclass(frozen=True)
class Point:
    """One point of the sweep: its parameters as given, its study, its behaviour."""

    index: int
    params: dict[str, Any]
    config: StudyConfig
    preset_name: str
    behaviour: Preset

    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.params.items()) or "the base study"


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep: its points and options, and the swept parameters' names."""

    points: tuple[Point, ...]
    options: SweepOptions
    swept: tuple[str, ...]
    text: str = field(default="", repr=False)


def _canonical(name: str) -> str:
    full = ALIASES.get(name, name)
    table, _, key = full.partition(".")
    if full == "preset":
        return full
    if table not in TABLES or not key:
        raise ConfigError(
            f"unknown sweep parameter {name!r}; use preset, {', '.join(ALIASES)}, or "
            f"<table>.<key> with a table of {list(TABLES)}"
        )
    return full


def _apply(tables: dict[str, dict[str, Any]], name: str, value: Any) -> None:
    full = _canonical(name)
    if full == "preset":
        return
    table, _, key = full.partition(".")
    if key in ("modes", "operators") and isinstance(value, str):
        value = [value]
    tables.setdefault(table, {})[key] = value


def _point(index: int, params: dict[str, Any], base: dict[str, Any]) -> Point:
    tables = copy.deepcopy(base)
    for name, value in params.items():
        _apply(tables, name, value)
    name = params.get("preset", tables.pop("preset", "recommended"))
    if name not in preset_names():
        raise ConfigError(f"point {index}: unknown preset {name!r}; presets: {list(PRESETS)}")
    study = tables.setdefault("study", {})
    for variant in ("calibrate", "recommended"):  # the sweep's presets are its variants
        study[variant] = False
    inference = {**PRESETS[name], **tables.get("inference", {})}
    tables["inference"] = inference
    try:
        config = config_from_dict(tables)
    except ConfigError as e:
        label = ", ".join(f"{k}={v!r}" for k, v in params.items())
        raise ConfigError(f"point {index} ({label}): {e}") from None
    behaviour = replace(preset(name), inference=InferenceConfig.from_dict(inference))
    return Point(index, dict(params), config, name, behaviour)


def parse_spec(text: str) -> SweepSpec:
    """Parse a sweep spec (TOML): ``[base]`` (the study every point starts from, the
    tables of ``aa experiment --config``, and optionally ``preset``), ``[grid]`` (each
    parameter's values; every combination is a point), ``[[points]]`` (points listed
    one by one; with a grid, each listed point is crossed with the grid) and
    ``[sweep]`` (:class:`SweepOptions`).

    Raises:
        ConfigError: naming the table, parameter or point at fault.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"not valid TOML: {e}") from None
    unknown = sorted(set(data) - {"base", "grid", "points", "sweep"})
    if unknown:
        raise ConfigError(f"unknown tables {unknown}; valid: base, grid, points, sweep")
    base = data.get("base", {})
    if not isinstance(base, dict):
        raise ConfigError("[base] must be a table")
    bad = sorted(set(base) - {*TABLES, "preset"})
    if bad:
        raise ConfigError(f"unknown [base] keys {bad}; valid: preset and the tables {TABLES}")
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        raise ConfigError("[grid] must be a table of parameter = [values]")
    for name, values in grid.items():
        _canonical(name)
        if not isinstance(values, list) or not values:
            raise ConfigError(f"[grid] {name} must be a non-empty list of values, got {values!r}")
        seen: set[str] = set()
        for v in values:  # (a value twice: the same points twice, the same rows for nothing)
            blob = json.dumps(v, sort_keys=True)
            if blob in seen:
                raise ConfigError(f"[grid] {name} lists {v!r} twice")
            seen.add(blob)
    listed = data.get("points", [{}])
    if not isinstance(listed, list) or not all(isinstance(p, dict) for p in listed):
        raise ConfigError("[[points]] must be tables of parameter = value")
    for p in listed:
        for name in p:
            _canonical(name)
    try:
        options = SweepOptions(**data.get("sweep", {}))
    except TypeError as e:
        raise ConfigError(f"[sweep]: {e}; valid keys: floors, chunk, bootstrap, figures") from None
    if not grid and not data.get("points"):  # (an empty file, or the wrong one)
        raise ConfigError(
            "the spec sweeps nothing: give [grid] parameter = [values] or [[points]]"
            " (one study alone: aa experiment --config)"
        )
    names = list(grid)
    combos = [dict(zip(names, vs, strict=True)) for vs in itertools.product(*grid.values())]
    params = [{**p, **c} for p in listed for c in combos]
    first: dict[str, int] = {}
    for k, p in enumerate(params):
        j = first.setdefault(json.dumps(p, sort_keys=True), k)
        if j != k:
            said = ", ".join(f"{n}={v}" for n, v in p.items())
            raise ConfigError(f"points {j} and {k} are the same ({said}): list each point once")
    points = tuple(_point(i, p, base) for i, p in enumerate(params))
    swept = tuple(dict.fromkeys(k for p in params for k in p))
    return SweepSpec(points, options, swept, text)


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep spec file (:func:`parse_spec`)."""
    return parse_spec(read_text(path))


# -- the trials ---------------------------------------------------------------------------


def _settings(config: StudyConfig) -> dict[str, Any]:
    """The study's settings a sweep's rows depend on: not the "recommended" variant's
    inference (a sweep's presets are its points, and it runs no variant of the study),
    so that the keys are those of the sweeps before that table."""
    out = config.to_dict()
    del out["recommended_inference"]
    return out


def trial_key(point: Point, spec: TrialSpec, floors: bool) -> str:
    """The trial's key: a hash of everything its row depends on."""
    what = {
        "version": SWEEP_VERSION,
        "config": _settings(point.config),
        "preset": point.preset_name,
        "inference": point.behaviour.inference.to_dict(),
        "floors": floors,
        "subject": spec.subject,
        "trial": spec.trial,
        "seed": spec.seed,
    }
    blob = json.dumps(what, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


#: The study's settings that a floor does not depend on: the oracle runs the trial in D
#: with the tracking stopped, so neither the inference nor the modes reach it (the trial
#: itself, its mode aside, is in the key), nor does the calibration.
_NOT_IN_FLOORS = (
    "inference", "recommended", "recommended_inference", "modes", "calibrate",
    "calibration_seed", "calibration_subjects", "calibration_trials",
)  # fmt: skip


def floor_key(spec: TrialSpec, config: StudyConfig) -> str:
    """A hash of everything a distracted trial's floor depends on: the trial (its
    subject, seed, distraction and operator) without its mode, and the study's settings
    but the inference's, the modes' and the calibration's. Points of a sweep that differ
    only in those share their floors."""
    settings = {k: v for k, v in config.to_dict().items() if k not in _NOT_IN_FLOORS}
    cls = spec.kind_cls
    what = {
        "version": SWEEP_VERSION,
        "study": settings,
        "trial": repr(replace(spec, mode=Mode.TELEOPERATION)),
        "kind_cls": None if cls is None else f"{cls.__module__}.{cls.__qualname__}",
    }
    blob = json.dumps(what, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


#: (key, point index, trial, study, preset name, behaviour, whether to run its floor,
#: the key of the trial whose floor it shares or None).
Job = tuple[str, int, TrialSpec, StudyConfig, str, Preset, bool, "str | None"]


def plan(spec: SweepSpec) -> list[Job]:
    """Every trial of the sweep, in order: point by point, each point's plan. With
    ``floors``, each floor runs once: with the first trial of its :func:`floor_key`, and
    the later ones take it from that trial's row."""
    jobs: list[Job] = []
    first: dict[str, str] = {}  # floor key -> the key of the trial that runs that floor
    for point in spec.points:
        for t in plan_trials(point.config):
            key = trial_key(point, t, spec.options.floors)
            runs, shares = False, None
            if spec.options.floors and t.distraction is not None:
                fk = floor_key(t, point.config)
                shares = first.get(fk)
                runs = shares is None
                first.setdefault(fk, key)
            jobs.append((key, point.index, t, point.config, point.preset_name, point.behaviour,
                         runs, shares))  # fmt: skip
    return jobs


def pending(jobs: Sequence[Job], have: dict[str, dict[str, Any]]) -> list[Job]:
    """The jobs still to run: not in ``have``, or there without the floor they are to
    run (stored when another trial of an earlier sweep ran it for them)."""
    return [
        j for j in jobs
        if j[0] not in have or (j[6] and have[j[0]].get("floor_path_m") is None)
    ]  # fmt: skip


def _plain(v: Any) -> Any:
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return None if v == "" else v


def run_job(job: Job) -> tuple[str, dict[str, Any], dict[str, str]]:
    """One trial of the sweep (and its floor): its key, its row and the environment that
    computed it (:func:`environment`: a worker of a cluster may not have the head's)."""
    from .runner import run_floor, run_trial

    key, _point_index, t, config, name, behaviour, floor, _shares = job
    row = run_trial(t, config, name, behaviour).row
    if floor:
        row["floor_path_m"] = run_floor(t, config)
    return key, {k: _plain(v) for k, v in row.items()}, environment()


#: The packages whose versions a trial's numbers depend on.
ENVIRONMENT_PACKAGES = ("adaptive-autonomy", "numpy", "scipy", "mujoco", "numba")


@functools.lru_cache(maxsize=1)
def _environment() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    out = [("python", platform.python_version()), ("machine", platform.machine())]
    for name in ENVIRONMENT_PACKAGES:
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, "-"))
    return tuple(out)


def environment() -> dict[str, str]:
    """This process's Python, machine and package versions (``ENVIRONMENT_PACKAGES``):
    what a trial's last bits depend on beyond its spec (docs/sweep.md, "Reproducible on
    any machine")."""
    return dict(_environment())


def environment_id(env: dict[str, str]) -> str:
    """A short, stable name of an environment."""
    return hashlib.sha256(json.dumps(env, sort_keys=True).encode()).hexdigest()[:12]


# -- the store ------------------------------------------------------------------------------


def read_rows(folder: Path) -> dict[str, dict[str, Any]]:
    """The rows already in a results folder, by key (a torn last line is skipped)."""
    return _read_store(folder)[0]


def _read_store(folder: Path) -> tuple[dict[str, dict[str, Any]], dict[str, str | None]]:
    """The rows of ``rows.jsonl`` by key, and the id of the environment of each (None for
    a row written before environments were recorded)."""
    path = folder / "rows.jsonl"
    rows: dict[str, dict[str, Any]] = {}
    envs: dict[str, str | None] = {}
    if not path.exists():
        return rows, envs
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(entry, dict) and isinstance(entry.get("row"), dict):
            key = str(entry.get("key"))
            rows[key] = entry["row"]
            env = entry.get("env")
            envs[key] = env if isinstance(env, str) else None
    return rows, envs


def read_environments(folder: Path) -> dict[str, dict[str, str]]:
    """``environment.json`` of a results folder: each environment by its id ({} if none)."""
    path = folder / "environment.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {str(k): v for k, v in data.items() if isinstance(v, dict)}


class _Store:
    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "rows.jsonl"
        if path.exists() and path.stat().st_size:
            with path.open("rb+") as fh:  # a torn last line: end it, so the next starts clean
                fh.seek(-1, 2)
                if fh.read(1) != b"\n":
                    fh.write(b"\n")
        self._fh = path.open("a")

    def add(self, key: str, row: dict[str, Any], env: str) -> None:
        self._fh.write(json.dumps({"key": key, "row": row, "env": env}) + "\n")
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


@dataclass
class SweepResult:
    """What a sweep did."""

    trials: int
    ran: int
    reused: int
    table: Path | None = None
    summary: list[dict[str, Any]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    #: The environments that computed the table's rows, by id, and how many rows each
    #: ("unknown": rows written before environments were recorded). More than one: the
    #: rows may differ in their last bits from one run straight through.
    environments: dict[str, int] = field(default_factory=dict)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    executor: Executor,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run the trials of ``spec`` not yet in ``out`` on ``executor`` (``progress(done,
    total)`` of those), then write the table, the summary and the figures of all of them.

    A KeyboardInterrupt (or any error) leaves every finished trial in ``out``; run the
    same sweep again to go on.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "spec.toml").write_text(spec.text)
    jobs = plan(spec)
    have, envs = _read_store(folder)
    known = read_environments(folder)
    todo = pending(jobs, have)
    store = _Store(folder)
    done = 0
    try:
        if progress is not None:
            progress(0, len(todo))
        for _, (key, row, env) in executor.imap(run_job, todo):
            eid = environment_id(env)
            if eid not in known:
                known[eid] = env
                _write_json(folder / "environment.json", known)
            store.add(key, row, eid)
            have[key], envs[key] = row, eid
            done += 1
            if progress is not None:
                progress(done, len(todo))
    finally:
        store.close()
    result = SweepResult(len(jobs), len(todo), len(jobs) - len(todo))
    for job in jobs:
        eid = envs.get(job[0]) or "unknown"
        result.environments[eid] = result.environments.get(eid, 0) + 1
    rows = table_rows(spec, jobs, have)
    result.table = write_table(folder / "trials.parquet", rows)
    result.summary = summarize(spec, rows)
    write_summary(folder / "summary.csv", result.summary)
    if spec.options.figures:
        result.figures = draw_figures(spec, rows, folder / "figures")
    return result


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


def point_params(spec: SweepSpec, point: Point) -> dict[str, Any]:
    """Every swept parameter of the spec at this point, as ``p_<name>`` columns: its own
    value where the point sets it, else its study's (a list of points that each set
    another parameter: faults.loss at one, faults.duplicate at the next)."""
    own = point.params
    return {
        f"p_{_column(k)}": _param_value(own[k] if k in own else _base_value(point, k))
        for k in spec.swept
    }


def _base_value(point: Point, name: str) -> Any:
    """The value of a parameter that ``point`` does not set: its study's, its preset's."""
    full = _canonical(name)
    if full == "preset":
        return point.preset_name
    table, _, key = full.partition(".")
    if table == "population":
        from ..operators.population import DEFAULT_RANGES

        value = point.config.population.get(key, DEFAULT_RANGES.get(key))
    else:
        c = point.config
        owner = {"study": c, "latency": c.latency, "faults": c.faults,
                 "inference": point.behaviour.inference}[table]  # fmt: skip
        value = getattr(owner, key, None)
    if isinstance(value, Enum):
        return value.value
    return list(value) if isinstance(value, tuple) else value


def table_rows(spec: SweepSpec, jobs: Sequence[Job], rows: dict[str, dict[str, Any]]) -> list[dict]:
    """The table's rows in plan order: each trial's row with its point's parameters (every
    swept one: :func:`point_params`)."""
    points = {p.index: p for p in spec.points}
    params_of = {i: point_params(spec, p) for i, p in points.items()}
    out = []
    for key, index, *_, shares in jobs:
        params = params_of[index]
        row = rows[key]
        if shares is not None:  # the floor its first trial ran
            row = {**row, "floor_path_m": rows[shares].get("floor_path_m")}
        out.append({"point": index, **params, "key": key, **row})
    return out


def _column(name: str) -> str:
    return name.replace(".", "_")


def _param_value(v: Any) -> Any:
    return ",".join(map(str, v)) if isinstance(v, list) else v


def write_table(path: Path, rows: list[dict[str, Any]]) -> Path:
    """The trials as Parquet (extra ``[io]``), columns in a fixed order with one type
    each (whole numbers as floats where a column holds both)."""
    from ..samples_io import _need_arrow

    pa = _need_arrow(path)
    import pyarrow.parquet as pq

    first = list(dict.fromkeys(c for r in rows for c in r if c not in TRIAL_COLUMNS))
    columns = first + list(TRIAL_COLUMNS)  # (every row's columns: none is left out)
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        if any(isinstance(v, float) for v in values) and all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values
        ):
            values = [None if v is None else float(v) for v in values]
        elif any(isinstance(v, str) for v in values):
            values = [None if v is None else str(v) for v in values]
        arrays[c] = pa.array(values)
    pq.write_table(pa.table(arrays), path)
    return path


# -- the summary ----------------------------------------------------------------------------


def bootstrap_mean(
    values: Sequence[float | None], resamples: int, rng: np.random.Generator
) -> tuple[float, float, float]:
    """The mean and a percentile bootstrap 95 % interval of the finite values (None
    and NaN are skipped; NaN for no values)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(x.mean()), float(lo), float(hi)


def bootstrap_ratio(
    num: Sequence[float], den: Sequence[float], resamples: int, rng: np.random.Generator
) -> tuple[float, float, float]:
    """mean(num) / mean(den) and a bootstrap 95 % interval, each resampled apart."""
    a = np.asarray([v for v in num if v is not None and math.isfinite(v)], dtype=np.float64)
    b = np.asarray([v for v in den if v is not None and math.isfinite(v)], dtype=np.float64)
    if a.size == 0 or b.size == 0 or b.mean() <= 0:
        return math.nan, math.nan, math.nan
    ma = a[rng.integers(0, a.size, size=(resamples, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, size=(resamples, b.size))].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = ma / mb
    r = r[np.isfinite(r)]
    lo, hi = np.percentile(r, [2.5, 97.5]) if r.size else (math.nan, math.nan)
    return float(a.mean() / b.mean()), float(lo), float(hi)


def _figures(group: list[dict], d_paths: list[float], resamples: int,
             rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:  # fmt: skip
    paths = [r["distracted_path_m"] for r in group if r["distractor"] == 1]
    return {
        "success_rate": bootstrap_mean([float(r["success"]) for r in group], resamples, rng),
        "completion_time_s": bootstrap_mean(
            [r["completion_time_s"] for r in group if r["success"] and not r["distractor"]],
            resamples,
            rng,
        ),
        "distracted_path_m": bootstrap_mean(paths, resamples, rng),
        "path_ratio_to_D": bootstrap_ratio(paths, d_paths, resamples, rng),
        "mean_alpha": bootstrap_mean([r["mean_alpha"] for r in group], resamples, rng),
        # (.get: rows stored before the column have none; bootstrap_mean skips None)
        "false_alarm_share": bootstrap_mean(
            [r.get("false_alarm_share") for r in group if not r["distractor"]], resamples, rng
        ),
    }


def _groups(rows: list[dict], by: Callable[[dict], Any]) -> dict[Any, list[dict]]:
    out: dict[Any, list[dict]] = {}
    for r in rows:
        out.setdefault(by(r), []).append(r)
    return out


def summarize(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per point and mode: the trials and each figure of :data:`FIGURES` with its
    bootstrap 95 % interval (``<figure>_lo``, ``<figure>_hi``; seeded, so the same rows
    give the same summary)."""
    out = []
    by_point = _groups(rows, lambda r: r["point"])
    for point in spec.points:
        group = by_point.get(point.index, [])
        d_paths = [r["distracted_path_m"] for r in group if r["mode"] == "D" and r["distractor"]]
        for mode, trials in sorted(_groups(group, lambda r: r["mode"]).items()):
            rng = np.random.default_rng([point.index, ord(mode)])
            entry: dict[str, Any] = {"point": point.index}
            entry.update(point_params(spec, point))
            entry.update(mode=mode, trials=len(trials))
            for name, (m, lo, hi) in _figures(trials, d_paths, spec.options.bootstrap, rng).items():
                entry.update({name: m, f"{name}_lo": lo, f"{name}_hi": hi})
            out.append(entry)
    return out


def write_summary(path: Path, summary: list[dict[str, Any]]) -> None:
    """summary.csv (floats exactly; an empty cell where a figure has no trials)."""
    columns = list(dict.fromkeys(k for s in summary for k in s))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for s in summary:
            w.writerow({k: _cell(v) for k, v in s.items()})


def _cell(v: Any) -> Any:
    return "" if isinstance(v, float) and not math.isfinite(v) else v


def tick_label(value: Any) -> str:
    """A parameter's value as an axis label: a list of numbers (a range, as the table
    holds it: "0.005235987755982988,0.017453292519943295") to three figures each,
    "0.00524-0.0175"; anything else as it is."""
    text = str(value)
    parts = text.split(",")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        return text
    return "-".join(f"{v:.3g}" for v in numbers) if len(parts) > 1 else text


#: A parameter's unit from how its name ends (the project's names carry their units).
_UNITS = (("_s", "s"), ("_m", "m"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"),
          ("_hz", "Hz"))  # fmt: skip


def axis_label(name: str) -> str:
    """A swept parameter's axis label: its name, with its unit where the name gives one
    ("latency [s]", "study.distractor_azimuth_deg [deg]", "faults.loss")."""
    leaf = ALIASES.get(name, name).rsplit(".", 1)[-1]
    unit = next((u for end, u in _UNITS if leaf.endswith(end)), None)
    return f"{name} [{unit}]" if unit else name


def _line_key(split: list[str]) -> Callable[[dict], tuple[str, str]]:
    """A row's line: the values of the swept parameters in ``split`` (the preset by its
    name, any other as ``name=value``) and its mode."""

    def key(r: dict) -> tuple[str, str]:
        parts = [
            str(r["p_preset"]) if n == "preset" else f"{n}={tick_label(r[f'p_{_column(n)}'])}"
            for n in split
        ]
        return (" ".join(parts), str(r["mode"]))

    return key


def _split_by(spec: SweepSpec, rows: list[dict[str, Any]], name: str) -> list[str]:
    """The swept parameters that get lines of their own in a figure against ``name``:
    every other one with more than one value, but the seed (its points are replicates,
    pooled). Against the points, only the preset (each point names the rest)."""
    if name == "point":
        return ["preset"] if "preset" in spec.swept else []
    out = []
    for n in spec.swept:
        column = f"p_{_column(n)}"
        if n not in (name, "seed") and len({str(r[column]) for r in rows}) > 1:
            out.append(n)
    return out


def _axes(spec: SweepSpec) -> list[tuple[str, str, Callable[[dict], Any]]]:
    """What the figures are drawn against: (axis label, file name part, each row's x).
    A grid, or points that all set the same parameters: each swept parameter, the others
    pooled. Points that set different parameters (faults.loss at one, faults.duplicate
    at the next): the points themselves, each by what it sets (but the preset, which is
    a line of its own), since pooling the others at one value of a parameter would mix
    points that differ in another."""
    if len({frozenset(p.params) for p in spec.points}) <= 1:
        return [(n, _column(n), itemgetter(f"p_{_column(n)}")) for n in spec.swept]
    by_preset = "preset" in spec.swept
    names = {
        p.index: ", ".join(f"{k}={v}" for k, v in p.params.items()
                           if not (by_preset and k == "preset")) or "the base study"
        for p in spec.points
    }  # fmt: skip
    return [("point", "point", lambda r: names[r["point"]])]


def draw_figures(spec: SweepSpec, rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Each figure against each swept parameter with more than one value (or against the
    points, :func:`_axes`): one line per mode and per value of each other swept
    parameter (:func:`_split_by`; the seeds pooled), with bootstrap 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, stem, x_of in _axes(spec):
        values = list(dict.fromkeys(x_of(r) for r in rows))
        if len(values) < 2:
            continue
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        xs = sorted(values) if numeric else values
        split = _split_by(spec, rows, name)
        line_of = _line_key(split)
        lines = _groups(rows, line_of)
        # Teleoperation's distracted trials, by the lines' other parameters: each line's
        # path ratio is to D's at the same values.
        d_of: dict[str, list[dict]] = {}
        for r in rows:
            if r["mode"] == "D" and r["distractor"]:
                d_of.setdefault(line_of(r)[0], []).append(r)
        for fig_name, what in FIGURES.items():
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            drawn = False
            for (pre, mode), line_rows in sorted(lines.items()):
                if fig_name == "path_ratio_to_D" and mode == "D":
                    continue
                at = _groups(line_rows, x_of)
                d_at = _groups(d_of.get(pre, []), x_of)
                ys, los, his, pos = [], [], [], []
                for k, x in enumerate(xs):
                    if x not in at:
                        continue
                    rng = np.random.default_rng([k, ord(mode)])
                    d_paths = [r["distracted_path_m"] for r in d_at.get(x, [])]
                    m, lo, hi = _figures(at[x], d_paths, spec.options.bootstrap, rng)[fig_name]
                    if math.isfinite(m):
                        ys.append(m)
                        los.append(m - lo)
                        his.append(hi - m)
                        pos.append(x if numeric else k)
                if ys:
                    label = f"{pre} {mode}".strip()
                    ax.errorbar(pos, ys, yerr=[los, his], marker="o", capsize=3, label=label)
                    drawn = True
            ax.set_xlabel(axis_label(name))
            ax.set_ylabel(fig_name)  # what it is, in words, above: too long for the axis
            ax.set_title(textwrap.fill(what, 64), fontsize=10)
            if not numeric:
                ticks = [tick_label(x) for x in xs]
                long = max(map(len, ticks)) > 12
                ax.set_xticks(range(len(xs)), ticks)
                if long:  # ("faults.duplicate=0.3": tilted, to fit side by side)
                    ax.tick_params(axis="x", labelrotation=20, labelsize=8)
                    for t in ax.get_xticklabels():
                        t.set_horizontalalignment("right")
            if drawn:
                ax.legend(title=" ".join([*split, "mode"]), fontsize=8)
            ax.grid(alpha=0.3)
            fig.tight_layout()
            path = folder / f"{fig_name}_vs_{stem}.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            written.append(path)
    return written
