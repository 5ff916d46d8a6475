"""VIN-NBV: score each candidate by the expected RRI rank the trained View Introspection Network predicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import Scorer


def default_weights() -> Path:
    """The shipped weights: inside the installed package, or ``weights/`` of a source checkout."""
    here = Path(__file__).resolve().parent.parent
    for p in (here / "weights" / "vin.safetensors", here.parent.parent / "weights" / "vin.safetensors"):
        if p.is_file():
            return p
    return here / "weights" / "vin.safetensors"


class VINScorer(Scorer):
    """Expected rank of VIN's CORAL output for every candidate (higher: larger predicted improvement).

    ``mirror``: score each view as the mean over it and its mirror image (``--vin-mirror``; see
    :func:`nbvplan.model.score_features`); off, one pass as the paper.
    """

    name = "vin"

    def __init__(self, weights: str | Path | None = None, device=None, mirror: bool = False) -> None:
        from ..model import load_weights
        from .raster import default_device

        self.device = device or default_device()
        self.weights = Path(weights) if weights is not None else default_weights()
        self.bundle = load_weights(self.weights, self.device)
        self.mirror = mirror

    def score(self, state) -> np.ndarray:
        from ..model import score_features
        from ..training import candidate_features

        feats = candidate_features(state, self.bundle.features, self.device)
        return score_features(self.bundle, feats.grid, feats.empty, feats.base, self.device, self.mirror, feats.pose)
