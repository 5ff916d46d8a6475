"""Scorers: each gives every candidate view a fitness, higher is better, behind one interface.

``SCORERS`` maps the ``--policy`` names to their classes; a plain dict, no registry machinery.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:
    from ..policy import PlanState
    from ..scene import Scene


class Scorer:
    """Base class: ``reset`` once per plan, then ``score`` at every step."""

    name = "scorer"
    needs_ground_truth = False
    """True for scorers that read the ground truth (the oracle): planning needs a mesh then."""

    def reset(self, scene: "Scene", seed: int) -> None:
        """Prepare for a new plan over ``scene`` with ``seed``."""

    def score(self, state: "PlanState") -> np.ndarray:
        """``(C,) float64`` fitness of every candidate (visited ones are ignored by the loop)."""
        raise NotImplementedError


def make_scorer(name: str, **options) -> Scorer:
    """The scorer called ``name`` (one of :data:`POLICIES`); ``options`` go to VIN (``weights``, ``device``, ``mirror``)."""
    from .baselines import RandomScorer, UniformScorer
    from .coverage import CoverageScorer
    from .oracle import OracleScorer
    from .vin import VINScorer

    scorers: dict[str, type[Scorer]] = {
        "vin": VINScorer,
        "coverage": CoverageScorer,
        "random": RandomScorer,
        "uniform": UniformScorer,
        "oracle": OracleScorer,
    }
    cls = scorers.get(name)
    if cls is None:
        raise InputError(f"unknown policy '{name}'; choose one of: {', '.join(POLICIES)}")
    return cls(**options) if name == "vin" else cls()


POLICIES = ("vin", "coverage", "random", "uniform", "oracle")
"""Policy names accepted by ``--policy`` and ``--policies``."""
