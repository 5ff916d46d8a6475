"""Scorers: each gives every candidate view a fitness, higher is better, behind one interface.

``SCORERS`` is the one place a policy is named: ``--policy`` and ``--policies``, their help and
defaults, and the evaluation cache all read it. Adding a policy is one module with a
:class:`Scorer` subclass and one line here.
"""

from __future__ import annotations

from ..errors import InputError
from .base import Scorer
from .baselines import RandomScorer, UniformScorer
from .coverage import CoverageScorer
from .oracle import OracleScorer
from .vin import VINScorer
from .volumetric import VolumetricScorer

SCORERS: dict[str, type[Scorer]] = {
    "vin": VINScorer,
    "coverage": CoverageScorer,
    "volumetric": VolumetricScorer,
    "random": RandomScorer,
    "uniform": UniformScorer,
    "oracle": OracleScorer,
}
"""Policy name -> scorer class, in the order help texts and reports list them."""


def policy_names(ground_truth: bool = True) -> tuple[str, ...]:
    """The policy names, without those that need the ground truth when ``ground_truth`` is False."""
    return tuple(n for n, cls in SCORERS.items() if ground_truth or not cls.needs_ground_truth)


def make_scorer(name: str, **options) -> Scorer:
    """The scorer called ``name`` (a key of :data:`SCORERS`); ``options`` go to its constructor
    (VIN takes ``weights``; a scorer that takes none ignores them)."""
    cls = SCORERS.get(name)
    if cls is None:
        raise InputError(f"unknown policy '{name}'; choose one of: {', '.join(SCORERS)}")
    return cls(**options) if options and cls is VINScorer else cls()


__all__ = ["SCORERS", "Scorer", "make_scorer", "policy_names"]
