"""Cov-NBV, the paper's eq. 7: W x H minus the pixels the current reconstruction covers."""

from __future__ import annotations

import numpy as np

from . import Scorer
from .raster import coverage_counts


class CoverageScorer(Scorer):
    """Score = number of empty pixels when the reconstruction is splatted into the candidate view.

    Faithful to eq. 7, background pixels count as empty too, so far views of a small object, and
    views that look past it, score high; the README discusses where this falls behind.
    """

    name = "coverage"

    def __init__(self, device=None) -> None:
        self.device = device

    def score(self, state) -> np.ndarray:
        scene = state.scene
        k = scene.candidates.intrinsics
        covered = coverage_counts(state.recon.points, scene.voxel_size, scene.candidates.poses, k, self.device)
        return (k.width * k.height - covered).astype(np.float64)
