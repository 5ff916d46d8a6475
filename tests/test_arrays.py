"""Array helpers: the same results as NumPy's own reductions and set routines."""

import numpy as np
import pytest

from nbvplan.arrays import bounds, unique_inverse


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.int64])
def test_bounds_are_numpys_min_and_max_along_the_first_axis(dtype):
    rng = np.random.default_rng(0)
    for n in (1, 7, 10_000):
        p = (rng.normal(size=(n, 3)) * 100).astype(dtype)
        lo, hi = bounds(p)
        assert lo.dtype == p.dtype and np.array_equal(lo, p.min(axis=0)) and np.array_equal(hi, p.max(axis=0))
    p = np.array([[0.0, np.nan, 1.0], [2.0, 3.0, -1.0]])
    lo, hi = bounds(p)
    assert np.array_equal(lo, p.min(axis=0), equal_nan=True) and np.array_equal(hi, p.max(axis=0), equal_nan=True)
    with pytest.raises(ValueError):
        bounds(np.zeros((0, 3)))


def test_unique_inverse_is_numpys_unique_with_inverse_and_counts():
    rng = np.random.default_rng(1)
    runs = np.concatenate([np.sort(rng.integers(0, 500, 300)) for _ in range(5)])  # sorted runs, as views' keys
    for keys in (rng.integers(-(1 << 62), 1 << 62, 1000), rng.integers(0, 30, 1000), runs, np.array([7]), np.full(9, 3)):
        want = np.unique(keys, return_inverse=True, return_counts=True)
        got = unique_inverse(keys)
        for w, g in zip(want, got):
            assert g.dtype == np.int64 and np.array_equal(w.reshape(-1), g)
        assert np.array_equal(got[0][got[1]], keys)
    uniq, inv, count = unique_inverse(np.empty(0, dtype=np.int64))
    assert uniq.shape == inv.shape == count.shape == (0,)
