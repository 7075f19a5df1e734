"""The statistics of the study: the thesis's pairwise t-tests and what it lacked.

scipy.stats does the tests; written here are only what it does not have: Holm's
adjustment and Cohen's d.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

#: The thesis's six pairs, in its order.
PAIRS: tuple[tuple[str, str], ...] = (
    ("0D", "0I"),
    ("0I", "1D"),
    ("1D", "1I"),
    ("1I", "0D"),
    ("0D", "1D"),
    ("0I", "1I"),
)
#: Mode S against the thesis's modes: speed when focused (0S with 0D, 0I) and safety
#: when distracted (1S with 1I, 1D).
SHARED_PAIRS: tuple[tuple[str, str], ...] = (
    ("0S", "0D"),
    ("0S", "0I"),
    ("1S", "1I"),
    ("1S", "1D"),
)
#: The thesis's significance threshold.
THESIS_ALPHA = 0.125


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error), in the input order."""
    p = np.asarray(p_values, dtype=np.float64)
    m = p.size
    order = np.argsort(p)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def cohens_d(x: npt.ArrayLike, y: npt.ArrayLike) -> float:
    """Cohen's d with the pooled standard deviation (ddof 1): (mean x - mean y) / s_p."""
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    na, nb = a.size, b.size
    if na < 2 or nb < 2:
        return math.nan
    pooled = ((na - 1) * a.var(ddof=1) + (nb - 1) * b.var(ddof=1)) / (na + nb - 2)
    return float((a.mean() - b.mean()) / math.sqrt(pooled)) if pooled > 0 else math.nan


@dataclass(frozen=True)
class PairTest:
    """One pairwise comparison of a metric between two conditions."""

    metric: str
    a: str
    b: str
    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    sd_a: float
    sd_b: float
    t_student: float
    p_student: float
    t_welch: float
    p_welch: float
    p_welch_holm: float
    cohens_d: float
    significant_thesis: bool  # Student p < 0.125, as the thesis judged


def pairwise(
    values: Mapping[str, npt.ArrayLike], metric: str, pairs: Sequence[tuple[str, str]] = PAIRS
) -> list[PairTest]:
    """The thesis's six two-tailed t-tests on a metric, with Welch, Holm and Cohen's d.

    Args:
        values: The metric per condition label ("0D", ...).
        metric: Its name, for the record.
    """
    Row = tuple[
        str, str, npt.NDArray[np.float64], npt.NDArray[np.float64], float, float, float, float
    ]
    rows: list[Row] = []
    for a, b in pairs:
        x = np.asarray(values.get(a, []), dtype=np.float64)
        y = np.asarray(values.get(b, []), dtype=np.float64)
        if x.size >= 2 and y.size >= 2 and (x.std() > 0 or y.std() > 0):
            with warnings.catch_warnings():  # nearly equal groups: scipy warns, values stand
                warnings.simplefilter("ignore", RuntimeWarning)
                ts, ps = stats.ttest_ind(x, y, equal_var=True)
                tw, pw = stats.ttest_ind(x, y, equal_var=False)
        else:
            ts = ps = tw = pw = math.nan
        rows.append((a, b, x, y, float(ts), float(ps), float(tw), float(pw)))
    finite = [r[7] for r in rows if math.isfinite(r[7])]
    adjusted = iter(holm(finite)) if finite else iter([])
    out = []
    for a, b, x, y, ts, ps, tw, pw in rows:
        ph = next(adjusted) if math.isfinite(pw) else math.nan
        out.append(
            PairTest(
                metric,
                a,
                b,
                int(x.size),
                int(y.size),
                float(x.mean()) if x.size else math.nan,
                float(y.mean()) if y.size else math.nan,
                float(x.std(ddof=1)) if x.size > 1 else math.nan,
                float(y.std(ddof=1)) if y.size > 1 else math.nan,
                ts,
                ps,
                tw,
                pw,
                ph,
                cohens_d(x, y),
                bool(math.isfinite(ps) and ps < THESIS_ALPHA),
            )
        )
    return out


def rank_tests(
    values: Mapping[str, npt.ArrayLike], metric: str, pairs: Sequence[tuple[str, str]] = PAIRS
) -> list[dict[str, Any]]:
    """Two-sided Mann-Whitney U tests (for Likert answers), with Holm."""
    rows: list[dict[str, Any]] = []
    for a, b in pairs:
        x = np.asarray(values.get(a, []), dtype=np.float64)
        y = np.asarray(values.get(b, []), dtype=np.float64)
        if x.size and y.size:
            u, p = stats.mannwhitneyu(x, y, alternative="two-sided")
        else:
            u = p = math.nan
        rows.append(
            {
                "metric": metric,
                "a": a,
                "b": b,
                "n_a": int(x.size),
                "n_b": int(y.size),
                "median_a": float(np.median(x)) if x.size else math.nan,
                "median_b": float(np.median(y)) if y.size else math.nan,
                "U": float(u),
                "p": float(p),
            }
        )
    finite = [r["p"] for r in rows if math.isfinite(float(r["p"]))]
    adj = iter(holm([float(v) for v in finite]))
    for r in rows:
        r["p_holm"] = next(adj) if math.isfinite(float(r["p"])) else math.nan
    return rows


def detection_auc(alpha: npt.ArrayLike, distracted: npt.ArrayLike) -> float:
    """ROC AUC of alpha as a detector of distraction: the probability that a distracted
    sample has a lower alpha than a focused one (ties count half), from the Mann-Whitney
    U statistic. NaN if either class is empty."""
    a = np.asarray(alpha, dtype=np.float64)
    lab = np.asarray(distracted).astype(bool)
    pos, neg = a[lab], a[~lab]
    if pos.size == 0 or neg.size == 0:
        return math.nan
    u, _ = stats.mannwhitneyu(-pos, -neg, alternative="two-sided")
    return float(u / (pos.size * neg.size))


def auc_loss_shares(
    alpha: npt.ArrayLike, distracted: npt.ArrayLike, part: npt.ArrayLike
) -> tuple[float, float]:
    """Where the detection AUC loses: (the share of ``1 - AUC`` that the distracted
    samples marked in ``part`` make, the AUC with those samples left out). Each
    distracted sample loses the fraction of focused samples whose alpha is not above
    its own (ties half); ``1 - AUC`` is the mean of these losses. NaN if either class is
    empty."""
    a = np.asarray(alpha, dtype=np.float64)
    lab = np.asarray(distracted).astype(bool)
    mark = np.asarray(part).astype(bool)
    pos, neg = a[lab], np.sort(a[~lab])
    if pos.size == 0 or neg.size == 0:
        return math.nan, math.nan
    below = np.searchsorted(neg, pos, side="left")
    ties = np.searchsorted(neg, pos, side="right") - below
    loss = (below + 0.5 * ties) / neg.size
    total = float(loss.sum())
    inside = mark[lab]
    share = float(loss[inside].sum() / total) if total > 0 else 0.0
    rest = loss[~inside]
    return share, (1.0 - float(rest.mean())) if rest.size else math.nan


def roc_curve(
    alpha: npt.ArrayLike, distracted: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The exact ROC of "alpha < threshold" as a detector of distraction: (false positive
    rates, true positive rates) at every threshold where either changes, from (0, 0) to
    (1, 1). Its area is :func:`detection_auc`."""
    a = np.asarray(alpha, dtype=np.float64)
    lab = np.asarray(distracted).astype(bool)
    pos, neg = np.sort(a[lab]), np.sort(a[~lab])
    thresholds = np.concatenate([np.unique(a), [np.inf]])
    if pos.size == 0 or neg.size == 0:
        nan = np.full(thresholds.size + 1, np.nan)
        return nan, nan.copy()
    tpr = np.searchsorted(pos, thresholds, side="left") / pos.size
    fpr = np.searchsorted(neg, thresholds, side="left") / neg.size
    # (0, 0) first; ties at one threshold move both rates at once (a diagonal step).
    return np.concatenate([[0.0], fpr]), np.concatenate([[0.0], tpr])


def best_scales(
    distance: npt.ArrayLike,
    sigma: npt.ArrayLike,
    distracted: npt.ArrayLike,
    grid: Sequence[float] | None = None,
) -> tuple[float, float, float]:
    """The scales (d0, s0) on a log grid that give alpha the best detection AUC.

    Returns (d0, s0, auc). Used on calibration trials only.
    """
    from scipy.special import erf

    d = np.asarray(distance, dtype=np.float64)
    s = np.asarray(sigma, dtype=np.float64)
    grid = list(grid) if grid is not None else np.geomspace(0.005, 2.0, 18).tolist()
    best: tuple[float, float, float] = (1.0, 1.0, -1.0)
    with np.errstate(divide="ignore"):
        for d0 in grid:
            a_d = np.where(d > 0, erf(d0 / d), 1.0)
            for s0 in grid:
                alpha = a_d * np.where(s > 0, erf(s0 / s), 1.0)
                auc = detection_auc(alpha, distracted)
                if auc > best[2]:
                    best = (float(d0), float(s0), auc)
    return best


def as_dicts(tests: Sequence[PairTest]) -> list[dict[str, object]]:
    """For JSON."""
    return [asdict(t) for t in tests]


def mixed_model(rows: Sequence[Mapping[str, str]], metric: str) -> dict[str, Any]:
    """A linear mixed model of one metric over the thesis's 2x2 (modes D and I):
    ``metric ~ distractor * mode`` with a random intercept per subject (statsmodels'
    ``MixedLM``, REML). Trials are nested in subjects; the t-tests treat them as
    independent, this does not. Returns the fixed effects (estimate, standard error,
    p), the subjects' intercept variance, the counts, and whether the fit converged; or
    ``{"skipped": why}`` (statsmodels missing, or too few subjects or trials)."""
    try:
        import pandas as pd
        import statsmodels.formula.api as smf
    except ImportError:
        return {"skipped": "statsmodels is not installed (pip install statsmodels)"}
    data = [
        {
            "y": float(r[metric]),
            "distractor": int(r["distractor"]),
            "mode_I": int(r["mode"] == "I"),
            "subject": str(r["subject"]),
        }
        for r in rows
        if r.get("mode") in ("D", "I") and r.get(metric, "") not in ("", None)
    ]
    df = pd.DataFrame(data)
    if df.empty or df["subject"].nunique() < 3 or len(df) < 12:
        return {"skipped": "needs at least 3 subjects and 12 trials in modes D and I"}
    if df["distractor"].nunique() < 2 or df["mode_I"].nunique() < 2:
        return {"skipped": "needs both levels of the distractor and of the mode"}
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = smf.mixedlm("y ~ distractor * mode_I", df, groups=df["subject"])
        try:
            fit = model.fit(reml=True)
        except (ValueError, np.linalg.LinAlgError) as e:
            return {"skipped": f"the fit failed: {e}"}
    names = {
        "Intercept": "0D (intercept)",
        "distractor": "distractor (1D - 0D)",
        "mode_I": "mode I (0I - 0D)",
        "distractor:mode_I": "distractor x mode I",
    }
    fixed = {
        names.get(k, k): {
            "estimate": float(fit.params[k]),
            "se": float(fit.bse[k]),
            "p": float(fit.pvalues[k]),
        }
        for k in names
        if k in fit.params
    }
    group_var = float(np.asarray(fit.cov_re)[0, 0]) if fit.cov_re.size else math.nan
    return {
        "metric": metric,
        "formula": f"{metric} ~ distractor * mode_I + (1 | subject)",
        "fixed": fixed,
        "subject_variance": group_var,
        "residual_variance": float(fit.scale),
        "subjects": int(df["subject"].nunique()),
        "trials": len(df),
        "converged": bool(fit.converged)
        and not any("converge" in str(w.message).lower() for w in caught),
    }


@dataclass(frozen=True)
class Detection:
    """How well alpha tells labelled looks away from focused work, sample by sample.

    Attributes:
        samples: Samples scored.
        away: Samples labelled as looking away.
        looks: Looks away (runs of labelled samples).
        auc: The detection AUC (:func:`detection_auc`); NaN without both labels.
        false_alarms: The share of focused samples with alpha below the threshold.
        drop_s: Per look away, from its first sample to the first with alpha below the
            threshold before the next look begins, [s]; inf where alpha never falls.
        settled_false_alarms: :attr:`false_alarms` without the first ``settle_s`` after
            each look away ends (the recovery: a confidence that recovers carefully is
            low there by design, and the study's focused trials have no look away to
            recover from); NaN without such samples.
        settle_s: The recovery left out of :attr:`settled_false_alarms`, [s].
    """

    samples: int
    away: int
    looks: int
    auc: float
    false_alarms: float
    drop_s: tuple[float, ...]
    settled_false_alarms: float = math.nan
    settle_s: float = 0.0

    @property
    def median_drop_s(self) -> float:
        """The median of :attr:`drop_s` (a look never caught counts as the longest);
        NaN without a look away."""
        return float(np.median(self.drop_s)) if self.drop_s else math.nan


#: The recovery after a look away that :attr:`Detection.settled_false_alarms` leaves
#: out, [s]: the thesis's window, a length no preset chose (the recommended preset's
#: alpha passes 0.5 about 0.32 s after the gaze is back: hold_s + ln 2 × release_s).
SETTLE_S = 0.5


def detection(
    t: npt.ArrayLike,
    alpha: npt.ArrayLike,
    away: npt.ArrayLike,
    threshold: float = 0.5,
    settle_s: float = SETTLE_S,
) -> Detection:
    """Score alpha against a label of when the operator looks away (the study's goals'
    AUC, false alarms and drop, for any labelled recording).

    Args:
        t: The samples' times, [s], shape (N,), in order.
        alpha: Alpha per sample, shape (N,) (a rejected sample's 0 counts as low).
        away: True where the operator looks away, shape (N,).
        threshold: Alpha below this counts as an alarm.
        settle_s: The recovery after each look away that the settled false alarms leave
            out, [s].
    """
    ts = np.asarray(t, dtype=np.float64)
    a = np.asarray(alpha, dtype=np.float64)
    lab = np.asarray(away).astype(bool)
    starts = np.flatnonzero(lab & ~np.concatenate(([False], lab[:-1])))
    ends = [*starts[1:].tolist(), lab.size] if starts.size else []
    drops = []
    for s, e in zip(starts.tolist(), ends, strict=True):
        low = np.flatnonzero(a[s:e] < threshold)
        drops.append(float(ts[s + low[0]] - ts[s]) if low.size else math.inf)
    focused = ~lab
    fa = float(np.mean(a[focused] < threshold)) if focused.any() else math.nan
    settled = focused.copy()
    back = np.flatnonzero(~lab & np.concatenate(([False], lab[:-1])))  # first sample back
    for i in back.tolist():  # to settle_s after it, or to the next look away
        end = ts[i] + settle_s if math.isfinite(ts[i]) else -math.inf
        j = i
        while j < lab.size and not lab[j] and not ts[j] >= end:
            settled[j] = False
            j += 1
    sfa = float(np.mean(a[settled] < threshold)) if settled.any() else math.nan
    return Detection(
        int(lab.size), int(lab.sum()), int(starts.size), detection_auc(a, lab), fa,
        tuple(drops), sfa, float(settle_s),
    )  # fmt: skip
