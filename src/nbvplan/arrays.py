"""Array helpers: what NumPy does slowly on the ``(N, 3)`` point arrays the pipeline passes around."""

from __future__ import annotations

import numpy as np


def bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D,), (D,)``: the least and the greatest value of each column of ``points`` ``(N, D)``
    (``N >= 1``), in its dtype: ``points.min(axis=0)`` and ``points.max(axis=0)`` to the bit, about
    8x faster on 1.5 million points (NumPy reduces a row-major ``(N, 3)`` array along its first
    axis row by row; one column at a time is a plain strided reduction)."""
    p = np.asarray(points)
    if p.ndim != 2:
        raise ValueError(f"bounds needs an (N, D) array, got shape {p.shape}")
    lo = np.array([p[:, i].min() for i in range(p.shape[1])], dtype=p.dtype)
    hi = np.array([p[:, i].max() for i in range(p.shape[1])], dtype=p.dtype)
    return lo, hi


def unique_inverse(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U,), (N,) int64, (U,) int64``: the sorted distinct values of ``keys`` ``(N,)`` (integers),
    the index into them of each key, and how often each occurs: ``np.unique(keys,
    return_inverse=True, return_counts=True)`` to the bit, 2 to 3 times faster on voxel keys.

    NumPy's stable sort of integers finds the runs the keys already come in (a depth image's
    pixels row by row, views that are each sorted); ``np.unique`` sorts them from scratch."""
    keys = np.asarray(keys).reshape(-1)
    if len(keys) == 0:
        return keys.copy(), np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    order = np.argsort(keys, kind="stable")
    ordered = keys[order]
    first = np.empty(len(keys), dtype=bool)
    first[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(first) - 1
    starts = np.flatnonzero(first)
    return ordered[starts], inverse, np.diff(np.append(starts, len(keys)))
