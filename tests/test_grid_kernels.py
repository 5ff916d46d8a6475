"""The grid and image kernels that stand in for SciPy's ndimage in ``next``: equal to it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from nbvplan.capture.noise import edge_mask
from nbvplan.grid_kernels import label_components, window_max, window_min
from nbvplan.occupancy import STRICT_SHARE, window_count


@pytest.mark.parametrize("shape,share", [((6, 7, 5), 0.3), ((30, 20, 10), 0.25), ((1, 1, 1), 1.0), ((40, 1, 3), 0.5), ((12, 13, 14), 0.05)])
def test_components_are_numbered_as_ndimage_numbers_them(shape, share):
    mask = np.random.default_rng(len(shape) * 7 + shape[0]).random(shape) < share
    got, n = label_components(mask)
    want, m = ndimage.label(mask, structure=np.ones((3, 3, 3), dtype=bool))
    assert n == m and (got == want).all()


@pytest.mark.parametrize("radius", [1, 2, 5, 16, 45, 200])
def test_window_minima_and_maxima_are_ndimages_to_the_bit(radius):
    rng = np.random.default_rng(radius)
    img = (rng.random((48, 64)) * 5.0).astype(np.float32)
    img[rng.random(img.shape) < 0.1] = np.inf
    img[rng.random(img.shape) < 0.1] = 0.0
    size = 2 * radius + 1
    for cval in (0.0, np.inf):
        assert np.array_equal(window_min(img, radius, cval), ndimage.minimum_filter(img, size=size, mode="constant", cval=cval))
        assert np.array_equal(window_max(img, radius, cval), ndimage.maximum_filter(img, size=size, mode="constant", cval=cval))


@pytest.mark.parametrize("share", [0.3, 0.5, 0.8])
def test_the_strict_rules_share_of_returns_is_the_uniform_filters(share):
    valid = np.random.default_rng(int(share * 10)).random((40, 56)) < share
    for radius in (1, 2, 3, 8, 22, 64):
        size = 2 * radius + 1
        count = window_count(valid, radius)
        assert np.allclose(count, ndimage.uniform_filter(valid.astype(np.float64), size=size, mode="constant") * size * size)
        mean = ndimage.uniform_filter(valid.astype(np.float32), size=size, mode="constant")
        assert np.array_equal(count >= STRICT_SHARE * size * size, mean >= STRICT_SHARE)


def test_depth_edges_grow_as_ndimages_dilation_grows_them():
    rng = np.random.default_rng(3)
    depth = (rng.random((30, 40)) + 1.0).astype(np.float32)
    depth[rng.random(depth.shape) < 0.05] = 0.0
    one = edge_mask(depth, 0.05, 1)
    for width in (2, 3, 5):
        assert np.array_equal(edge_mask(depth, 0.05, width), ndimage.binary_dilation(one, iterations=width - 1) & (depth > 0))
