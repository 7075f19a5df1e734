"""One experiment trial in the headset, end to end (headless chromium + iwer): the
subject id on the page, Start trial picked with the controller's ray, the spatial bell,
the sphere, the colour picked, a dropped link mid-trial, the reach, Q1 and Q2 picked, the
row in trials.csv that ``aa analyze`` reads. In a module of its own, so that no other
console runs in the process meanwhile."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.quaternion import look_rotation
from adaptive_autonomy.trials.protocol import COLOUR_RGB
from adaptive_autonomy.watchdog import WatchdogConfig

from .browser import SLOW_PAGE_S, one_trial_row, wait_for
from .xr import Headset, open_xr, require_iwer

EYE = np.array([-0.3, -0.7, 0.85])
#: Where the subject holds the controller to point at the panel.
HAND = Pose(np.array([-0.1, -0.55, 0.35]), np.array([1.0, 0.0, 0.0, 0.0]))


def test_one_experiment_trial_in_the_headset(chromium: Any, tmp_path: Path) -> None:
    from adaptive_autonomy.cli import main

    require_iwer()
    results = tmp_path / "results"
    # Seed 17 plans a distractor trial in mode I first for subject "p01" (as the desktop
    # experiment's test: the one protocol serves both front ends).
    cfg = ConsoleConfig(
        port=0, experiment=True, trials=1, practice=0, seed=17, modes=("D", "I", "S"),
        results=str(results),
        time_limit_s=120.0, watchdog=WatchdogConfig(max_age_s=SLOW_PAGE_S),
    )  # fmt: skip
    console = Console(cfg).start()
    try:
        page = open_xr(chromium, console.xr_url, enter=False)
        hs = Headset(page, console)
        exp = console.experiment
        page.fill("#subject", "p01")
        page.click("#startExp")
        wait_for(lambda: exp.state == "ready", 20, "the first trial")
        spec = exp.spec
        assert spec.condition == "1I", "seed 17 no longer plans a 1I trial first"
        page.click("#enterVR")
        page.wait_for_function("window.__aaXr.entered === 'immersive-vr'", timeout=30_000)
        hs.head(Pose(EYE, look_rotation(np.array([0.2, -0.8, 0.4]) - EYE)))
        # No cue to the hidden condition: no alpha, no mode in the headset's state.
        state = page.evaluate("__aaXr.state")
        assert "alpha" not in state and "mode" not in state and "markers" not in state
        hs.pick("begin", HAND)
        wait_for(lambda: exp.state == "running", 20, "the trial to start")
        with console.lock:  # the trial's own cup
            cup = console.cell.cup_pose().position.copy()
            grip = console.cell.robot_state().gripper
        hs.head(Pose(EYE, look_rotation(cup - EYE)))
        behind = cup - np.array([0.15, 0.0, 0.0])
        hs.controller(Pose(behind, grip.wxyz))
        hs.button("squeeze", 1.0)
        wait_for(lambda: console.input.tracking, 20, "tracking on")
        # The bell: spatial WebAudio at the sphere, and the sphere of the trial's colour.
        wait_for(lambda: exp.rung_at is not None, 60, "the bell")
        wait_for(lambda: page.evaluate("__aaXr.bells.length") >= 1, 20, "the bell in the page")
        bell = page.evaluate("__aaXr.bells[0]")
        assert bell["played"] is True and bell["audio"] in ("running", "suspended")
        sphere = wait_for(lambda: page.evaluate("__aaXr.state.distractor"), 20, "the sphere")
        assert tuple(sphere["rgb"]) == tuple(COLOUR_RGB[spec.distraction.colour])
        # The link drops mid-trial: the page reconnects and the trial goes on.
        before = page.evaluate("__aaXr.reconnects")
        console._xr.drop()
        wait_for(lambda: page.evaluate("__aaXr.reconnects") > before, 30, "the drop noticed")
        wait_for(lambda: page.evaluate("__aaXr.connected"), 30, "the page to reconnect")
        assert exp.state == "running"
        # Name the colour on the panel (grip released, so the arm stays).
        hs.button("squeeze", 0.0)
        wait_for(lambda: not console.input.tracking, 20, "tracking off")
        hs.pick(f"colour:{spec.distraction.colour}", HAND)
        wait_for(lambda: exp.answered_at is not None, 20, "the colour answer")
        assert exp.answer == spec.distraction.colour
        # Back to the work: look at the cup and reach it.
        hs.head(Pose(EYE, look_rotation(cup - EYE)))
        hs.controller(Pose(behind, grip.wxyz))
        hs.button("squeeze", 1.0)
        wait_for(lambda: console.input.tracking, 20, "tracking on again")
        time.sleep(1.5)
        for k in range(1, 6):  # in along the gripper's approach (+x)
            hs.controller(Pose(behind + (k / 5) * (cup - behind), grip.wxyz))
            time.sleep(0.4)
        try:
            wait_for(lambda: exp.state == "questions", 60, "the trial to end")
        finally:
            with console.lock:
                c = console.command
                why = (
                    f"tcp {console.cell.tcp_position()}, cup {console.cell.cup_pose().position}, "
                    f"proxy {console.input.proxy}, head {console.sample.head}, tracking "
                    f"{console.input.tracking}, alpha {c.user.alpha if c else None}, speed "
                    f"{c.speed if c else None}, hold {c.hold_reason if c else None}"
                )
            print(why)
        assert exp.success, why
        hs.button("squeeze", 0.0)
        hs.pick("q1:4", HAND)
        hs.pick("q2:5", HAND)
        hs.pick("submit", HAND)
        wait_for(lambda: exp.state == "done", 20, "the experiment to finish")
    finally:
        console.stop()
    row = one_trial_row(results, spec)
    assert row["condition"] == "1I"
    assert (results / "samples.csv").stat().st_size > 0
    placements = [json.loads(x) for x in (results / "placement.jsonl").read_text().splitlines()]
    assert placements and "yaw_rad" in placements[0]
    assert main(["analyze", str(results), "--no-figures"]) == 0
