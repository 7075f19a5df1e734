"""The input watchdog in the simulated session (the real MuJoCo arm): when the link is
cut the arm comes to a controlled stop, along a ramp the joints can follow, and moves
again only on fresh input; and the link's injected faults."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators.latency import LatencyModel, LinkFaults
from adaptive_autonomy.operators.scripted import ScriptedReach
from adaptive_autonomy.pipeline import Sample
from adaptive_autonomy.sim.ur10 import VMAX
from adaptive_autonomy.trials.session import Session, SessionConfig
from adaptive_autonomy.watchdog import Watchdog, WatchdogConfig

CUT = 1.0  # [s]: the link is cut here, mid-reach
DELAY = 0.05  # [s]: the link's (constant) delay


def test_the_ramp_starts_from_the_speed_last_applied_and_fresh_input_ends_it():
    w = Watchdog(WatchdogConfig(max_age_s=0.2, stop_s=0.5))
    assert w.speed(0.0, 1.0) == 0.0 and w.stale  # before any input: hold
    w.feed(0.0)
    assert w.speed(0.1, 0.4) == 0.4 and not w.stale
    assert w.speed(0.3, 1.0) == pytest.approx(0.2)  # 0.4 - 0.1 / 0.5, never above it
    assert w.speed(0.4, 0.1) == pytest.approx(0.0)  # stopped
    w.feed(0.45)
    assert w.speed(0.45, 0.9) == 0.9 and not w.stale  # fresh input: the command again
    with pytest.raises(ConfigError):
        WatchdogConfig(max_age_s=0.0)


class _Glitch(ScriptedReach):
    """The scripted reach, whose last sample before the cut jumps the proxy 0.6 m."""

    def sample(self, t, robot):
        s = super().sample(t, robot)
        if CUT - DELAY - 0.025 < t < CUT - DELAY:  # the last samples that arrive
            p = s.proxy.position + np.array([0.0, -0.6, 0.0])
            return Sample(s.t, s.head, Pose(p, s.proxy.wxyz), s.tracking, s.gripper_closed)
        return s


def _cut_run(cell, mode, operator, watchdog):
    cfg = SessionConfig(
        mode=mode, seconds=3.0, trace=True, stop_on_success=False,
        latency=LatencyModel(DELAY, 0.0), faults=LinkFaults(cut_s=CUT),
        watchdog=watchdog,
    )  # fmt: skip
    r = Session(cell, operator, cfg).run(seed=2)
    ticks = r.trace.ticks
    last_input = CUT  # nothing arrives from here on
    after = ticks.t > last_input
    tcp = ticks.tcp[after]
    travelled = float(np.linalg.norm(np.diff(tcp, axis=0), axis=1).sum())
    return ticks, after, travelled


@pytest.mark.parametrize("mode", ["D", "I"])
def test_when_the_link_is_cut_the_arm_stops_along_the_ramp(cell, mode):
    wd = WatchdogConfig()
    ticks, after, travelled = _cut_run(cell, mode, _Glitch(), wd)
    _, _, unguarded = _cut_run(cell, mode, _Glitch(), WatchdogConfig(max_age_s=100.0))
    t = ticks.t
    # The speed stands for max_age_s, then ramps down to 0, never jumps.
    ramp = ticks.speed[after & (t > CUT + wd.max_age_s + 0.01)]
    assert ramp[0] < 1.0 and np.all(np.diff(ramp) <= 1e-12)
    assert np.all(np.abs(np.diff(ramp)) <= cell.dt / wd.stop_s + 1e-9)
    stopped = t >= CUT + wd.max_age_s + wd.stop_s + 0.01
    assert np.all(ticks.speed[stopped] == 0.0)
    # At rest soon after: the last 0.5 s the TCP moved less than a millimetre.
    quiet = ticks.tcp[t > t[-1] - 0.5]
    assert float(np.ptp(quiet, axis=0).max()) < 1e-3
    # Far less travel than without the watchdog, which chased the glitch at full speed.
    assert travelled < 0.6 * unguarded and unguarded > 0.3, (travelled, unguarded)


def test_the_measured_joints_follow_the_ramp_without_overshoot(cell):
    wd = WatchdogConfig()
    ticks, after, _ = _cut_run(cell, "D", _Glitch(), wd)
    qd = np.diff(ticks.q, axis=0) / cell.dt
    cap = ticks.speed[1:, None] * np.asarray(VMAX)[None, :]
    over = (np.abs(qd) - cap) / np.asarray(VMAX)[None, :]
    ramping = after[1:] & (ticks.t[1:] > CUT + wd.max_age_s)
    assert over[ramping].max() < 0.1  # under a tenth of vmax over the ramped cap


def test_fresh_input_after_a_cut_moves_the_arm_again(cell):
    class Silent(ScriptedReach):
        pass

    cfg = SessionConfig(
        mode="D", seconds=8.0, latency=LatencyModel(0.05, 0.0),
        faults=LinkFaults(burst=0.3, burst_s=0.5),
    )  # fmt: skip
    r = Session(cell, Silent(), cfg).run(seed=3)
    assert r.success  # outages stop the arm, fresh input resumes it


@pytest.mark.parametrize(
    "faults",
    [
        LinkFaults(loss=0.3),
        LinkFaults(duplicate=0.3),
        LinkFaults(reorder=0.3),
        LinkFaults(burst=0.1),
    ],
    ids=["loss", "duplicate", "reorder", "burst"],
)
@pytest.mark.parametrize("mode", ["D", "I", "S"])
def test_the_reach_succeeds_under_each_link_fault(cell, faults, mode):
    cfg = SessionConfig(mode=mode, seconds=10.0, faults=faults, trace=True)
    r = Session(cell, ScriptedReach(), cfg).run(seed=4)
    assert r.success, (faults, mode, r)
    # Duplicates and late samples are dropped: the arm is never stopped by them.
    if faults.duplicate or faults.reorder:
        moving = r.trace.ticks.speed[r.trace.ticks.t < r.time_s - 0.5]
        assert np.mean(moving == 0.0) < 0.1


def test_the_faults_are_injected_as_configured():
    rng = np.random.default_rng(0)
    sends = np.arange(9000) / 90.0
    arrivals = sends + 0.05
    n = len(LinkFaults(loss=0.3).schedule(sends, arrivals, 1 / 90, rng))
    assert 0.67 * 9000 < n < 0.73 * 9000
    plan = LinkFaults(duplicate=0.3).schedule(sends, arrivals, 1 / 90, rng)
    assert 1.27 * 9000 < len(plan) < 1.33 * 9000
    order = [i for _, i in LinkFaults(reorder=0.3).schedule(sends, arrivals, 1 / 90, rng)]
    late = sum(b < a for a, b in itertools.pairwise(order))
    assert late > 0.1 * 9000 and sorted(order) == list(range(9000))
    kept = {i for _, i in LinkFaults(burst=0.2, burst_s=0.3).schedule(sends, arrivals, 1 / 90, rng)}
    lost = np.array([i not in kept for i in range(9000)])
    assert 0.12 < lost.mean() < 0.28
    runs = np.diff(np.flatnonzero(np.diff(lost.astype(int))))  # lost in runs, not alone
    assert np.median(runs) > 5
    assert all(a < 5.0 for a, _ in LinkFaults(cut_s=5.0).schedule(sends, arrivals, 1 / 90, rng))
    assert not LinkFaults().any and LinkFaults(cut_s=0.0).any
    with pytest.raises(ConfigError):
        LinkFaults(loss=1.0)
    assert math.isclose(LinkFaults().burst_s, 0.3)


def test_duplicates_the_pipeline_drops_are_no_false_alarms():
    """A duplicated sample changes nothing live (the command before it stands), so a
    study trial's figures are those of the trial without the duplicates, to the bit:
    before, each dropped duplicate was measured with its rejected estimate's alpha of 0,
    and 30 % duplicates read as 22-27 % false alarms and a mean alpha of 0.75."""
    pytest.importorskip("mujoco")
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.study.runner import run_trials
    from adaptive_autonomy.trials.config import StudyConfig
    from adaptive_autonomy.trials.protocol import plan_trials

    rows, tables = [], []
    for dup in (0.0, 0.3):
        cfg = StudyConfig(seed=7, calibrate=False, faults=LinkFaults(duplicate=dup))
        focused = [s for s in plan_trials(cfg) if not s.distractor][:2]
        out = run_trials(focused, cfg, "recommended", preset("recommended"))
        rows.append([(o.row["completion_time_s"], o.row["mean_alpha"],
                      o.row["false_alarm_share"]) for o in out])  # fmt: skip
        tables.append([o.samples for o in out])
    assert rows[1] == rows[0]
    assert all(r[2] == 0.0 for r in rows[1]), rows[1]
    for a, b in zip(*tables, strict=True):
        assert np.array_equal(a, b)
