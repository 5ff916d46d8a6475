"""VIN-NBV: score each candidate by the expected RRI rank the trained View Introspection Network predicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..features import candidate_features
from ..inference import NumpyVIN
from ..model import check_weights
from .base import Scorer

SHIPPED_WEIGHTS = {"default": "vin.safetensors", "realsense": "vin-realsense.safetensors"}
"""The weights nbvplan ships, by the name ``--weights`` takes: ``default`` (fitted on noise-free
views) and ``realsense`` (those four members and two more fitted on views through the RealSense
D435's noise model, for a depth sensor's noisy captures of objects within its range)."""

SENSOR_WEIGHTS = {"realsense": "realsense"}
"""The shipped weights VIN takes when none are named, by the sensor's noise model (``--depth-noise``
of a simulated scene, or the one a frames folder nbvplan wrote records): a model not listed (no
noise, ``kinect``, a real sensor's captures) takes ``default``."""


def default_weights(name: str = "default") -> Path:
    """The shipped weights of ``name`` (:data:`SHIPPED_WEIGHTS`): inside the installed package, or
    ``weights/`` of a source checkout."""
    here = Path(__file__).resolve().parent.parent
    file = SHIPPED_WEIGHTS[name]
    for p in (here / "weights" / file, here.parent.parent / "weights" / file):
        if p.is_file():
            return p
    return here / "weights" / file


def resolve_weights(weights: str | Path | None, depth_noise: str = "none") -> Path:
    """The weights file ``--weights`` names: a path, or where it is no file, a shipped name
    (:data:`SHIPPED_WEIGHTS`); None: the shipped weights for the sensor whose noise model is
    ``depth_noise`` (:data:`SENSOR_WEIGHTS`)."""
    if weights is None:
        return default_weights(SENSOR_WEIGHTS.get(depth_noise, "default"))
    path = Path(weights)
    if not path.exists() and str(weights) in SHIPPED_WEIGHTS:
        return default_weights(str(weights))
    return path


class VINScorer(Scorer):
    """Expected rank of VIN's CORAL output for every candidate (higher: larger predicted improvement).

    ``weights``: a ``.safetensors`` file with its ``.json`` beside it, or a name of
    :data:`SHIPPED_WEIGHTS`; None: the shipped ones for ``depth_noise``, the sensor's noise model
    (:func:`resolve_weights`).
    The features are computed with the compiled kernels and the network runs in NumPy
    (:class:`~nbvplan.inference.NumpyVIN`): a step's few hundred candidates are milliseconds of
    arithmetic, and planning never imports torch. Training runs the same network in torch.
    """

    name = "vin"

    def __init__(self, weights: str | Path | None = None, depth_noise: str = "none") -> None:
        self.weights = resolve_weights(weights, depth_noise)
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
