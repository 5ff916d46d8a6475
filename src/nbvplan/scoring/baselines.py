"""The paper's simple baselines: random hemisphere and uniform hemisphere."""

from __future__ import annotations

import numpy as np

from .base import Scorer


class RandomScorer(Scorer):
    """Random hemisphere: a seeded random unvisited candidate at each step."""

    name = "random"

    def reset(self, scene, seed: int) -> None:
        # A stream of its own, so the base views (seeded by ``seed`` alone) are shared with other policies.
        self.rng = np.random.default_rng([seed, 0x5EED])

    def score(self, state) -> np.ndarray:
        return self.rng.random(len(state.scene.candidates))


class UniformScorer(Scorer):
    """Uniform hemisphere: farthest-point order, the candidate farthest from every captured view.

    The order spreads views evenly over the shells whatever the base views were; it is fixed by the
    candidate set and the base views alone (no randomness, no look at the reconstruction).
    """

    name = "uniform"

    def score(self, state) -> np.ndarray:
        pos = state.scene.candidates.positions
        seen = state.captured_positions
        d = np.linalg.norm(pos[:, None, :] - seen[None, :, :], axis=2)
        return d.min(axis=1)
