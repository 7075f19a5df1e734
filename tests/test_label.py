"""Scoring a labelled recording: ``study.stats.detection`` on hand-made arrays, and
``aa infer --label COLUMN`` on a synthetic session whose ground truth is a column, with
its figures equal to the batch inference scored directly, and clear errors."""

from __future__ import annotations

import io
import math
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from adaptive_autonomy import infer_batch
from adaptive_autonomy.cli import main
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.samples_io import write_samples
from adaptive_autonomy.study.stats import detection, detection_auc
from adaptive_autonomy.synthetic import synthetic_session


def test_detection_times_each_look_away_and_counts_false_alarms() -> None:
    t = np.arange(100) / 10.0  # 10 Hz, 10 s
    away = np.zeros(100, dtype=bool)
    away[20:40] = True  # a look away from 2 s, caught 0.3 s in
    away[70:80] = True  # another from 7 s, never caught
    alpha = np.ones(100)
    alpha[23:40] = 0.1
    alpha[5] = 0.2  # one false alarm in 70 focused samples
    d = detection(t, alpha, away)
    assert (d.samples, d.away, d.looks) == (100, 30, 2)
    assert d.drop_s[0] == pytest.approx(0.3) and math.isinf(d.drop_s[1])
    assert math.isinf(d.median_drop_s) or d.median_drop_s > 0.3  # the miss counts long
    assert d.false_alarms == pytest.approx(1 / 70)
    assert d.auc == detection_auc(alpha, away)
    # A look that starts the recording and one without any looks.
    first = detection(t[:10], np.zeros(10), np.ones(10, dtype=bool))
    assert first.looks == 1 and first.drop_s == (0.0,) and math.isnan(first.false_alarms)
    none = detection(t, alpha, np.zeros(100, dtype=bool))
    assert none.looks == 0 and math.isnan(none.median_drop_s) and math.isnan(none.auc)


def test_the_recovery_after_a_look_away_is_counted_apart() -> None:
    """Low alpha in the first settle_s back from a look away is the recovery: it counts
    in the false alarms, and not in the settled ones; a low sample later does in both."""
    t = np.arange(100) / 10.0
    away = np.zeros(100, dtype=bool)
    away[20:40] = True
    alpha = np.ones(100)
    alpha[20:44] = 0.1  # still low 0.4 s after the look ends at 4.0 s
    alpha[60] = 0.3  # a false alarm well after
    d = detection(t, alpha, away, settle_s=0.5)
    assert d.false_alarms == pytest.approx(5 / 80)
    assert d.settled_false_alarms == pytest.approx(1 / 75)  # 4.0-4.4 s left out
    assert detection(t, alpha, away, settle_s=0.0).settled_false_alarms == d.false_alarms
    # A look back cut short by the next look away: the recovery ends there.
    away[42:50] = True
    short = detection(t, alpha, away, settle_s=1.0)
    assert short.settled_false_alarms == pytest.approx(1 / (100 - 28 - 2 - 10))


def _labelled(tmp_path: Path, cells: list[str] | None = None) -> tuple[Path, object]:
    s = synthetic_session(seed=3)
    plain = tmp_path / "plain.csv"
    write_samples(plain, s.samples)
    lines = plain.read_text().splitlines()
    labels = cells or [str(int(v)) for v in s.distracted]
    body = [f"{a},{b}" for a, b in zip(lines[1:], labels, strict=True)]
    path = tmp_path / "labelled.csv"
    path.write_text("\n".join([lines[0] + ",distracted", *body]) + "\n")
    return path, s


def _aa(*args: str) -> tuple[int, str]:
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(list(args))
    return code, out.getvalue()


def test_aa_infer_scores_a_labelled_recording(tmp_path: Path) -> None:
    path, s = _labelled(tmp_path)
    code, text = _aa("infer", str(path), "-o", str(tmp_path / "est.csv"), "--label",
                     "distracted")  # fmt: skip
    assert code == 0
    from adaptive_autonomy.presets import preset

    x = s.samples
    args = (x.t, x.head_pos, x.head_wxyz, x.proxy_pos, x.proxy_wxyz)
    est = infer_batch(*args, preset("recommended").inference)
    d = detection(s.samples.t, est.alpha, s.distracted)
    line = text.splitlines()[-1]
    assert f"AUC {d.auc:.3f}" in line
    assert f"{100 * d.false_alarms:.1f} % ({100 * d.settled_false_alarms:.1f} % outside" in line
    assert f"looks away: {d.looks};" in line and d.looks >= 1
    # The thesis's alpha scores worse on the same recording (it hardly falls).
    code, thesis = _aa("infer", str(path), "-o", str(tmp_path / "t.csv"), "--label",
                       "distracted", "--preset", "thesis")  # fmt: skip
    t_est = infer_batch(*args, InferenceConfig())
    assert f"AUC {detection(s.samples.t, t_est.alpha, s.distracted).auc:.3f}" in thesis


def test_a_recording_that_is_all_away_has_no_false_alarm_share(tmp_path: Path) -> None:
    """With no focused sample there is no share of them, nor an AUC, to give: a dash,
    not "nan"."""
    path, _ = _labelled(tmp_path, ["1"] * len(synthetic_session(seed=3).distracted))
    code, text = _aa("infer", str(path), "-o", str(tmp_path / "est.csv"), "--label",
                     "distracted")  # fmt: skip
    assert code == 0
    line = text.splitlines()[-1]
    assert "nan" not in line
    assert "AUC -; focused samples with alpha < 0.5: - (- outside" in line


def test_a_bad_label_is_a_clear_error_before_any_output(tmp_path: Path, capsys) -> None:
    path, s = _labelled(tmp_path)
    out = tmp_path / "est.csv"
    assert main(["infer", str(path), "-o", str(out), "--label", "nope"]) == 3
    assert "no column 'nope'" in capsys.readouterr().err and not out.exists()
    cells = [str(int(v)) for v in s.distracted]
    cells[4] = "maybe"
    (tmp_path / "b").mkdir()
    bad, _ = _labelled(tmp_path / "b", cells)
    assert main(["infer", str(bad), "-o", str(out), "--label", "distracted"]) == 3
    err = capsys.readouterr().err
    assert "line 6" in err and "'maybe' is not 0 or 1" in err and not out.exists()
    bag = tmp_path / "x.mcap"
    bag.write_bytes(b"")
    assert main(["infer", str(bag), "-o", str(out), "--label", "distracted"]) == 2
    assert "--label needs a CSV or Parquet input" in capsys.readouterr().err


def test_labels_written_as_floats_read_as_0_and_1(tmp_path: Path, capsys) -> None:
    """A label column that a tool wrote as floats (0.000000, 1.0, 1e0) is the same label;
    a number that is neither 0 nor 1 is an error."""
    path, s = _labelled(tmp_path)
    _, want = _aa("infer", str(path), "-o", str(tmp_path / "a.csv"), "--label", "distracted")
    cells = [("1e0" if i % 2 else "1.000000") if v else "0.000000"
             for i, v in enumerate(s.distracted)]  # fmt: skip
    (tmp_path / "f").mkdir()
    floats, _ = _labelled(tmp_path / "f", cells)
    code, got = _aa("infer", str(floats), "-o", str(tmp_path / "b.csv"), "--label", "distracted")
    assert code == 0 and got.splitlines()[-1] == want.splitlines()[-1]
    for cell in ("0.5", "2", "nan"):
        cells[7] = cell
        (tmp_path / cell).mkdir()
        bad, _ = _labelled(tmp_path / cell, cells)
        args = ["infer", str(bad), "-o", str(tmp_path / "c.csv"), "--label", "distracted"]
        assert main(args) == 3
        err = capsys.readouterr().err
        assert f"line 9, column 'distracted': label '{cell}' is not 0 or 1" in err


def test_a_parquet_recording_is_scored_the_same(tmp_path: Path) -> None:
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    path, s = _labelled(tmp_path)
    pq_path = tmp_path / "labelled.parquet"
    write_samples(pq_path, s.samples)
    table = pq.read_table(pq_path)
    table = table.append_column("distracted", pa.array(s.distracted.tolist()))
    pq.write_table(table, pq_path)
    _, from_csv = _aa("infer", str(path), "-o", str(tmp_path / "a.csv"), "--label", "distracted")
    _, from_pq = _aa("infer", str(pq_path), "-o", str(tmp_path / "b.csv"), "--label",
                     "distracted")  # fmt: skip
    assert from_csv.splitlines()[-1] == from_pq.splitlines()[-1]


def test_samples_dropped_for_a_repeated_stamp_are_not_scored(tmp_path: Path, capsys) -> None:
    """Stamps rounded coarser than the rate repeat: the pipeline drops each repeat and
    keeps its last command, so a repeat is no alarm. The recording scores as the same
    recording without its repeated rows (before, each counted with alpha 0, as a false
    alarm)."""
    path, _ = _labelled(tmp_path)
    lines = path.read_text().splitlines()
    # Every fifth row takes the stamp of the one before it.
    rows = [line.split(",") for line in lines[1:]]
    for i in range(5, len(rows), 5):
        rows[i][0] = rows[i - 1][0]
    coarse = tmp_path / "coarse.csv"
    coarse.write_text("\n".join([lines[0], *(",".join(r) for r in rows)]) + "\n")
    kept = [r for i, r in enumerate(rows) if i == 0 or i % 5 != 0]
    without = tmp_path / "without.csv"
    without.write_text("\n".join([lines[0], *(",".join(r) for r in kept)]) + "\n")
    n = len(rows) - len(kept)
    code, text = _aa("infer", str(coarse), "-o", str(tmp_path / "c.csv"), "--label",
                     "distracted")  # fmt: skip
    assert code == 0
    err = capsys.readouterr().err
    assert f"{n} of {len(rows)} samples repeat the stamp of the one before" in err
    line = text.splitlines()[-1]
    assert line.endswith(f"; {n} samples dropped for their stamps are not scored")
    code, plain = _aa("infer", str(without), "-o", str(tmp_path / "w.csv"), "--label",
                      "distracted")  # fmt: skip
    assert code == 0
    figures = line.split(f"; {n} samples dropped")[0].split("samples away, ")[1]
    assert figures == plain.splitlines()[-1].split("samples away, ")[1]
