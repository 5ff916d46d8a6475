"""VIN-NBV: score each candidate by the expected RRI rank the trained View Introspection Network predicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..features import candidate_features
from ..model import check_weights, default_device, load_weights, score_features
from .base import Scorer


def default_weights() -> Path:
    """The shipped weights: inside the installed package, or ``weights/`` of a source checkout."""
    here = Path(__file__).resolve().parent.parent
    for p in (here / "weights" / "vin.safetensors", here.parent.parent / "weights" / "vin.safetensors"):
        if p.is_file():
            return p
    return here / "weights" / "vin.safetensors"


class VINScorer(Scorer):
    """Expected rank of VIN's CORAL output for every candidate (higher: larger predicted improvement).

    ``weights``: a ``.safetensors`` file with its ``.json`` beside it (default: the shipped ones);
    ``device``: where the network runs (default: CUDA when torch sees it); the features are computed on the CPU.
    """

    name = "vin"

    def __init__(self, weights: str | Path | None = None, device=None) -> None:
        self.weights = Path(weights) if weights is not None else default_weights()
        check_weights(self.weights)  # a missing or mismatched file is refused here, before torch is imported
        self._device = device
        self._bundle = None

    @property
    def device(self):
        """Where the network runs (CUDA when torch sees it, unless given)."""
        if self._device is None:
            self._device = default_device()
        return self._device

    @property
    def bundle(self):
        """The network, loaded (with torch) on first use."""
        if self._bundle is None:
            self._bundle = load_weights(self.weights, self.device)
        return self._bundle

    def score(self, state) -> np.ndarray:
        feats = candidate_features(state, self.bundle.features)
        return score_features(self.bundle, feats.grid, feats.empty, feats.base, self.device)
