"""VIN-NBV: score each candidate by the expected RRI rank the trained View Introspection Network predicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..features import candidate_features
from ..inference import NumpyVIN
from ..model import check_weights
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

    ``weights``: a ``.safetensors`` file with its ``.json`` beside it (default: the shipped ones).
    The features are computed with the compiled kernels and the network runs in NumPy
    (:class:`~nbvplan.inference.NumpyVIN`): a step's few hundred candidates are milliseconds of
    arithmetic, and planning never imports torch. Training runs the same network in torch.
    """

    name = "vin"

    def __init__(self, weights: str | Path | None = None) -> None:
        self.weights = Path(weights) if weights is not None else default_weights()
        check_weights(self.weights)  # a missing or mismatched file is refused here, before any heavy work
        self._bundle = None

    @property
    def bundle(self) -> NumpyVIN:
        """The network, loaded on first use."""
        if self._bundle is None:
            self._bundle = NumpyVIN(self.weights)
        return self._bundle

    def score(self, state) -> np.ndarray:
        feats = candidate_features(state, self.bundle.features)
        return self.bundle.expected_rank(feats.grid, feats.empty, feats.base)
