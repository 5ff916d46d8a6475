"""Oracle-NBV: the true Relative Reconstruction Improvement of every candidate (paper eq. 2).

RRI(q) = (CD(R) - CD(R + q)) / CD(R), with CD the Chamfer distance to the ground truth.

The fast path is exact. Reconstruction points are fixed voxel centres, so fusing candidate ``q``
adds the voxels of ``q`` that are not yet occupied and leaves the others where they are. Hence,
with per-candidate arrays cached once per mesh (each voxel's distance to the GT, and each GT
point's distance to the candidate's voxels):

- accuracy(R + q) = (sum_R + sum of the new voxels' distances) / (|R| + number of new voxels);
- completeness(R + q) = mean over GT of min(current distance, distance to q's voxels).

That replaces 120 fusions and 120 KD-tree Chamfer computations per step with a few array passes.
The per-candidate completeness rows are computed at the first step, and only below each GT
point's current distance (the reconstruction only grows, so a farther view point never matters):
a bounded search (:class:`~nbvplan.neighbours.BoundedQueries`), 1.2 to 3.6 times faster than the
full one on real meshes (``benchmarks/bench_oracle.py``) and the same RRI bit for bit.
:func:`naive_rri` is the slow reference the tests compare it with.
"""

from __future__ import annotations

import numpy as np

from ..arrays import unique_inverse
from ..metrics import cloud_metrics, nearest_distances
from ..neighbours import BoundedQueries
from .base import Scorer


def _rri(cd_base: float, cd_new: np.ndarray) -> np.ndarray:
    if not np.isfinite(cd_base):
        return np.where(np.isfinite(cd_new), 1.0, 0.0)
    if cd_base <= 0:
        return np.zeros_like(cd_new)
    return (cd_base - cd_new) / cd_base


ROWS_AT_ONCE = 4
"""Completeness rows :func:`_completeness` reduces at a time (a round number, not tuned)."""


def _completeness(current: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``(C,) float64`` mean over GT points of ``min(current, rows[c])`` for each row of ``rows``
    ``(C, G)``, ``current`` ``(G,)``: ``np.minimum(current, rows).mean(axis=1)`` to the bit (each
    row is summed alone either way), a few rows at a time so that no ``(C, G)`` temporary is made:
    7x faster on 120 x 150k."""
    out = np.empty(len(rows))
    buf = np.empty((min(ROWS_AT_ONCE, len(rows)), rows.shape[1]))
    for start in range(0, len(rows), ROWS_AT_ONCE):
        part = rows[start:start + ROWS_AT_ONCE]
        out[start:start + len(part)] = np.minimum(current[None, :], part, out=buf[: len(part)]).mean(axis=1)
    return out


class OracleScorer(Scorer):
    """Exact RRI of every candidate from cached per-view arrays."""

    name = "oracle"
    needs_ground_truth = True
    bounded = True
    """Search the completeness rows only below the current distances; ``False`` searches each in
    full (one unbounded KD-tree query of all GT points per view, as before), the reference the
    tests and ``benchmarks/bench_oracle.py`` compare with (the same RRI bit for bit)."""

    def reset(self, scene, seed: int) -> None:
        self.scene = scene
        n = len(scene.candidates)
        obs = scene.observations()
        keys = np.concatenate([o.keys for o in obs])
        segment = np.concatenate([np.full(len(o), i, dtype=np.int64) for i, o in enumerate(obs)])
        # The union of all candidates' voxels; a voxel's GT distance is the same in every view, so
        # it is computed once per voxel (a voxel is seen by many views), not once per view: each
        # point's distance does not depend on the others queried with it, so these are the values
        # scene.acc_distances gives view by view, bit for bit (a test checks this).
        self.union, inv, _ = unique_inverse(keys)
        self.acc_u = scene.gt.accuracy_distances(scene.grid.centers(self.union))
        acc = self.acc_u[inv]
        # Voxel -> candidates that see it (CSR), to update the per-candidate sums incrementally.
        order = np.argsort(inv, kind="stable")
        self.vc_cand = segment[order]
        self.vc_ptr = np.concatenate([[0], np.cumsum(np.bincount(inv, minlength=len(self.union)))])
        self.total_sum = np.bincount(segment, weights=acc, minlength=n)
        self.total_cnt = np.bincount(segment, minlength=n).astype(np.float64)
        self.comp = None  # (C, G), made at the first step, below the GT distances of that state
        self._bound = None  # (G,) the distances self.comp was searched below
        self._sync(np.zeros(len(self.union), dtype=bool), fresh=True)

    def _completeness_rows(self, current: np.ndarray) -> np.ndarray:
        """``(C, G) float64``: each candidate's distance from each GT point, exact wherever it is
        below ``current`` ``(G,)`` (the reconstruction's distances now), exact or inf elsewhere;
        recomputed for a state whose distances exceed those it was made for."""
        if self.comp is None or np.any(current > self._bound):
            scene = self.scene
            bound = current if self.bounded else np.full(len(scene.gt), np.inf)
            queries = BoundedQueries(scene.gt.points, bound) if self.bounded else None
            self.comp = np.empty((len(scene.candidates), len(scene.gt)))  # filled row by row (no stacked copy)
            for i in range(len(scene.candidates)):
                centers = scene.observation(i).centers
                self.comp[i] = queries.distances(centers) if self.bounded else nearest_distances(centers, scene.gt.queries)
            self._bound = bound.copy()
        return self.comp

    def _sync(self, occupied: np.ndarray, fresh: bool = False) -> None:
        """Bring the not-yet-occupied sums of every candidate up to ``occupied`` ``(U,) bool``."""
        if fresh or np.any(self.occ & ~occupied):  # not a continuation of the last state: start over
            self.occ = np.zeros(len(self.union), dtype=bool)
            self.rem_sum = self.total_sum.copy()
            self.rem_cnt = self.total_cnt.copy()
        newly = np.flatnonzero(occupied & ~self.occ)
        if len(newly):
            starts, lengths = self.vc_ptr[newly], self.vc_ptr[newly + 1] - self.vc_ptr[newly]
            offsets = np.repeat(starts - np.cumsum(lengths) + lengths, lengths) + np.arange(int(lengths.sum()))
            cands = self.vc_cand[offsets]
            n = len(self.total_sum)
            self.rem_sum -= np.bincount(cands, weights=np.repeat(self.acc_u[newly], lengths), minlength=n)
            self.rem_cnt -= np.bincount(cands, minlength=n)
        self.occ = occupied.copy()

    def score(self, state) -> np.ndarray:
        return self.rri(state)

    def rri(self, state) -> np.ndarray:
        """``(C,) float64`` exact RRI of each candidate given the current state."""
        tracker = state.tracker
        rk = state.recon.keys
        pos = np.searchsorted(self.union, rk)
        inside = pos < len(self.union)
        inside[inside] = self.union[pos[inside]] == rk[inside]
        occupied = np.zeros(len(self.union), dtype=bool)
        occupied[pos[inside]] = True
        self._sync(occupied)
        count = tracker.count + self.rem_cnt
        with np.errstate(invalid="ignore", divide="ignore"):
            accuracy = (tracker.acc_sum + self.rem_sum) / count
        completeness = _completeness(tracker.comp, self._completeness_rows(tracker.comp))
        cd_new = np.where(count > 0, 0.5 * (accuracy + completeness), np.inf)
        return _rri(tracker.metrics().chamfer, cd_new)


def naive_rri(state, candidates=None) -> np.ndarray:
    """Reference RRI: fuse each candidate into a copy of the reconstruction and recompute Chamfer.

    Parameters
    ----------
    state : PlanState
        The current plan state.
    candidates : sequence of int, optional
        Which candidates to evaluate (default all); others get nan.
    """
    scene = state.scene
    n = len(scene.candidates)
    cd_base = cloud_metrics(state.recon.points, scene.gt, scene.tau).chamfer
    out = np.full(n, np.nan)
    for c in range(n) if candidates is None else candidates:
        recon = state.recon.copy()
        recon.fuse(scene.observation(c))
        out[c] = _rri(cd_base, np.array([cloud_metrics(recon.points, scene.gt, scene.tau).chamfer]))[0]
    return out
