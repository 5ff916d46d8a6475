"""Array helpers: the same results as NumPy's own reductions."""

import numpy as np
import pytest

from nbvplan.arrays import bounds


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
