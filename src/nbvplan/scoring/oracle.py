"""Oracle-NBV: the true Relative Reconstruction Improvement of every candidate (paper eq. 2).

RRI(q) = (CD(R) - CD(R + q)) / CD(R), with CD the Chamfer distance to the ground truth.

The fast path is exact. Reconstruction points are fixed voxel centres, so fusing candidate ``q``
adds the voxels of ``q`` that are not yet occupied and leaves the others where they are. Hence,
with per-candidate arrays cached once per mesh (each voxel's distance to the GT, and each GT
point's distance to the candidate's voxels):

- accuracy(R + q) = (sum_R + sum of the new voxels' distances) / (|R| + number of new voxels);
- completeness(R + q) = mean over GT of min(current distance, distance to q's voxels).

That replaces 120 fusions and 120 KD-tree Chamfer computations per step with a few array passes.
:func:`naive_rri` is the slow reference the tests compare it with.
"""

from __future__ import annotations

import numpy as np

from ..metrics import cloud_metrics
from . import Scorer


def _rri(cd_base: float, cd_new: np.ndarray) -> np.ndarray:
    if not np.isfinite(cd_base):
        return np.where(np.isfinite(cd_new), 1.0, 0.0)
    if cd_base <= 0:
        return np.zeros_like(cd_new)
    return (cd_base - cd_new) / cd_base


class OracleScorer(Scorer):
    """Exact RRI of every candidate from cached per-view arrays."""

    name = "oracle"
    needs_ground_truth = True

    def reset(self, scene, seed: int) -> None:
        self.scene = scene
        n = len(scene.candidates)
        obs = scene.observations()
        self.keys = np.concatenate([o.keys for o in obs])
        self.segment = np.concatenate([np.full(len(o), i, dtype=np.int64) for i, o in enumerate(obs)])
        self.acc = np.concatenate([scene.acc_distances(i) for i in range(n)])
        self.comp = np.stack([scene.comp_distances(i) for i in range(n)])  # CxG
        self.tau = scene.tau

    def score(self, state) -> np.ndarray:
        return self.rri(state)

    def rri(self, state) -> np.ndarray:
        """``(C,) float64`` exact RRI of each candidate given the current state."""
        n = len(self.scene.candidates)
        tracker = state.tracker
        rk = state.recon.keys
        pos = np.searchsorted(rk, self.keys)
        present = pos < len(rk)
        present[present] = rk[pos[present]] == self.keys[present]
        new = ~present
        add_sum = np.bincount(self.segment, weights=np.where(new, self.acc, 0.0), minlength=n)
        add_count = np.bincount(self.segment, weights=new, minlength=n)
        count = tracker.count + add_count
        with np.errstate(invalid="ignore", divide="ignore"):
            accuracy = (tracker.acc_sum + add_sum) / count
        completeness = np.minimum(tracker.comp[None, :], self.comp).mean(axis=1)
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
