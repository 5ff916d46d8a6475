"""Cov-NBV, the paper's eq. 7: W x H minus the pixels the current reconstruction covers."""

from __future__ import annotations

import numpy as np

from ..raster import coverage_counts
from .base import Scorer


class CoverageScorer(Scorer):
    """Score = number of empty pixels when the reconstruction is splatted into the candidate view.

    The splat is of the planning cloud (``state.score_recon``, voxel ``scene.score_voxel_size``).

    Faithful to eq. 7, background pixels count as empty too, so far views of a small object, and
    views that look past it, score high; the README discusses where this falls behind.
    """

    name = "coverage"

    def score(self, state) -> np.ndarray:
        scene = state.scene
        k = scene.candidates.intrinsics
        covered = coverage_counts(state.score_recon.points, scene.score_voxel_size, scene.candidates.poses, k)
        return (k.width * k.height - covered).astype(np.float64)
