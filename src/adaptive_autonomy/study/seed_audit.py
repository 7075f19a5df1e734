"""How far two seeds' verdicts can be trusted: the default study run on many fresh seeds
(neither the reported 2020 and 2021 nor the tuning seeds 7, 11 and 4000-4019), each seed's safety
goals of the recommended preset and the thesis preset's pattern of significant pairs
gathered into one row, and a table of how often each goal is met.

A study of 6 subjects x 20 trials has 14-30 trials in a condition, so a goal held to a
ratio of two conditions' means, or a pattern read from p-values near 0.125, turns with
the draw of subjects, kinds and conditions. ``benchmarks/seed_audit.py`` runs the seeds
and writes ``docs/results/seed-audit/goals.csv``; docs/study.md's table "seed-audit" is
its rendering (``doc_tables``).
"""

from __future__ import annotations

import csv
import json
import statistics
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .doc_tables import Results, pattern_cells
from .goals import LABELS, goals

#: The seeds the audit must not use: the reported ones and those the preset was tuned
#: on (7 and 11, and 4000-4019, on which ``benchmarks/seed_audit.py --param`` weighs
#: changes over many seeds).
RESERVED_SEEDS = frozenset({7, 11, 2020, 2021, *range(4000, 4020)})

#: The audit's seeds (docs/results/seed-audit), which no change may be weighed on.
AUDIT_SEEDS = frozenset(range(3000, 3030))

#: The recommended preset's goals, in the order of summary.json's ``safety_goals``.
GOALS = (
    "path_I_over_D",
    "path_S_over_D",
    "focused_time_I_over_D",
    "focused_time_S_over_D",
    "success_1I",
    "success_1S",
    "alpha_drop_after_turn_s",
    "focused_false_alarms",
    "auc",
)

#: The pattern's pairs, as docs/study.md's table "pattern" lists them.
PAIRS = ("0D-0I", "0I-1D", "1D-1I", "1I-0D", "0D-1D", "0I-1I", "0I-1I alpha")


def audit_row(
    seed: int,
    summary: dict[str, Any],
    paired: Sequence[tuple[float, float]] = (),
    failed: tuple[int, int] = (0, 0),
) -> dict[str, Any]:
    """One seed's row: the recommended preset's goals (value and verdict), how many it
    meets, which of the thesis's pairs the thesis preset reproduces, and, given
    ``paired`` (each focused trial's completion time run in I and in D), focused I over
    D on the same trials (None without) and ``failed``, how many of those runs failed in
    I and in D."""
    sg = summary["variants"]["recommended"]["safety_goals"]
    row: dict[str, Any] = {"seed": seed, "goals_met": int(sg["met"]), "goals_of": int(sg["of"])}
    for key in GOALS:
        g = sg["goals"][key]
        value = g["value"]
        row[key] = None if value is None else float(value)
        row[f"{key}_goal"] = float(g["goal"])
        row[f"{key}_met"] = int(bool(g["met"]))
    cells = pattern_cells(Results.of(summary))
    for pair, (_, same) in zip(PAIRS, cells, strict=True):
        row[f"pattern {pair}"] = int(same == "yes")
    row["pattern_met"] = sum(row[f"pattern {p}"] for p in PAIRS)
    row["paired_focused_I_over_D"] = paired_ratio(paired) if paired else None
    row["paired_trials"] = len(paired)
    row["paired_failed_I"], row["paired_failed_D"] = (int(n) for n in failed)
    return row


def reported_rows(results: Path) -> dict[str, dict[str, Any]]:
    """The reported seeds' rows (``results``/seed-2020 and seed-2021, their summaries), by
    name, for the table's and the figure's columns beside the audit's."""
    return {f"seed {s}": audit_row(s, Results(results / f"seed-{s}").summary) for s in (2020, 2021)}


def paired_ratio(paired: Sequence[tuple[float, float]]) -> float:
    """Focused completion time of I over D on the same trials: the sum of the I runs'
    times over the D runs' ((I, D) a trial)."""
    return sum(i for i, _ in paired) / sum(d for _, d in paired)


Parts = Sequence[tuple[int, list[dict[str, str]], dict[str, np.ndarray]]]
"""(seed, the variant's rows of trials.csv, its samples as ``analysis.read_samples``
gives them), a seed each."""


def pooled_goals(parts: Parts) -> dict[str, Any]:
    """The goals (``goals.goals``) of all the seeds' trials taken as one study. Each
    trial's key gets its seed, so that subject 1's trial 1 of one seed is not
    another's."""
    return goals(*_pooled(parts))


def pooled_goals_by_kind(parts: Parts) -> dict[str, dict[str, Any]]:
    """:func:`pooled_goals` of each operator kind's trials (``operator_kind``), by kind:
    a weakness of one kind shows, as in a study's ``safety_goals_by_kind``."""
    from .analysis import of_kind

    rows, samples = _pooled(parts)
    kinds = sorted({r.get("operator_kind", "") for r in rows} - {""})
    return {k: goals(*of_kind(rows, samples, k)) for k in kinds}


def _pooled(parts: Parts) -> tuple[list[dict[str, str]], dict[str, np.ndarray]]:
    """The seeds' rows and samples as one study's, each subject named with its seed."""
    rows: list[dict[str, str]] = []
    arrays: dict[str, list[np.ndarray]] = {}
    for seed, seed_rows, samples in parts:
        rows += [{**r, "subject": f"{seed}/{r['subject']}"} for r in seed_rows]
        for k, v in samples.items():
            arrays.setdefault(k, []).append(
                np.char.add(f"{seed}/", v.astype(str)) if k == "key" else v
            )
    if not rows:
        raise ValueError("no seeds to pool")
    return rows, {k: np.concatenate(v) for k, v in arrays.items()}


def pooled_record(
    pooled: dict[str, Any],
    seeds: Sequence[int],
    trials: int,
    paired: Sequence[tuple[float, float]] = (),
    by_kind: dict[str, dict[str, Any]] | None = None,
    paired_kinds: Sequence[str] = (),
    paired_subjects: Sequence[str] = (),
) -> dict[str, Any]:
    """The pooled goals with the seeds and the number of trials they pooled, and focused
    I over D on the same trials over all the seeds' ``paired`` runs (what the table's
    pooled column reads); with ``by_kind``, the pooled goals of each operator kind, and
    with ``paired_kinds`` and ``paired_subjects`` (each paired run's operator kind and
    subject, named with its seed, in ``paired``'s order) the same-trials ratio of each
    kind (``paired_by_kind``: its ratio, how many trials and subjects, and the ratio's
    95 % interval over the kind's subjects, :func:`subject_interval`)."""
    out: dict[str, Any] = {
        "seeds": sorted(seeds),
        "trials": trials,
        "safety_goals": pooled,
        "paired_focused_I_over_D": paired_ratio(paired) if paired else None,
        "paired_trials": len(paired),
    }
    if by_kind:
        out["safety_goals_by_kind"] = by_kind
    if paired_kinds:
        if not len(paired_kinds) == len(paired_subjects) == len(paired):
            raise ValueError(
                f"{len(paired_kinds)} kinds and {len(paired_subjects)} subjects for "
                f"{len(paired)} paired runs"
            )
        groups: dict[str, list[tuple[tuple[float, float], str]]] = {}
        for kind, pair, name in zip(paired_kinds, paired, paired_subjects, strict=True):
            groups.setdefault(kind, []).append((pair, name))
        out["paired_by_kind"] = {}
        for k, v in sorted(groups.items()):
            pairs, names = [pair for pair, _ in v], [w for _, w in v]
            out["paired_by_kind"][k] = {
                "focused_I_over_D": paired_ratio(pairs),
                "trials": len(v),
                "subjects": len(set(names)),
                "ci95": list(subject_interval(pairs, names)),
            }
    return out


def subject_interval(
    paired: Sequence[tuple[float, float]],
    subjects: Sequence[str],
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """A percentile bootstrap 95 % interval of :func:`paired_ratio` over the subjects:
    each resample draws the subjects with replacement, each with all its trials. Pairing
    takes out the draw of trials, not of people: a kind's subjects are a few dozen of
    the population's, and their own pace in I against D moves the ratio. (A fixed
    ``seed``: the same runs give the same interval.)"""
    names = sorted(set(subjects))
    index = {n: j for j, n in enumerate(names)}
    sums = np.zeros((len(names), 2))
    for (i, d), who in zip(paired, subjects, strict=True):
        sums[index[who]] += (i, d)
    rng = np.random.default_rng(seed)
    draw = rng.integers(0, len(names), size=(resamples, len(names)))
    drawn = sums[draw].sum(axis=1)
    lo, hi = np.percentile(drawn[:, 0] / drawn[:, 1], [2.5, 97.5])
    return float(lo), float(hi)


def kinds_table(record: dict[str, Any]) -> str:
    """A ``pooled_record``'s goals per operator kind as Markdown (``goals.kinds_markdown``'s
    table: a row per kind); empty without them."""
    from .goals import kinds_markdown

    by_kind = {  # the goals in their own order (JSON keeps them sorted)
        kind: {**sg, "goals": {k: sg["goals"][k] for k in GOALS}}
        for kind, sg in (record.get("safety_goals_by_kind") or {}).items()
    }
    table = kinds_markdown({"variants": {"pooled": {"safety_goals_by_kind": by_kind}}}, "pooled")
    paired = record.get("paired_by_kind")
    if not table or not paired:
        return table
    lines = table.splitlines()
    lines[0] += " (diagnostic) focused completion time, I / D on the same trials |"
    lines[1] += " --- |"
    for i, kind in enumerate(by_kind, start=2):
        p = paired.get(kind)
        cell = "-" if p is None else _figure_paired(p)
        lines[i] += f" {cell} |"
    return "\n".join(lines) + "\n"


def _figure_paired(p: dict[str, Any]) -> str:
    """A kind's same-trials ratio as the kinds table shows it (bold over the 1.05 goal),
    with its interval over the subjects where the record has it."""
    ratio = float(p["focused_I_over_D"])
    value = f"{ratio:.2f}" if ratio <= 1.05 else f"**{ratio:.2f}**"
    if "ci95" not in p:
        return f"{value} ({p['trials']} trials)"
    lo, hi = p["ci95"]
    people = f"{p['subjects']} subject" + ("s" if p["subjects"] != 1 else "")
    return f"{value} ({lo:.2f}-{hi:.2f}; {p['trials']} trials, {people})"


def write_pooled(record: dict[str, Any], path: Path) -> None:
    """A ``pooled_record`` as JSON."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


def read_pooled(path: Path) -> dict[str, Any]:
    """The ``pooled_record`` that ``write_pooled`` wrote."""
    return dict(json.loads(path.read_text()))


#: The columns of paired.csv: one row a focused trial of the audit, run in I and in D.
PAIRED_COLUMNS = (
    "seed", "subject", "trial", "operator_kind", "I_time_s", "D_time_s", "I_success", "D_success",
)  # fmt: skip


def paired_rows(seed: int, runs_i: Sequence[dict[str, Any]], runs_d: Sequence[dict[str, Any]]
                ) -> list[dict[str, Any]]:  # fmt: skip
    """paired.csv's rows of one seed, from its focused trials' trials.csv rows run in I and
    in D (the same trials, in the same order)."""
    out = []
    for i, d in zip(runs_i, runs_d, strict=True):
        if (i["subject"], i["trial"]) != (d["subject"], d["trial"]):
            raise ValueError(f"run of subject {i['subject']} trial {i['trial']} paired with "
                             f"subject {d['subject']} trial {d['trial']}")  # fmt: skip
        out.append({
            "seed": seed, "subject": int(i["subject"]), "trial": int(i["trial"]),
            "operator_kind": i.get("operator_kind", ""),
            "I_time_s": float(i["completion_time_s"]), "D_time_s": float(d["completion_time_s"]),
            "I_success": int(i["success"]), "D_success": int(d["success"]),
        })  # fmt: skip
    return out


def write_paired(rows: Iterable[dict[str, Any]], path: Path) -> None:
    """paired.csv: every paired run, so that any split of them can be made again."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=PAIRED_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r[k]) for k in PAIRED_COLUMNS})


def read_paired(path: Path) -> list[dict[str, Any]]:
    """The rows :func:`write_paired` wrote, their numbers as numbers."""
    with path.open(newline="") as fh:
        return [{k: _paired_value(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]


def _paired_value(key: str, text: str) -> Any:
    if key == "operator_kind":
        return text
    return float(text) if key.endswith("_s") else int(text)


def paired_parts(
    rows: Sequence[dict[str, Any]],
) -> tuple[list[tuple[float, float]], list[str], list[str]]:
    """paired.csv's rows as :func:`pooled_record`'s ``paired``, ``paired_kinds`` and
    ``paired_subjects``."""
    return (
        [(float(r["I_time_s"]), float(r["D_time_s"])) for r in rows],
        [str(r["operator_kind"]) for r in rows],
        [f"{r['seed']}/{r['subject']}" for r in rows],
    )


def columns() -> list[str]:
    """The CSV's columns, in order."""
    cols = ["seed", "goals_met", "goals_of"]
    for key in GOALS:
        cols += [key, f"{key}_goal", f"{key}_met"]
    return (
        cols
        + [f"pattern {p}" for p in PAIRS]
        + ["pattern_met", "paired_focused_I_over_D", "paired_trials"]
        + ["paired_failed_I", "paired_failed_D"]
    )


def write_rows(rows: Iterable[dict[str, Any]], path: Path) -> None:
    """Write the rows to ``path`` as CSV, sorted by seed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns(), lineterminator="\n")
        w.writeheader()
        for r in sorted(rows, key=lambda r: int(r["seed"])):
            w.writerow({k: _cell(r[k]) for k in columns()})


def _cell(x: Any) -> str:
    """A value as the CSV keeps it: a float to the last bit, None as nothing."""
    return "" if x is None else repr(x) if isinstance(x, float) else str(x)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows ``write_rows`` wrote: numbers as numbers, an empty value as None."""
    with path.open(newline="") as fh:
        raw = list(csv.DictReader(fh))
    out = []
    for r in raw:
        row: dict[str, Any] = {}
        for k, v in r.items():
            if v == "":
                row[k] = None
            elif (
                k in ("seed", "goals_of", "paired_trials", "paired_failed_I", "paired_failed_D")
                or k.endswith("_met")
                or (k.startswith("pattern"))
            ):
                row[k] = int(v)
            else:
                row[k] = float(v)
        out.append(row)
    return out


def _spread(xs: Sequence[float], digits: int) -> str:
    xs = sorted(xs)
    return f"{statistics.median(xs):.{digits}f} ({xs[0]:.{digits}f}-{xs[-1]:.{digits}f})"


def _digits(key: str) -> int:
    return 1 if key == "focused_false_alarms" else 3


def _show(key: str, x: float) -> float:
    return 100 * x if key == "focused_false_alarms" else x


def _figure(key: str, value: Any, met: bool) -> str:
    unit = " %" if key == "focused_false_alarms" else ""
    text = "never" if value is None else f"{_show(key, float(value)):.{_digits(key)}f}{unit}"
    return text if met else f"**{text}**"


def audit_table(
    rows: Sequence[dict[str, Any]],
    reported: dict[str, dict[str, Any]],
    pooled: dict[str, Any] | None = None,
) -> str:
    """Markdown: per goal, on how many of the audit's seeds it is met, the figure's median
    and range there, the figure of all their trials pooled (``pooled``: a
    ``pooled_record``) and the reported seeds' figures (``reported``: a row of
    each, by the seed's name), then the thesis's pattern per pair and the counts."""
    n = len(rows)
    if n == 0:
        raise ValueError("no seeds to tabulate")
    seeds = sorted(int(r["seed"]) for r in rows)
    if pooled is not None and pooled["seeds"] != seeds:
        raise ValueError("the pooled goals are of other seeds than the rows")
    names = list(reported)
    pool_head = [f"all {pooled['trials']} trials pooled"] if pooled is not None else []
    lines = [
        f"| goal | met on (of {n} seeds) | median (range) over those seeds | "
        + " | ".join(pool_head + names)
        + " |",
        "| --- | --- | --- |" + " --- |" * (len(names) + len(pool_head)),
    ]
    for key in GOALS:
        met = sum(int(r[f"{key}_met"]) for r in rows)
        values = [_show(key, float(r[key])) for r in rows if r[key] is not None]
        unit = " %" if key == "focused_false_alarms" else ""
        spread = _spread(values, _digits(key)) + unit if values else "-"
        never = n - len(values)
        if never:
            spread += f"; never on {never}"
        cells = [_figure(key, reported[name][key], reported[name][f"{key}_met"]) for name in names]
        if pooled is not None:
            g = pooled["safety_goals"]["goals"][key]
            cells.insert(0, _figure(key, g["value"], g["met"]))
        lines.append(f"| {LABELS.get(key, key)} | {met} | {spread} | " + " | ".join(cells) + " |")
    ratios = [float(r["paired_focused_I_over_D"]) for r in rows if r["paired_focused_I_over_D"]]
    if ratios:
        pairs_n = sum(int(r["paired_trials"]) for r in rows)
        at_most = sum(x <= 1.05 for x in ratios)
        pool_cell = []
        if pooled is not None:
            v = pooled.get("paired_focused_I_over_D")
            pool_cell = ["-" if v is None else f"{v:.3f}"]
        lines.append(
            f"| (diagnostic) focused completion time, I / D on the same trials ({pairs_n} "
            f"trials run in both; ≤ 1.05 on) | {at_most} | {_spread(ratios, 3)} | "
            + " | ".join(pool_cell + ["-"] * len(names))
            + " |"
        )
        f_i = sum(int(r["paired_failed_I"]) for r in rows)
        f_d = sum(int(r["paired_failed_D"]) for r in rows)
        both = f"{f_i} / {f_d}"
        cells = [both] if pooled is not None else []
        lines.append(
            "| (diagnostic) of those trials, failed (timed out) in I / in D | | "
            + ("" if pooled is not None else both)
            + " | "
            + " | ".join(cells + ["-"] * len(names))
            + " |"
        )
    counts = [int(r["goals_met"]) for r in rows]
    of = int(rows[0]["goals_of"])
    pool_met = [str(pooled["safety_goals"]["met"])] if pooled is not None else []
    pool_gap = [""] if pooled is not None else []
    lines.append(
        f"| goals met (of {of}) | | {statistics.median(counts):g} ({min(counts)}-{max(counts)}) | "
        + " | ".join(pool_met + [str(reported[name]["goals_met"]) for name in names])
        + " |"
    )
    for pair in PAIRS:
        same = sum(int(r[f"pattern {pair}"]) for r in rows)
        what = "average alpha" if pair.endswith("alpha") else "completion time"
        cells = ["yes" if reported[name][f"pattern {pair}"] else "**no**" for name in names]
        label = pair.removesuffix(" alpha")
        lines.append(
            f"| the thesis's pair {label} ({what}) reproduced | {same} | | "
            + " | ".join(pool_gap + cells)
            + " |"
        )
    pm = [int(r["pattern_met"]) for r in rows]
    lines.append(
        f"| the thesis's pairs reproduced (of {len(PAIRS)}) | {sum(p == len(PAIRS) for p in pm)} | "
        f"{statistics.median(pm):g} ({min(pm)}-{max(pm)}) | "
        + " | ".join(pool_gap + [str(reported[name]["pattern_met"]) for name in names])
        + " |"
    )
    span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else (
        ", ".join(map(str, seeds))
    )  # fmt: skip
    lines.append("")
    lines.append(f"Seeds {span}.")
    return "\n".join(lines)


def audit_figure(
    rows: Sequence[dict[str, Any]], reported: dict[str, dict[str, Any]], path: Path
) -> Path:
    """A PNG of the audit: per goal, each seed's figure (filled where met, hollow where
    not; a goal held to a fixed value has it drawn as a line), the reported seeds beside
    them, and the focused I / D on the same trials where the rows carry it (held to the
    same 1.05)."""
    from .report import _plt

    plt = _plt()
    keys = [*GOALS]
    if any(r.get("paired_focused_I_over_D") is not None for r in rows):
        keys.append("paired_focused_I_over_D")
    cols = 5
    fig, axes = plt.subplots(
        (len(keys) + cols - 1) // cols, cols, figsize=(3.0 * cols, 5.6), squeeze=False
    )
    rng = np.random.default_rng(0)  # the points' spread across, for legibility only
    for ax, key in zip(axes.flat, keys, strict=False):
        paired = key == "paired_focused_I_over_D"
        pts = [
            (_show(key, float(r[key])), float(r[key]) <= 1.05 if paired else bool(r[f"{key}_met"]))
            for r in rows
            if r[key] is not None
        ]
        x = rng.uniform(-0.25, 0.25, len(pts))
        for want, face in ((True, "tab:blue"), (False, "none")):
            sel = [i for i, (_, m) in enumerate(pts) if m == want]
            ax.scatter(x[sel], [pts[i][0] for i in sel], s=18, facecolors=face,
                       edgecolors="tab:blue", label="met" if want else "not met")  # fmt: skip
        for j, (name, r) in enumerate(reported.items()):
            v = r.get(key)
            if v is not None:
                ax.scatter([0.6 + 0.2 * j], [_show(key, float(v))], marker="D", s=30,
                           color=("tab:orange", "tab:red")[j % 2], label=name)  # fmt: skip
        fixed = {"focused_time_I_over_D": 1.05, "focused_time_S_over_D": 1.0,
                 "alpha_drop_after_turn_s": 0.15, "focused_false_alarms": 2.0, "auc": 0.98,
                 "paired_focused_I_over_D": 1.05}.get(key)  # fmt: skip
        if fixed is not None:
            ax.axhline(fixed, color="grey", lw=1, ls="--")
        met = sum(1 for _, m in pts if m)
        label = ("focused time, I / D, same trials" if paired else LABELS.get(key, key)).replace(
            "gripper path while distracted", "path while distracted"
        )
        label += " [%]" if key == "focused_false_alarms" else ""
        ax.set_title(f"{label}\n{met} of {len(rows)} seeds", fontsize=8)
        ax.set_xticks([])
        ax.set_xlim(-0.5, 1.1)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=6, loc="best")
    fig.suptitle("The recommended preset's goals on each seed of the audit", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
