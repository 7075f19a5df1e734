from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.operators.latency import LatencyModel


def test_default_has_the_thesis_moments_and_is_never_negative():
    d = LatencyModel().delays(200_000, np.random.default_rng(0))
    assert d.min() >= 0.0
    assert d.mean() == pytest.approx(0.1409, rel=0.01)
    assert d.std() == pytest.approx(0.0702, rel=0.02)


def test_arrivals_keep_the_order_and_follow_the_delay():
    sends = np.arange(1000) / 90.0
    arr = LatencyModel().arrivals(sends, np.random.default_rng(1))
    assert np.all(np.diff(arr) >= 0)
    assert np.all(arr >= sends)
    np.testing.assert_array_equal(
        LatencyModel(0.0, 0.0).arrivals(sends, np.random.default_rng(0)), sends
    )
    np.testing.assert_allclose(
        LatencyModel(0.2, 0.0).arrivals(sends, np.random.default_rng(0)), sends + 0.2
    )


def test_seeded():
    a = LatencyModel().delays(10, np.random.default_rng(5))
    b = LatencyModel().delays(10, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "kwargs", [{"mean_s": -0.1}, {"sd_s": float("nan")}, {"mean_s": 0.0, "sd_s": 0.1}]
)
def test_bad_parameters(kwargs):
    with pytest.raises(ConfigError):
        LatencyModel(**kwargs)
