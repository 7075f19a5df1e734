"""`aa analyze`: the statistics of a results folder (trials.csv, samples.csv)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as sps

from ..errors import DataFormatError
from ..textfiles import csv_dicts, read_text
from ..trials.meter import SAMPLE_COLUMNS, SHARED_COLUMNS, TRIAL_COLUMNS
from ..trials.protocol import CONDITIONS
from .goals import goals
from .stats import (
    PAIRS,
    SHARED_PAIRS,
    THESIS_ALPHA,
    as_dicts,
    detection_auc,
    mixed_model,
    pairwise,
    rank_tests,
)

#: The columns a trials.csv must have to be analysed; the rest of the schema
#: (``TRIAL_COLUMNS``) grew over versions, and a file written before a column was added
#: (a lab's recorded subjects, say) is read with that column empty.
REQUIRED_TRIAL_COLUMNS = (
    "variant", "subject", "trial", "condition", "distractor", "mode", "success",
    "completion_time_s",
)  # fmt: skip


def read_trials(path: Path, lacking: list[str] | None = None) -> list[dict[str, str]]:
    """trials.csv as rows of strings; a column of the schema the file lacks (it was
    written before the column was added) reads as empty in every row, and is appended to
    ``lacking`` when given.

    Raises:
        DataFormatError: if the file lacks one of :data:`REQUIRED_TRIAL_COLUMNS`, or a
            numeric cell is not a number.
    """
    header, reader = csv_dicts(read_text(path))
    missing = [c for c in REQUIRED_TRIAL_COLUMNS if c not in header]
    if missing:
        raise DataFormatError(f"{path.name} lacks columns {missing}", line=1)
    absent = [c for c in TRIAL_COLUMNS if c not in header]
    if lacking is not None:
        lacking.extend(absent)
    rows = []
    for line, row in reader:
        for col in _NUMERIC_TRIAL_COLUMNS:
            cell = row.get(col, "")
            if cell != "" and not _is_number(cell):
                raise DataFormatError(
                    f"{path.name}: cannot read {cell!r} as a number", line=line, column=col
                )
        for col in absent:
            row[col] = ""
        rows.append(row)
    return rows


#: The columns of trials.csv that hold numbers (or nothing).
_NUMERIC_TRIAL_COLUMNS = tuple(
    c for c in TRIAL_COLUMNS
    if c not in ("variant", "operator", "operator_kind", "subject", "condition", "mode",
                 "distractor_colour", "colour_answer")
)  # fmt: skip


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def read_samples(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """samples.csv (or samples.parquet) as arrays per variant: alpha, distracted, trial
    keys, t."""
    if path.suffix == ".parquet":
        return _read_samples_parquet(path)
    out: dict[str, dict[str, list[Any]]] = {}
    header, reader = csv_dicts(read_text(path))
    missing = [c for c in SAMPLE_COLUMNS if c not in header]
    if missing:
        raise DataFormatError(f"{path.name} lacks columns {missing}", line=1)
    for line, row in reader:
        v = out.setdefault(row["variant"], {"alpha": [], "distracted": [], "key": [], "t": []})
        try:
            alpha, distracted, t = float(row["alpha"]), int(row["distracted"]), float(row["t"])
        except ValueError:
            bad = next((c for c in ("alpha", "t") if not _is_number(row[c])), "distracted")
            raise DataFormatError(
                f"{path.name}: cannot read {row[bad]!r} as a number", line=line, column=bad
            ) from None
        v["alpha"].append(alpha)
        v["distracted"].append(distracted)
        v["key"].append(f"{row['subject']}-{row['trial']}")
        v["t"].append(t)
    return {k: {kk: np.asarray(vv) for kk, vv in v.items()} for k, v in out.items()}


def _read_samples_parquet(path: Path) -> dict[str, dict[str, np.ndarray]]:
    from ..samples_io import parquet_table

    table = parquet_table(path, SAMPLE_COLUMNS)  # (pyarrow is there if this returned)
    import pyarrow as pa

    try:
        alpha = table.column("alpha").cast(pa.float64()).to_numpy(zero_copy_only=False)
        t = table.column("t").cast(pa.float64()).to_numpy(zero_copy_only=False)
        away = table.column("distracted").cast(pa.int64()).to_numpy(zero_copy_only=False)
    except (pa.ArrowException, ValueError) as e:
        raise DataFormatError(f"{path.name}: cannot read the samples as numbers ({e})") from None
    variant = np.asarray(table.column("variant").to_pylist(), dtype=object)
    subject = np.asarray(table.column("subject").to_pylist(), dtype=object)
    trial = np.asarray(table.column("trial").to_pylist(), dtype=object)
    keys = np.asarray([f"{s}-{k}" for s, k in zip(subject, trial, strict=True)])
    out = {}
    for v in dict.fromkeys(variant.tolist()):
        m = variant == v
        out[str(v)] = {"alpha": alpha[m], "distracted": away[m], "key": keys[m], "t": t[m]}
    return out


def _floats(rows: list[dict[str, str]], col: str, cond: str | None = None) -> np.ndarray:
    vals = [r[col] for r in rows if (cond is None or r["condition"] == cond) and r[col] != ""]
    return np.asarray([float(v) for v in vals], dtype=np.float64)


def _compare_predictors(rows: list[dict[str, str]]) -> dict[str, Any]:
    """Memory-based vs amnesic prediction accuracy on the same S trials: paired
    Wilcoxon signed-rank test (two-sided)."""
    pairs = [
        (float(r["prediction_accuracy_memory"]), float(r["prediction_accuracy_amnesic"]))
        for r in rows
        if r["mode"] == "S"
        and r.get("prediction_accuracy_memory", "") != ""
        and r.get("prediction_accuracy_amnesic", "") != ""
    ]
    out: dict[str, Any] = {"trials": len(pairs)}
    if not pairs:
        return out
    m, a = np.array(pairs).T
    out.update(memory_mean=float(m.mean()), amnesic_mean=float(a.mean()))
    if np.any(m != a):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = sps.wilcoxon(m, a)
        out.update(wilcoxon_p=float(res.pvalue), memory_better=int(np.sum(m > a)))
        out["amnesic_better"] = int(np.sum(a > m))
    return out


def _floats_mode(rows: list[dict[str, str]], col: str, mode: str) -> np.ndarray:
    vals = [r[col] for r in rows if r["mode"] == mode and r.get(col, "") != ""]
    return np.asarray([float(v) for v in vals], dtype=np.float64)


def _by_condition(rows: list[dict[str, str]], col: str) -> dict[str, np.ndarray]:
    return {c: _floats(rows, col, c) for c in CONDITIONS}


def analyze_variant(
    rows: list[dict[str, str]], samples: dict[str, np.ndarray] | None
) -> dict[str, Any]:
    """All the statistics of one variant's trials."""
    counts = {c: sum(1 for r in rows if r["condition"] == c) for c in CONDITIONS}
    out: dict[str, Any] = {
        "trials": len(rows),
        "counts": counts,
        "success_rate": float(np.mean([int(r["success"]) for r in rows])) if rows else math.nan,
        "completion_time": as_dicts(
            pairwise(_by_condition(rows, "completion_time_s"), "completion_time_s")
        ),
        "mean_alpha": as_dicts(pairwise(_by_condition(rows, "mean_alpha"), "mean_alpha")),
    }
    shared = counts["0S"] + counts["1S"] > 0
    if shared:
        out["completion_time_shared"] = as_dicts(
            pairwise(_by_condition(rows, "completion_time_s"), "completion_time_s", SHARED_PAIRS)
        )
        out["shared"] = {
            col: float(np.mean(v)) if (v := _floats_mode(rows, col, "S")).size else math.nan
            for col in SHARED_COLUMNS
        }
        out["shared"]["predictors"] = _compare_predictors(rows)
    out["mixed_model"] = mixed_model(rows, "completion_time_s")
    for q in ("q1_ease", "q2_quality"):
        vals = _by_condition(rows, q)
        if any(v.size for v in vals.values()):
            out[q] = rank_tests(vals, q)
    path_i, path_d = (
        _floats(rows, "distracted_path_m", "1I"),
        _floats(rows, "distracted_path_m", "1D"),
    )
    peak_i = _floats(rows, "distracted_peak_speed_mps", "1I")
    peak_d = _floats(rows, "distracted_peak_speed_mps", "1D")
    safety: dict[str, Any] = {
        "path_1I_mean_m": float(path_i.mean()) if path_i.size else math.nan,
        "path_1D_mean_m": float(path_d.mean()) if path_d.size else math.nan,
        "peak_1I_mean_mps": float(peak_i.mean()) if peak_i.size else math.nan,
        "peak_1D_mean_mps": float(peak_d.mean()) if peak_d.size else math.nan,
    }
    path_s = _floats(rows, "distracted_path_m", "1S")
    if path_s.size:
        safety["path_1S_mean_m"] = float(path_s.mean())
        peak_s = _floats(rows, "distracted_peak_speed_mps", "1S")
        safety["peak_1S_mean_mps"] = float(peak_s.mean()) if peak_s.size else math.nan
    for name, a, b in (
        ("", path_i, path_d),
        ("_1S_1I", path_s, path_i),
        ("_1S_1D", path_s, path_d),
    ):
        if a.size >= 2 and b.size >= 2 and (a.std() > 0 or b.std() > 0):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                t, p = sps.ttest_ind(a, b, equal_var=False)
            safety.update({f"t_welch{name}": float(t), f"p_welch{name}": float(p)})
    out["safety"] = safety
    away_i = [r for r in rows if r["distractor"] == "1" and r["mode"] == "I"]
    drops = [r["bell_to_alpha_drop_s"] for r in away_i]
    got = [float(v) for v in drops if v != ""]
    out["detection_time"] = {
        "trials": len(drops),
        "with_bell": sum(r.get("bell_s", "") != "" for r in away_i),  # (a recording has none)
        "detected": len(got),
        "median_s": float(np.median(got)) if got else math.nan,
    }
    if samples is not None:
        out["auc"] = detection_auc(samples["alpha"], samples["distracted"])
        out["samples"] = int(samples["alpha"].size)
    out["safety_goals"] = goals(rows, samples)
    kinds = sorted({r.get("operator_kind", "") for r in rows} - {""})
    if len(kinds) > 1:
        out["safety_goals_by_kind"] = {k: goals(*of_kind(rows, samples, k)) for k in kinds}
    return out


def of_kind(
    rows: list[dict[str, str]], samples: dict[str, np.ndarray] | None, kind: str
) -> tuple[list[dict[str, str]], dict[str, np.ndarray] | None]:
    """The rows, and the samples, of one operator kind."""
    mine = [r for r in rows if r.get("operator_kind") == kind]
    if samples is None:
        return mine, None
    keys = [f"{r['subject']}-{r['trial']}" for r in mine]
    m = np.isin(samples["key"], keys)
    return mine, {k: v[m] for k, v in samples.items()}


def recommended_options(folder: Path) -> dict[str, Any]:
    """The options the folder's "recommended" variant ran with that differ from the
    recommended preset (its config.toml's [recommended_inference]; none without it)."""
    from ..config import InferenceConfig
    from ..errors import ConfigError
    from ..trials.config import load_config

    if not (folder / "config.toml").exists():
        return {}
    try:
        ran = load_config(folder / "config.toml").recommended_inference.to_dict()
    except ConfigError:  # another version's file: the statistics need only trials.csv
        return {}
    preset = InferenceConfig.preset("recommended").to_dict()
    return {k: v for k, v in ran.items() if v != preset[k]}


def analyze(folder: str | Path, figures: bool = True) -> dict[str, Any]:
    """Statistics (and, with ``figures``, the figures and report.html) of a results folder.

    Writes summary.json. Raises FileNotFoundError without trials.csv.
    """
    folder = Path(folder)
    lacking: list[str] = []
    rows = read_trials(folder / "trials.csv", lacking)
    samples_path = folder / "samples.csv"
    if not samples_path.exists() and (folder / "samples.parquet").exists():
        samples_path = folder / "samples.parquet"
    samples = read_samples(samples_path) if samples_path.exists() else {}
    variants = sorted({r["variant"] for r in rows}, key=lambda v: (v != "thesis", v))
    summary: dict[str, Any] = {
        "pairs": [list(p) for p in PAIRS],
        "threshold": THESIS_ALPHA,
        "variants": {},
    }
    if lacking:  # (a file of an earlier version: the figures of these columns are left out)
        summary["lacking_columns"] = lacking
    calib = folder / "calibration.json"
    if calib.exists():
        summary["calibration"] = json.loads(calib.read_text())
    options = recommended_options(folder)
    if options:
        summary["recommended_options"] = options
    for v in variants:
        summary["variants"][v] = analyze_variant(
            [r for r in rows if r["variant"] == v], samples.get(v)
        )
    summary = _clean(summary)  # NaN -> None: the same object as the JSON file holds
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        from .report import write_report

        write_report(folder, rows, samples, summary)
    return summary


def _clean(x: Any) -> Any:
    """NaN -> None, for JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return _clean(x.item())
    return x
