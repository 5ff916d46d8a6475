"""Exact nearest-neighbour distances with Open3D's KD-tree (nanoflann, multi-threaded)."""

from __future__ import annotations

import numpy as np

from ._open3d import import_open3d


class PointIndex:
    """A KD-tree over ``points`` ``(N, 3) float64`` answering exact nearest-neighbour distances.

    Open3D's ``NearestNeighborSearch`` is several times faster than SciPy's ``cKDTree`` on the
    far queries that dominate completeness (ground truth far from a single view's points).
    """

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self._nns = None
        if len(self.points):
            o3d = import_open3d()
            self._o3d = o3d
            self._nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(self.points))
            self._nns.knn_index()

    def __len__(self) -> int:
        return len(self.points)

    def distances(self, queries: np.ndarray) -> np.ndarray:
        """``(Q,) float64`` Euclidean distance from each of ``queries`` ``(Q, 3)`` to its nearest point
        (inf when the index is empty)."""
        queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        if self._nns is None:
            return np.full(len(queries), np.inf)
        if len(queries) == 0:
            return np.empty(0)
        _, d2 = self._nns.knn_search(self._o3d.core.Tensor(queries), 1)
        return np.sqrt(d2.numpy()[:, 0])
