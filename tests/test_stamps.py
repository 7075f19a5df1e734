"""The timestamp rules: a far-future stamp is dropped and cannot latch the stream, a
restarted clock is followed again, and bad values are rejected before the clock moves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adaptive_autonomy import HeadHandInference, InferenceConfig, Pose, Status, infer_batch
from adaptive_autonomy.pipeline import Pipeline, Sample
from adaptive_autonomy.stamps import ACCEPT, DROP, RESYNC, StampGate, stamp_mask
from adaptive_autonomy.synthetic import synthetic_session

from .test_batch import _stream, assert_same, engine  # noqa: F401  (the fixture)


def test_one_far_future_stamp_is_dropped_and_the_stream_goes_on():
    gate = StampGate(max_jump_s=2.0, resync_samples=3)
    assert [gate.accept(t) for t in (0.0, 0.1, 1e9, 0.2, 0.3)] == [
        ACCEPT, ACCEPT, DROP, ACCEPT, ACCEPT,
    ]  # fmt: skip
    # Before the rule, 1e9 was accepted and every later stamp was "going backwards".
    inf = HeadHandInference()
    head, proxy = Pose((0, 0, 1.5)), Pose((0.5, 0, 1.0))
    out = [inf.update(t, head, proxy) for t in (0.0, 0.011, 1e12, 0.022, 0.033)]
    assert out[2].status == Status.BAD_TIME and out[2].alpha == 0.0
    assert not out[3].status.rejected and not out[4].status.rejected


def test_duplicates_and_late_samples_are_dropped_and_a_burst_does_not_move_the_clock():
    gate = StampGate(2.0, 3)
    verdicts = [gate.accept(t) for t in (1.0, 1.0, 0.9, 1.1, 50.0, 51.0, 1.2)]
    assert verdicts == [ACCEPT, DROP, DROP, ACCEPT, DROP, DROP, ACCEPT]
    assert gate.resyncs == 0


@pytest.mark.parametrize("restart", [-1000.0, 1000.0])
def test_a_restarted_clock_is_followed_after_three_consistent_stamps(restart):
    # backward: a client that restarted its clock; forward: a pause longer than the bound
    gate = StampGate(2.0, 3)
    before = [gate.accept(t) for t in (1000.0, 1000.1)]
    after = [gate.accept(1000.2 + restart + 0.01 * k) for k in range(5)]
    assert before == [ACCEPT, ACCEPT]
    assert after == [DROP, DROP, RESYNC, ACCEPT, ACCEPT] and gate.resyncs == 1


def test_a_resync_starts_the_stream_anew_and_batch_agrees(engine):  # noqa: F811
    s = synthetic_session(seed=3, focused_s=3.0, distracted_s=1.0).samples
    t = s.t.copy()
    t[200:] -= 500.0  # the source restarts its clock at sample 200
    t[50] = 1e9  # and one far-future glitch before it
    args = (t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz)
    cfg = InferenceConfig.preset("recommended")
    good, resyncs = stamp_mask(t, cfg.max_jump_s, cfg.resync_samples)
    assert resyncs.tolist() == [202] and not good[50] and not good[200] and good[202]
    batch = infer_batch(*args, config=cfg, engine=engine)
    stream = _stream(*args, config=cfg)
    assert_same(stream, batch, exact=engine == "compiled")
    assert stream[202].window_count == 1  # the window restarted with the new clock
    assert stream[260].alpha > 0.5  # and the stream works again: no latch at alpha 0


def test_the_fast_and_the_sequential_stamp_rules_agree():
    rng = np.random.default_rng(4)
    for _ in range(50):
        t = np.cumsum(rng.uniform(0.0, 0.02, 300))
        k = rng.integers(1, 300, 5)
        t[k] = t[k - 1]  # repeats
        t[rng.integers(0, 300, 3)] = np.nan
        good, resyncs = stamp_mask(t, 2.0, 3)
        gate = StampGate(2.0, 3)
        assert good.tolist() == [gate.accept(x) != DROP for x in t.tolist()]
        assert resyncs.size == 0


@pytest.mark.parametrize("bad", ["1.5", b"1", 1 + 2j, np.complex128(1.0), None, True])
def test_a_stamp_that_is_not_a_real_number_is_rejected(bad):
    p = Pipeline("I")
    head, proxy = Pose((0, 0, 1.5)), Pose((0.5, 0, 1.0))
    p.step(Sample(0.0, head, proxy))
    c = p.step(Sample(bad, head, proxy))  # type: ignore[arg-type]
    assert c.user.status & Status.BAD_TIME and math.isfinite(c.t)
    assert not p.step(Sample(0.011, head, proxy)).user.status.rejected


def test_complex_and_wrong_length_values_are_rejected_before_the_clock_moves():
    inf = HeadHandInference()
    head = (0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0)
    proxy = (0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    bad = (np.complex128(0.5 + 1j), 0.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    assert not inf.update_values(0.0, head, proxy).status.rejected
    assert inf.update_values(0.01, head, bad).status & Status.INVALID_PROXY
    with pytest.raises(ValueError):
        inf.update_values(0.02, head, proxy[:6])
    est = inf.update_values(0.02, head, proxy)  # 0.02 was not taken by the bad call
    assert not est.status.rejected and est.window_count == 2
