"""Big zero arrays that stay unresident until written (the occupancy grid's)."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest

from explorl.core.memory import LAZY_ZEROS_MIN_BYTES, lazy_zeros


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 1e6


def test_lazy_zeros_are_zeros_of_the_shape_and_dtype() -> None:
    for shape, dtype in [((3, 4), np.float64), ((700, 900), np.int64), ((1000, 600), np.int32)]:
        a = lazy_zeros(shape, dtype)
        assert a.shape == shape and a.dtype == dtype and not a.any()
        a[1, 2] = 7
        assert a[1, 2] == 7 and a.sum() == 7
        b = pickle.loads(pickle.dumps(a))
        assert np.array_equal(a, b)
    assert lazy_zeros((10,), np.int8).nbytes < LAZY_ZEROS_MIN_BYTES  # small: a plain np.zeros


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/statm")
def test_lazy_zeros_cost_only_the_pages_written() -> None:
    before = _rss_mb()
    a = lazy_zeros((4000, 4000), np.float64)  # 128 MB
    a[2000, :] = 1.0  # one row: 32 KB
    assert _rss_mb() - before < 16
    assert a.sum() == 4000
