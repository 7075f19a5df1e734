"""The report's figures: what a reader sees on them."""

from __future__ import annotations

import itertools

import pytest


def test_the_confidence_figure_names_each_variant_once_under_its_pair_of_boxes() -> None:
    """Under each box, "calibrated\\n1I" and "recommended\\n0I" ran into each other: the
    boxes are labelled by condition, each variant once, centred under its two."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adaptive_autonomy.study.report import _confidence_figure

    variants = ["thesis", "calibrated", "recommended"]
    rows = [
        {"variant": v, "condition": c, "mean_alpha": str(a)}
        for v in variants
        for c, a in (("0I", 0.99), ("0I", 0.97), ("1I", 0.6), ("1I", 0.4))
    ]
    fig = _confidence_figure(plt, rows, variants)
    ax = fig.axes[0]
    fig.canvas.draw()
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0I", "1I"] * 3
    names = {t.get_text(): t for t in ax.texts}
    assert set(names) == set(variants)
    assert [names[v].get_position()[0] for v in variants] == [1.5, 3.5, 5.5]
    boxes = [names[v].get_window_extent() for v in variants]
    assert all(a.x1 < b.x0 for a, b in itertools.pairwise(boxes))  # no overlap
    plt.close(fig)


def test_the_report_says_whose_trials_it_reports() -> None:
    """Not "in silico" for people at the console, nor for recordings played open loop."""
    from adaptive_autonomy.study.report import IN_SILICO, heading

    study = [{"variant": "thesis", "operator": "simulated"}] * 2
    assert heading(study) == IN_SILICO
    people = [{"variant": "console", "operator": "human"}]
    assert "people at the console" in heading(people)[0] and "Real subjects" in heading(people)[1]
    console_sim = [{"variant": "console", "operator": "simulated"}]
    assert "simulated operator" in heading(console_sim)[0]
    recorded = [{"variant": "recommended", "operator": "recs/a.csv"}]
    title, line = heading(recorded)
    assert title.startswith("Recorded operators") and "open loop" in line
