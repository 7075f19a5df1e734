"""The compiled engine chunk by chunk (batch_chunks.infer_chunks) gives infer_batch's
numbers bit for bit, whatever the chunks: with every preset, rejected samples at chunk
edges, a window cap, stamps that repeat, go back, jump, and a clock that restarts (a
resync, where a new stream starts)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from adaptive_autonomy.batch import BatchEstimate, infer_batch
from adaptive_autonomy.batch_chunks import infer_chunks
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.stamps import stamp_mask
from adaptive_autonomy.synthetic import synthetic_session


def _arrays(
    seed: int, faults: bool, jitter_deg: float = 0.0, smoothed_deg: float = 0.0
) -> tuple[np.ndarray, ...]:
    s = synthetic_session(seed=seed, focused_s=20.0, distracted_s=20.0).samples
    t, hp, hq, pp, pq = (np.array(a, dtype=np.float64) for a in
                         (s.t, s.head_pos, s.head_wxyz, s.proxy_pos, s.proxy_wxyz))  # fmt: skip
    if jitter_deg:  # a head tracker's white noise: gaze_lead_adapt acts
        from .conftest import jittered_heads

        hq = jittered_heads(hq, jitter_deg, seed)
    if smoothed_deg:  # a tracker that smooths its noise: gaze_lead_wander acts
        from .conftest import smoothed_heads

        hq = smoothed_heads(hq, t, smoothed_deg, seed=seed)
    if faults:
        rng = np.random.default_rng(seed)
        n = len(t)
        bad = rng.choice(n, 60, replace=False)
        hq[bad[:20]] = 0.0  # a zero quaternion
        pp[bad[20:40], 1] = np.nan
        t[bad[40:50]] = t[bad[40:50] - 1]  # repeated stamps
        t[bad[50:55]] -= 0.5  # backwards
        t[bad[55:]] = np.inf
        t[2000:] -= 500.0  # the source's clock restarts: a resync
        t[3100] += 50.0  # one far-future glitch
    return t, hp, hq, pp, pq


def _chunked(cfg: InferenceConfig, arrays: tuple[np.ndarray, ...], size: int) -> BatchEstimate:
    t, hp, hq, pp, pq = arrays
    chunks = ((hp[a : a + size], hq[a : a + size], pp[a : a + size], pq[a : a + size])
              for a in range(0, len(t), size))  # fmt: skip
    parts = list(infer_chunks(cfg, t, chunks))
    names = tuple(BatchEstimate.__dataclass_fields__)
    return BatchEstimate(*(np.concatenate([getattr(p, f) for p in parts]) for f in names))


CONFIGS = {
    "thesis": InferenceConfig.preset("thesis"),
    "recommended": InferenceConfig.preset("recommended"),
    "capped": InferenceConfig(window_s=0.8, max_samples=20, rays=True),
    "lead noise": InferenceConfig.from_dict(
        {**InferenceConfig.preset("recommended").to_dict(), "gaze_lead_noise": 2.0}
    ),
    "return": InferenceConfig.from_dict(
        {**InferenceConfig.preset("recommended").to_dict(), "gaze_return_deg": 15.0}
    ),
    "both": InferenceConfig.from_dict(
        {**InferenceConfig.preset("recommended").to_dict(), "confidence": "both"}
    ),
}


@pytest.mark.parametrize("faults", [False, True])
@pytest.mark.parametrize(
    "name", [*CONFIGS, "recommended, a head jittering 2.2°", "4°", "5° smoothed"]
)
def test_chunks_give_infer_batchs_numbers_bit_for_bit(name: str, faults: bool) -> None:
    cfg = CONFIGS.get(name, CONFIGS["recommended"])
    jitter = {"recommended, a head jittering 2.2°": 2.2, "4°": 4.0}.get(name, 0.0)
    arrays = _arrays(3, faults, jitter, 5.0 if name == "5° smoothed" else 0.0)
    whole = infer_batch(*arrays, config=cfg, engine="compiled")
    if faults:  # the faults are there: rejected samples, and a resync
        assert (whole.status & 56).astype(bool).sum() > 50
        assert stamp_mask(arrays[0], cfg.max_jump_s, cfg.resync_samples)[1].size == 1
    for size in (1, 7, 512, 1000, 4096, len(arrays[0])):
        got = _chunked(cfg, arrays, size)
        for f in BatchEstimate.__dataclass_fields__:
            a, b = getattr(whole, f), getattr(got, f)
            assert a.dtype == b.dtype and a.shape == b.shape, (f, size)
            assert np.array_equal(a, b, equal_nan=True), (name, f, size)


def test_chunks_that_do_not_add_up_to_the_t_column_are_an_error() -> None:
    t, hp, hq, pp, pq = _arrays(1, False)
    with pytest.raises(ValueError, match="chunks hold"):
        list(infer_chunks(InferenceConfig(), t, iter([(hp[:10], hq[:10], pp[:10], pq[:10])])))


@pytest.mark.parametrize("faults", [False, True])
def test_chunks_with_a_gripper_give_infer_batchs_numbers_bit_for_bit(faults: bool) -> None:
    """gaze_gripper's gripper positions, given whole, are sliced with each chunk: the
    numbers of one infer_batch call with ``gripper_pos``, across resyncs too, and not
    those without the gripper."""
    from adaptive_autonomy.quaternion import rotate

    cfg = InferenceConfig.from_dict(
        {**InferenceConfig.preset("recommended").to_dict(), "gaze_gripper": True}
    )
    arrays = _arrays(3, faults)
    t, hp, hq = arrays[:3]
    ok = np.isfinite(hq).all(axis=1) & (np.abs(hq).sum(axis=1) > 0)
    grip = np.full((len(t), 3), np.nan)
    grip[ok] = hp[ok] + 0.6 * rotate(hq[ok], [1.0, 0.0, 0.0])  # on the head's ray
    grip[::97] = np.nan  # now and then not known
    whole = infer_batch(*arrays, config=cfg, engine="compiled", gripper_pos=grip)
    assert not np.array_equal(
        whole.alpha, infer_batch(*arrays, config=cfg, engine="compiled").alpha
    )
    for size in (1, 512, 4096):
        chunks = ((arrays[1][a : a + size], arrays[2][a : a + size], arrays[3][a : a + size],
                   arrays[4][a : a + size]) for a in range(0, len(t), size))  # fmt: skip
        parts = list(infer_chunks(cfg, t, chunks, grip))
        for f in BatchEstimate.__dataclass_fields__:
            got = np.concatenate([getattr(p, f) for p in parts])
            assert np.array_equal(getattr(whole, f), got, equal_nan=True), (f, size)
    with pytest.raises(ValueError, match="gripper_pos has shape"):
        list(infer_chunks(cfg, t, iter([arrays[1:]]), grip[:-1]))
