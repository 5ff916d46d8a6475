"""The greedy next-best-view loop (the paper's Algorithm 1), for any scorer."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .budget import Budget, TourBudget, segment_clearance
from .errors import InputError, PlanningError
from .metrics import Metrics
from .reconstruction import Reconstruction
from .scene import Scene
from .scoring import Scorer
from .state import PlanState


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
    """Seconds spent scoring, capturing (ray casting, fusion, metric bookkeeping) and summarising metrics."""
    leg: dict = field(default_factory=dict)
    """The leg flown to this view: ``length_m``, ``travel_s`` (flight plus capture time),
    ``clearance_recon_m`` (least distance to the reconstruction as it stood when the leg was
    chosen) and ``clearance_mesh_m`` (least distance to the true mesh, sampled every quarter of
    the clearance or every voxel, whichever is finer; simulation only). Empty for the first view."""


@dataclass
class PlanResult:
    """The outcome of one plan."""

    policy: str
    seed: int
    steps: list[Step]
    recon: Reconstruction
    stop_reason: str
    setup_seconds: float = 0.0
    budget: Budget | None = None
    tour_order: list[int] | None = None
    """With ``budget.mode == "tour"``: the plan's own tour, step indices (from 0) in flying order."""
    tour_length: float | None = None
    """Its length, metres."""
    tour_clearance_mesh_m: list[float] | None = None
    """Least distance of each of its legs to the true mesh, metres (the audit of what is flown)."""

    @property
    def flight_seconds(self) -> float:
        return float(sum(s.leg.get("travel_s", 0.0) for s in self.steps))

    def unsafe_legs(self) -> int:
        """Legs that came closer to the true mesh than the clearance (geometry not yet seen): of the
        plan's own tour with tour budgets, else of the greedy order."""
        if self.budget is None or self.budget.clearance_m is None:
            return 0
        if self.tour_clearance_mesh_m is not None:
            return sum(1 for c in self.tour_clearance_mesh_m if c < self.budget.clearance_m)
        return sum(1 for s in self.steps if s.leg and s.leg["clearance_mesh_m"] < self.budget.clearance_m)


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
    budget: Budget | None = None,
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
    budget : Budget, optional
        Time and distance budgets, clearance and the selection rule; at each step only candidates
        whose leg fits and is safe are eligible, and the plan stops when none is.
    """
    n = len(scene.candidates)
    check_max_views(max_views, n)
    t0 = time.perf_counter()
    state = PlanState.start(scene, track_metrics=track_metrics or scorer.needs_ground_truth)
    recon, tracker = state.recon, state.tracker
    scorer.reset(scene, seed)
    setup = time.perf_counter() - t0
    steps: list[Step] = []
    travel = 0.0
    budget = budget or Budget()
    positions = scene.candidates.positions
    spent = {"s": 0.0, "m": 0.0}
    tour: TourBudget | None = None

    step_len = min(budget.clearance_m / 4, scene.voxel_size) if budget.clearance_m else scene.voxel_size

    def mesh_clearance(start: np.ndarray, end: np.ndarray) -> float:
        """Least distance of the straight leg to the true mesh, sampled every ``step_len``."""
        n = max(2, int(np.ceil(float(np.linalg.norm(end - start)) / step_len)) + 1)
        return float(scene.sensor.distance(start + np.linspace(0.0, 1.0, n)[:, None] * (end - start)).min())

    def leg_to(index: int) -> dict:
        start, end = state.position, positions[index]
        length = float(np.linalg.norm(end - start))
        clear = float(segment_clearance(start, end[None], recon.points, np.inf)[0])
        return {
            "length_m": length,
            "travel_s": float(budget.leg_seconds(length)),
            "clearance_recon_m": clear,
            "clearance_mesh_m": mesh_clearance(start, end),
        }

    def capture(index: int, kind: str, score: float | None, score_s: float) -> None:
        nonlocal travel, tour
        t = time.perf_counter()
        leg = leg_to(index) if state.order else {}
        if leg:
            travel += leg["length_m"]
            spent["s"] += leg["travel_s"]
            spent["m"] += leg["length_m"]
        if budget.mode == "tour":
            if tour is None:
                tour = TourBudget(positions[index])
            else:
                _, at = tour.insertion(positions[index][None])
                tour.insert(positions[index], int(at[0]), len(state.order))
        state.add_view(index)
        t_fuse = time.perf_counter() - t
        t = time.perf_counter()
        if tracker is not None:
            metrics = tracker.metrics()
        else:
            metrics = Metrics(len(recon), *([float("nan")] * 7))
        step = Step(
            len(state.order), index, kind, score, travel, metrics,
            {"score": score_s, "capture": t_fuse, "metrics": time.perf_counter() - t}, leg,
        )
        steps.append(step)
        if on_step is not None:
            on_step(step)

    for b in base_views(scene, seed):
        capture(b, "base", None, 0.0)
    if len(recon) == 0:
        raise PlanningError("the base views saw nothing of the mesh; check the candidate poses")
    def result(reason: str) -> PlanResult:
        if tour is None:
            return PlanResult(scorer.name, seed, steps, recon, reason, setup, budget)
        audit = [mesh_clearance(a, b) for a, b in zip(tour.path[:-1], tour.path[1:])]
        return PlanResult(scorer.name, seed, steps, recon, reason, setup, budget, list(tour.ids), tour.length, audit)

    while len(state.order) < max_views:
        t = time.perf_counter()
        allowed, reason = eligible(state, budget, spent, tour)
        if not allowed.any():
            return result(reason)
        scores = np.asarray(scorer.score(state), dtype=np.float64)
        value = scores
        if budget.select == "gain-per-second":
            if tour is not None:
                added = tour.insertion(positions)[0]
                value = scores / np.maximum(added / budget.speed_mps + budget.capture_s, 1e-9)
            else:
                value = scores / np.maximum(budget.leg_seconds(np.linalg.norm(positions - state.position, axis=1)), 1e-9)
        masked = np.where(~allowed | ~np.isfinite(value), -np.inf, value)
        best = int(np.argmax(masked))
        if not np.isfinite(masked[best]):
            return result("no candidate left with a finite score")
        capture(best, "nbv", float(scores[best]), time.perf_counter() - t)
    return result("max views reached")


def eligible(state: PlanState, budget: Budget, spent: dict, tour: TourBudget | None = None) -> tuple[np.ndarray, str]:
    """Candidates the next leg may go to: ``(C,) bool``, and the stop reason if there are none.

    ``spent`` holds the seconds (``"s"``) and metres (``"m"``) flown so far; ``tour``, with
    ``budget.mode == "tour"``, the tour through the views so far (the budgets then bound it)."""
    positions = state.scene.candidates.positions
    free = ~state.visited
    if not free.any():
        return free, "no candidate left"
    if tour is not None:
        return _tour_eligible(state, budget, tour, free)
    length = np.linalg.norm(positions - state.position, axis=1)
    reach = free.copy()
    if budget.time_s is not None:
        reach &= spent["s"] + budget.leg_seconds(length) <= budget.time_s + 1e-9
        if not reach.any():
            return reach, "time budget: no reachable candidate"
    if budget.distance_m is not None:
        reach &= spent["m"] + length <= budget.distance_m + 1e-9
        if not reach.any():
            return reach, "distance budget: no reachable candidate"
    if budget.clearance_m is not None:
        idx = np.flatnonzero(reach)
        clear = segment_clearance(state.position, positions[idx], state.recon.points, budget.clearance_m)
        safe = np.zeros_like(reach)
        safe[idx] = clear >= budget.clearance_m
        if not safe.any():
            return safe, "clearance: no safe candidate"
        reach = safe
    return reach, ""


def _tour_eligible(state: PlanState, budget: Budget, tour: TourBudget, free: np.ndarray) -> tuple[np.ndarray, str]:
    """Tour budgets: a candidate fits when the tour with it inserted where it costs least fits the
    budgets, and the two legs it adds keep the clearance from the reconstruction."""
    positions = state.scene.candidates.positions
    added, at = tour.insertion(positions)
    total = tour.length + added
    reach = free.copy()
    legs = len(tour.path)  # the tour's legs once the candidate is in
    if budget.time_s is not None:
        reach &= total / budget.speed_mps + budget.capture_s * legs <= budget.time_s + 1e-9
        if not reach.any():
            return reach, "time budget: no candidate fits the tour"
    if budget.distance_m is not None:
        reach &= total <= budget.distance_m + 1e-9
        if not reach.any():
            return reach, "distance budget: no candidate fits the tour"
    if budget.clearance_m is not None:
        safe = np.zeros_like(reach)
        for k in np.unique(at[reach]):
            idx = np.flatnonzero(reach & (at == k))
            ok = segment_clearance(tour.path[k - 1], positions[idx], state.recon.points, budget.clearance_m) >= budget.clearance_m
            if k < len(tour.path):
                ok &= segment_clearance(tour.path[k], positions[idx], state.recon.points, budget.clearance_m) >= budget.clearance_m
            safe[idx[ok]] = True
        if not safe.any():
            return safe, "clearance: no safe candidate"
        reach = safe
    return reach, ""
