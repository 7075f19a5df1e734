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


def _pyplot():  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def test_the_completion_figure_puts_every_variant_on_one_time_axis() -> None:
    """Each variant on a scale of its own: the recommended preset's panel (to 10 s) read
    as if it were as slow as the thesis's (to 20 s)."""
    from adaptive_autonomy.study.report import CONDITIONS, _completion_figure

    plt = _pyplot()
    variants = ["thesis", "recommended"]
    rows = [
        {"variant": v, "condition": c, "completion_time_s": str(t)}
        for v, slow in (("thesis", 20.0), ("recommended", 8.0))
        for c in CONDITIONS
        for t in (2.0, slow)
    ]
    fig = _completion_figure(plt, rows, variants)
    limits = {ax.get_ylim() for ax in fig.axes}
    assert len(limits) == 1 and limits.pop()[1] >= 20.0
    plt.close(fig)


def test_each_trials_look_away_is_shaded_in_its_lines_colour() -> None:
    import numpy as np
    from matplotlib.colors import to_rgb

    from adaptive_autonomy.study.report import _traces_figure

    plt = _pyplot()
    rows = [
        {"variant": "recommended", "distractor": "1", "subject": "1", "trial": str(k),
         "mode": "I", "distraction_start_s": str(1.0 + k), "distraction_end_s": str(2.0 + k)}
        for k in (1, 2)
    ]  # fmt: skip
    t = np.linspace(0.0, 5.0, 50)
    samples = {"recommended": {
        "key": np.repeat(["1-1", "1-2"], 50), "t": np.tile(t, 2), "alpha": np.ones(100),
    }}  # fmt: skip
    fig = _traces_figure(plt, rows, samples, ["recommended"])
    ax = fig.axes[0]
    lines = [to_rgb(line.get_color()) for line in ax.get_lines()]
    spans = [p for p in ax.patches]
    assert len(lines) == 2 and len(spans) == 2 and lines[0] != lines[1]
    for line, span, k in zip(lines, spans, (1, 2), strict=True):
        assert to_rgb(span.get_facecolor()) == line
        assert span.get_x() == pytest.approx(1.0 + k) and span.get_width() == pytest.approx(1.0)
    plt.close(fig)
