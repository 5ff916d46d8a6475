"""Exact nearest-neighbour distances with Open3D's KD-tree (nanoflann, multi-threaded).

Queries go to the tree in Morton (Z-curve) order, so that consecutive queries walk the same
branches and stay in cache; the answers come back in the caller's order. Each query's answer
does not depend on the others, so the distances are bit for bit those of the unordered queries
(a test checks this); only the time changes (``python benchmarks/bench_neighbours.py``).
"""

from __future__ import annotations

import numpy as np

from .arrays import bounds
from .open3d_loader import import_open3d

BOUND_BINS = 16
"""Groups :class:`BoundedQueries` splits its queries into by their bounds (one tree search each,
pruned at the group's largest bound; a round number, not tuned)."""

SORT_MIN = 4096
"""Fewest queries of an array that are put in Morton order first (a round threshold, not tuned:
few queries gain little from the ordering)."""


def _spread_bits(x: np.ndarray) -> np.ndarray:
    """``(N,) int64`` the low 10 bits of ``x`` ``(N,) int64`` spread to every third bit."""
    x = x & 0x3FF
    x = (x | (x << 16)) & 0x30000FF
    x = (x | (x << 8)) & 0x300F00F
    x = (x | (x << 4)) & 0x30C30C3
    return (x | (x << 2)) & 0x9249249


def morton_order(points: np.ndarray) -> np.ndarray:
    """``(N,) int64`` permutation that puts ``points`` ``(N, 3)`` in Morton order of a 1024^3 grid
    over their bounding box (ties keep their input order)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.empty(0, dtype=np.int64)
    lo, hi = bounds(points)
    span = float((hi - lo).max())
    cell = np.zeros(points.shape, dtype=np.int64) if span <= 0 or not np.isfinite(span) else np.minimum((points - lo) * (1024.0 / span), 1023).astype(np.int64)
    code = _spread_bits(cell[:, 0]) | (_spread_bits(cell[:, 1]) << 1) | (_spread_bits(cell[:, 2]) << 2)
    return np.argsort(code, kind="stable")


class QuerySet:
    """Query points ``(Q, 3) float64`` prepared once for many trees: their Morton order and the
    reordered copy (e.g. the ground truth, queried against every candidate's points)."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.order = morton_order(self.points)
        self._sorted = None

    def __len__(self) -> int:
        return len(self.points)

    def sorted_tensor(self, o3d):
        """The points in Morton order as an Open3D tensor (made on first use)."""
        if self._sorted is None:
            self._sorted = o3d.core.Tensor(np.ascontiguousarray(self.points[self.order]))
        return self._sorted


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

    def distances(self, queries: "np.ndarray | QuerySet", sort: bool = True) -> np.ndarray:
        """``(Q,) float64`` Euclidean distance from each of ``queries`` ``(Q, 3)`` (an array, or a
        :class:`QuerySet` to reuse its order) to its nearest point (inf when the index is empty).

        An array of at least :data:`SORT_MIN` queries is put in Morton order here first;
        ``sort=False`` queries an array in its own order (the baseline the benchmark compares
        with). The result is the same either way.
        """
        if isinstance(queries, QuerySet):
            prepared, points = queries, queries.points
        else:
            prepared, points = None, np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        n = len(points)
        if self._nns is None:
            return np.full(n, np.inf)
        if n == 0:
            return np.empty(0)
        if prepared is None and sort and n >= SORT_MIN:
            prepared = QuerySet(points)
        if prepared is None:
            _, d2 = self._nns.knn_search(self._o3d.core.Tensor(np.ascontiguousarray(points)), 1)
            return np.sqrt(d2.numpy()[:, 0])
        _, d2 = self._nns.knn_search(prepared.sorted_tensor(self._o3d), 1)
        out = np.empty(n)
        out[prepared.order] = np.sqrt(d2.numpy()[:, 0])
        return out


class BoundedQueries:
    """Query points ``(Q, 3) float64`` that only need the distances below their bounds ``(Q,)
    float64`` (e.g. the ground truth's distance to the reconstruction so far: a view's points
    farther than that do not change the completeness), prepared once for many point sets.

    The queries are split into :data:`BOUND_BINS` groups by bound, each in Morton order, and each
    group is searched with pykdtree's ``distance_upper_bound`` at its largest bound, which prunes
    the far branches that dominate an unbounded search. Distances below a query's bound are
    exact, bit for bit those of :class:`PointIndex` (a test checks this); so
    ``min(b, distances(P))`` is ``min(b, PointIndex(P).distances(Q))`` for any ``b <= bounds``.
    """

    def __init__(self, points: np.ndarray, bounds: np.ndarray, bins: int = BOUND_BINS) -> None:
        self.points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.bounds = np.asarray(bounds, dtype=np.float64).reshape(-1).copy()
        if len(self.bounds) != len(self.points):
            raise ValueError(f"{len(self.bounds)} bounds for {len(self.points)} queries")
        self._groups = []
        for part in np.array_split(np.argsort(self.bounds, kind="stable"), max(1, min(bins, len(self.points)))):
            part = np.sort(part)
            idx = part[morton_order(self.points[part])]
            top = float(self.bounds[idx].max())
            self._groups.append((idx, np.ascontiguousarray(self.points[idx]), top if np.isfinite(top) else None))

    def __len__(self) -> int:
        return len(self.points)

    def distances(self, points: np.ndarray) -> np.ndarray:
        """``(Q,) float64`` distance from each query to the nearest of ``points`` ``(N, 3)``:
        exact where it is below the query's bound, exact or inf elsewhere (inf for no points)."""
        from pykdtree.kdtree import KDTree  # a k-d tree that imports in milliseconds

        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(self.points), np.inf)
        if len(points) == 0:
            return out
        tree = KDTree(points)
        for idx, queries, bound in self._groups:
            d2, _ = tree.query(queries, k=1, distance_upper_bound=bound, sqr_dists=True)
            out[idx] = np.sqrt(d2)
        return out
