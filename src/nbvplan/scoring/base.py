"""The interface every scorer implements."""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from ..state import PlanState


class Scorer:
    """Base class: ``reset`` once per plan, then ``score`` at every step."""

    name = "scorer"
    needs_ground_truth = False
    """True for scorers that read the ground truth (the oracle): planning needs a mesh then."""
    needs_occupancy = False
    """True for scorers that read ``state.occupancy`` (the volumetric one): plans keep the map then."""

    def reset(self, scene: Scene, seed: int) -> None:
        """Prepare for a new plan over ``scene`` with ``seed``."""

    def score(self, state: PlanState) -> np.ndarray:
        """``(C,) float64`` fitness of every candidate (visited ones are ignored by the loop)."""
        raise NotImplementedError
