"""The greedy next-best-view loop (the paper's Algorithm 1), for any scorer."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError, PlanningError
from .metrics import ChamferTracker, Metrics
from .reconstruction import Reconstruction
from .scene import Scene
from .scoring import Scorer


@dataclass
class PlanState:
    """What a scorer may read at one step. Scorers must not modify it."""

    scene: Scene
    """The mesh, candidates and caches."""
    recon: Reconstruction
    """The reconstruction fused from the captured views so far."""
    visited: np.ndarray
    """(C,) bool: candidates already captured."""
    order: list[int]
    """Captured candidate indices in capture order (base views first)."""
    tracker: ChamferTracker
    """Current metrics state (only the oracle may use it: it reads the ground truth)."""

    @property
    def position(self) -> np.ndarray:
        """(3,) float64 current camera position (the last capture), metres."""
        return self.scene.candidates.positions[self.order[-1]]


@dataclass
class Step:
    """One captured view of a plan."""

    step: int
    """Number of views captured once this one is in (1-based; base views are steps 1 and 2)."""
    candidate: int
    """Index of the chosen candidate."""
    kind: str
    """``"base"`` or ``"nbv"``."""
    score: float | None
    """The scorer's value for the chosen view (None for base views)."""
    travel: float
    """Cumulative straight-line travel from the first view, metres."""
    metrics: Metrics
    """Reconstruction quality after fusing this view."""
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds spent scoring, capturing and fusing, and on metrics."""


@dataclass
class PlanResult:
    """The outcome of one plan."""

    policy: str
    seed: int
    steps: list[Step]
    recon: Reconstruction
    stop_reason: str
    setup_seconds: float = 0.0


def check_max_views(max_views: int, candidates: int) -> None:
    """Refuse a view count the candidate set cannot give."""
    if not 2 <= max_views <= candidates:
        raise InputError(f"--max-views {max_views} is out of range; give 2 to {candidates} (the number of candidates)")


def base_views(scene: Scene, seed: int) -> tuple[int, int]:
    """The paper's start: a seeded random candidate, then the candidate nearest to it."""
    rng = np.random.default_rng(seed)
    first = int(rng.integers(len(scene.candidates)))
    d = np.linalg.norm(scene.candidates.positions - scene.candidates.positions[first], axis=1)
    d[first] = np.inf
    return first, int(np.argmin(d))


def plan(
    scene: Scene,
    scorer: Scorer,
    max_views: int,
    seed: int = 0,
    on_step: Callable[[Step], None] | None = None,
    track_metrics: bool = True,
) -> PlanResult:
    """Capture two base views, then greedily the best-scored unvisited candidate, up to ``max_views``.

    Parameters
    ----------
    scene : Scene
        The prepared mesh and candidates.
    scorer : Scorer
        Gives each candidate a score, higher is better; ties go to the lowest index.
    max_views : int
        Total views including the two base views, 2..len(candidates).
    seed : int
        Seeds the base views and any randomness of the scorer.
    on_step : callable, optional
        Called with each :class:`Step` as it completes (for progress displays).
    track_metrics : bool
        Compute ground-truth metrics per step (needs a mesh; the oracle always does).
    """
    n = len(scene.candidates)
    check_max_views(max_views, n)
    t0 = time.perf_counter()
    recon = Reconstruction(scene.grid)
    tracker = ChamferTracker(scene.gt, scene.tau) if track_metrics or scorer.needs_ground_truth else None
    state = PlanState(scene, recon, np.zeros(n, dtype=bool), [], tracker)  # type: ignore[arg-type]
    scorer.reset(scene, seed)
    setup = time.perf_counter() - t0
    steps: list[Step] = []
    travel = 0.0

    def capture(index: int, kind: str, score: float | None, score_s: float) -> None:
        nonlocal travel
        t = time.perf_counter()
        if state.order:
            travel += float(np.linalg.norm(scene.candidates.positions[index] - state.position))
        obs = scene.observation(index)
        new = recon.fuse(obs)
        state.visited[index] = True
        state.order.append(index)
        t_fuse = time.perf_counter() - t
        t = time.perf_counter()
        if tracker is not None:
            tracker.add(scene.acc_distances(index)[new], scene.comp_distances(index))
            metrics = tracker.metrics()
        else:
            metrics = Metrics(len(recon), *([float("nan")] * 7))
        step = Step(
            len(state.order), index, kind, score, travel, metrics,
            {"score": score_s, "capture": t_fuse, "metrics": time.perf_counter() - t},
        )
        steps.append(step)
        if on_step is not None:
            on_step(step)

    for b in base_views(scene, seed):
        capture(b, "base", None, 0.0)
    if len(recon) == 0:
        raise PlanningError("the base views saw nothing of the mesh; check the candidate poses")
    while len(state.order) < max_views:
        t = time.perf_counter()
        scores = np.asarray(scorer.score(state), dtype=np.float64)
        masked = np.where(state.visited | ~np.isfinite(scores), -np.inf, scores)
        best = int(np.argmax(masked))
        if not np.isfinite(masked[best]):
            return PlanResult(scorer.name, seed, steps, recon, "no candidate left with a finite score", setup)
        capture(best, "nbv", float(scores[best]), time.perf_counter() - t)
    return PlanResult(scorer.name, seed, steps, recon, "max views reached", setup)
