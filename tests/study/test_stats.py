"""The statistics against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy.study.stats import (
    PAIRS,
    auc_loss_shares,
    best_scales,
    cohens_d,
    detection_auc,
    holm,
    pairwise,
    rank_tests,
    roc_curve,
)


def test_holm_by_hand():
    # Sorted 0.01, 0.03, 0.04 -> 3 * 0.01, max(0.03, 2 * 0.03), max(0.06, 1 * 0.04).
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])


def test_cohens_d_by_hand():
    # Means 2.5 and 4.5, both variances 5/3: pooled sd sqrt(5/3); d = -2 / 1.291 = -1.549.
    assert cohens_d([1, 2, 3, 4], [3, 4, 5, 6]) == pytest.approx(-2 / math.sqrt(5 / 3))


def test_t_tests_by_hand():
    x, y = [1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0]
    res = {(t.a, t.b): t for t in pairwise({"0D": x, "0I": y}, "m")}
    t = res[("0D", "0I")]
    # Student: s_p^2 = (3 * 5/3 + 3 * 20/3) / 6 = 25/6; se = sqrt(25/6 * (1/4 + 1/4)).
    assert t.t_student == pytest.approx((2.5 - 5.0) / math.sqrt(25 / 6 * 0.5))
    # Welch: se = sqrt(5/3 / 4 + 20/3 / 4) = sqrt(25/12): the same t here (equal n).
    assert t.t_welch == pytest.approx((2.5 - 5.0) / math.sqrt(25 / 12))
    assert 0.1 < t.p_student < 0.2 and t.significant_thesis == (t.p_student < 0.125)
    assert [(r.a, r.b) for r in pairwise({}, "m")] == list(PAIRS)
    assert math.isnan(res[("0I", "1D")].p_student)  # a missing group: no test, no crash


def test_the_auc_loss_is_split_between_the_marked_samples_and_the_rest():
    # Two distracted samples: the first (marked) above both focused ones, the second
    # tied with one: losses 1 and 0.25 of 1.25 in all, AUC 1 - 1.25/2 = 0.375.
    alpha, lab = [0.9, 0.5, 0.5, 0.8], [1, 1, 0, 0]
    assert detection_auc(alpha, lab) == 0.375
    share, rest = auc_loss_shares(alpha, lab, [1, 0, 0, 0])
    assert share == 0.8 and rest == 0.75  # without it, only the tie is left
    share, rest = auc_loss_shares([0.1, 0.9], [1, 0], [1, 0])  # no loss; nothing left
    assert share == 0.0 and math.isnan(rest)


def test_the_roc_is_exact_and_its_area_is_the_auc():
    rng = np.random.default_rng(3)
    alpha = np.round(rng.uniform(size=400), 2)  # ties included
    lab = rng.uniform(size=400) < 0.4
    alpha[lab] -= 0.2
    fpr, tpr = roc_curve(alpha, lab)
    assert (fpr[0], tpr[0], fpr[-1], tpr[-1]) == (0.0, 0.0, 1.0, 1.0)
    assert np.all(np.diff(fpr) >= 0) and np.all(np.diff(tpr) >= 0)
    area = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))
    assert area == pytest.approx(detection_auc(alpha, lab), abs=1e-12)
    # Every distinct alpha is a threshold: more points than the 101 of a fixed grid.
    assert fpr.size == np.unique(alpha).size + 2


def test_auc_by_hand():
    assert detection_auc([0.1, 0.2, 0.9, 0.8], [1, 1, 0, 0]) == 1.0  # lower alpha when away
    assert detection_auc([0.9, 0.8, 0.1, 0.2], [1, 1, 0, 0]) == 0.0
    assert detection_auc([0.5, 0.5, 0.5, 0.5], [1, 1, 0, 0]) == 0.5
    # One distracted 0.3 vs focused 0.2, 0.4: beats one of two -> 0.5.
    assert detection_auc([0.3, 0.2, 0.4], [1, 0, 0]) == 0.5
    assert math.isnan(detection_auc([0.3], [1]))


def test_rank_tests_for_likert():
    rows = rank_tests({"0D": [5, 4, 5, 4, 5], "0I": [2, 3, 2, 1, 2]}, "q1")
    r = next(r for r in rows if (r["a"], r["b"]) == ("0D", "0I"))
    assert r["U"] == 25.0 and r["p"] < 0.05  # every D answer above every I answer


def test_best_scales_finds_the_separating_scale():
    rng = np.random.default_rng(0)
    d = np.concatenate([rng.uniform(0.0, 0.02, 500), rng.uniform(0.1, 0.5, 500)])
    s = np.full(1000, 0.01)
    lab = np.r_[np.zeros(500), np.ones(500)]
    d0, _s0, auc = best_scales(d, s, lab)
    assert auc > 0.99 and d0 < 0.5  # any scale below the distracted distances separates


def test_the_mixed_model_recovers_a_distractor_effect_with_subject_intercepts():
    pytest.importorskip("statsmodels")
    from adaptive_autonomy.study.stats import mixed_model

    rng = np.random.default_rng(4)
    rows = []
    for s in range(8):
        base = 4.0 + rng.normal(0.0, 1.0)  # each subject's own speed
        for k in range(24):
            d, mode = k % 2, "DI"[(k // 2) % 2]
            y = base + 2.0 * d + 0.5 * (mode == "I") + rng.normal(0.0, 0.3)
            rows.append({"subject": str(s), "distractor": str(d), "mode": mode,
                         "completion_time_s": f"{y:.4f}"})  # fmt: skip
    rows.append({"subject": "0", "distractor": "0", "mode": "S", "completion_time_s": "99"})
    m = mixed_model(rows, "completion_time_s")
    assert m["converged"] and m["subjects"] == 8 and m["trials"] == 8 * 24  # S left out
    fx = m["fixed"]
    assert abs(fx["distractor (1D - 0D)"]["estimate"] - 2.0) < 0.2
    assert fx["distractor (1D - 0D)"]["p"] < 1e-6
    assert abs(fx["mode I (0I - 0D)"]["estimate"] - 0.5) < 0.2
    assert abs(fx["distractor x mode I"]["estimate"]) < 0.3
    assert 0.3 < m["subject_variance"] < 3.0  # the intercepts' spread, about 1 s²
    few = mixed_model(rows[:30], "completion_time_s")
    assert "skipped" in few
