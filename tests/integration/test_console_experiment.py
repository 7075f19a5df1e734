"""One experiment trial of the console end to end in a real browser (Debian's chromium
through playwright): subject id, the hidden condition, the bell that plays, the colour
answer, the reach, the questions, the rows written. In a module of its own, so that no
other console runs in the process meanwhile."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
viser = pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig  # noqa: E402
from adaptive_autonomy.watchdog import WatchdogConfig  # noqa: E402

from .browser import (  # noqa: E402
    SLOW_PAGE_S,
    controller,
    drive_to,
    one_trial_row,
    open_console,
    wait_for,
)

#: The trial's time limit, [s]. A person needs well under a minute; the test's drags of
#: the gizmo (each one a camera move reported back, then a drag, on frames of up to half a
#: second) took up to 90 s when both cores were busy, so the arm was still on its way in
#: when a 90 s limit ran out.
TIME_LIMIT_S = 300.0


def test_one_experiment_trial_end_to_end(chromium: Any, tmp_path: Path) -> None:
    from adaptive_autonomy.cli import main

    results = tmp_path / "results"
    # Seed 17 plans a distractor trial in mode I first for subject "p01" with the modes
    # D, I and S (--modes D,I,S; checked below).
    cfg = ConsoleConfig(
        port=0, experiment=True, trials=1, practice=0, seed=17, modes=("D", "I", "S"),
        results=str(results),
        time_limit_s=TIME_LIMIT_S,
        watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S),
    )  # fmt: skip
    console = Console(cfg).start()
    try:
        page = open_console(chromium, console.url)
        wait_for(lambda: console.controller_id is not None, 60, "the page to connect")
        exp = console.experiment
        # The condition is never shown: no mode control, no read-out of alpha.
        assert page.get_by_text("Mode", exact=True).count() == 0
        assert "alpha" not in page.inner_text("body")
        page.get_by_role("textbox").first.fill("p01")
        page.get_by_role("button", name="Start experiment").click()
        wait_for(lambda: exp.state == "ready", 20, "the first trial")
        spec = exp.spec
        assert spec.condition == "1I", "seed 17 no longer plans a 1I trial first"
        page.get_by_role("button", name="Start trial").click()
        wait_for(lambda: exp.state == "running", 20, "the trial to start")
        page.locator("input[type=checkbox]:visible").first.click()
        wait_for(lambda: console.input.tracking, 10, "tracking on")
        # The time bar runs; the subject is told in plain words, no jargon.
        assert page.get_by_role("progressbar").count() >= 1
        assert "operator's head" not in page.inner_text("body")
        # The bell: a real sound element that plays, a banner, the sphere.
        wait_for(lambda: exp.rung_at is not None, 30, "the bell")
        audio = page.locator("audio[data-bell]")
        wait_for(lambda: audio.count() == 1, 20, "the bell's audio element")
        # It played (or is playing): some of it has been heard, without a media error.
        played = (
            "() => { const a = document.querySelector('audio[data-bell]');"
            " return a !== null && a.error === null && a.played.length > 0"
            " && a.played.end(0) > 0.1; }"
        )
        wait_for(lambda: page.evaluate(played), 20, "the bell to play")
        assert page.get_by_text("Bell!").count() >= 1
        page.get_by_role("button", name=spec.distraction.colour, exact=True).click()
        wait_for(lambda: exp.answered_at is not None, 10, "the colour answer")
        # Look at the cup and drive the proxy there: the arm follows and the trial ends.
        with console.lock:  # the console's loop steps the cell
            cup = console.cell.cup_pose().position.copy()
        client = controller(console)
        client.camera.look_at = tuple(cup)  # a focused operator looks at the cup first
        drive_to(page, console, cup - np.array([0.15, 0.0, 0.0]), tol=0.03)  # behind it
        drive_to(page, console, cup)  # then in along the gripper's approach (+x)
        client.camera.look_at = tuple(cup)
        wait_for(lambda: exp.state == "questions", 120, "the trial to end")
        with console.lock:
            plot = console._plot[-1] if console._plot else None
            why = (
                f"tcp {console.cell.tcp_position()}, cup {console.cell.cup_pose().position}, "
                f"proxy {console.input.proxy}, head {console.sample.head}, "  # type: ignore[union-attr]
                f"(t, alpha, d, sigma_n) {plot}"
            )
        assert exp.success, why
        wait_for(lambda: page.get_by_text("you reached the cup in").count() > 0, 20, "outcome")
        for label, value in (("Q1", "4"), ("Q2", "5")):
            page.get_by_text(label, exact=False).first.wait_for()
            select = page.get_by_role("combobox").nth(0 if label == "Q1" else 1)
            select.click()
            page.get_by_role("option", name=value, exact=True).click()
        page.get_by_role("button", name="Submit answers").click()
        wait_for(lambda: exp.state == "done", 20, "the experiment to finish")
        wait_for(lambda: page.get_by_text("All 1 trials done").count() > 0, 20, "the thanks")
    finally:
        console.stop()
    row = one_trial_row(results, spec)
    assert 0 < float(row["completion_time_s"]) < TIME_LIMIT_S
    assert math.isfinite(float(row["distracted_path_m"]))
    assert (results / "samples.csv").stat().st_size > 0
    assert main(["analyze", str(results), "--no-figures"]) == 0
