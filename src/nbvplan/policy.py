"""The greedy next-best-view loop (the paper's Algorithm 1), for any scorer."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .budget import Budget, TourBudget, segment_clearance
from .errors import InputError, PlanningError
from .metrics import Metrics
from .occupancy import Routes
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
    the clearance or every voxel, whichever is finer; simulation only); with ``--fly known-free``
    also ``clearance_known_free_m`` (least distance to space not known free when it was chosen)
    and, for a leg routed around an obstacle, ``waypoints`` ``(P, 3)`` between its ends; the
    distances are along the route then. Empty for the first view."""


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
    """The paper's start: a seeded random candidate, then the candidate nearest to it (with
    ``--fly known-free``, :func:`plan` takes the nearest the first view shows a known-free way to)."""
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
    budget = budget or Budget()
    fly = budget.fly or "recon"
    keep_map = fly == "known-free" or scorer.needs_occupancy
    state = PlanState.start(scene, track_metrics=track_metrics or scorer.needs_ground_truth, map_body=2.0 * budget.margin_m if keep_map else None)
    recon, tracker = state.recon, state.tracker
    scorer.reset(scene, seed)
    setup = time.perf_counter() - t0
    steps: list[Step] = []
    travel = 0.0
    positions = scene.candidates.positions
    spent = {"s": 0.0, "m": 0.0}
    tour: TourBudget | None = None

    step_len = min(budget.clearance_m / 4, scene.voxel_size) if budget.clearance_m else scene.voxel_size

    def mesh_clearance(start: np.ndarray, end: np.ndarray) -> float:
        """Least distance of the straight leg to the true mesh, sampled every ``step_len``."""
        n = max(2, int(np.ceil(float(np.linalg.norm(end - start)) / step_len)) + 1)
        return float(scene.sensor.distance(start + np.linspace(0.0, 1.0, n)[:, None] * (end - start)).min())

    def leg_to(index: int, route: np.ndarray | None) -> dict:
        way = route if route is not None else np.stack([state.position, positions[index]])
        return leg_record(way, budget, recon.points, state.occupancy if fly == "known-free" else None, mesh_clearance)

    def capture(index: int, kind: str, score: float | None, score_s: float, route: np.ndarray | None = None) -> None:
        nonlocal travel, tour
        t = time.perf_counter()
        leg = leg_to(index, route) if state.order else {}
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

    def result(reason: str) -> PlanResult:
        if tour is None:
            return PlanResult(scorer.name, seed, steps, recon, reason, setup, budget)
        audit = [mesh_clearance(a, b) for a, b in zip(tour.path[:-1], tour.path[1:])]
        return PlanResult(scorer.name, seed, steps, recon, reason, setup, budget, list(tour.ids), tour.length, audit)

    first, second = base_views(scene, seed)
    capture(first, "base", None, 0.0)
    route = None
    if fly == "known-free":  # the second base view: the nearest candidate the first one shows a way to
        reach = eligible(state, budget, spent, tour, fly)
        picks = reach.best_flyable(np.where(reach.mask, -reach.lengths, -np.inf))
        if not picks:
            return result(reach.reason or "known-free: no candidate reachable from the first view")
        second, route = picks[0]
    capture(second, "base", None, 0.0, route)
    if len(recon) == 0:
        raise PlanningError("the base views saw nothing of the mesh; check the candidate poses")
    while len(state.order) < max_views:
        t = time.perf_counter()
        reach = eligible(state, budget, spent, tour, fly)
        allowed = reach.mask
        if not allowed.any():
            return result(reach.reason)
        scores = np.asarray(scorer.score(state), dtype=np.float64)
        value = scores
        if budget.select == "gain-per-second":
            if tour is not None:
                added = tour.insertion(positions)[0]
                value = scores / np.maximum(added / budget.speed_mps + budget.capture_s, 1e-9)
            else:
                value = scores / np.maximum(budget.leg_seconds(reach.lengths), 1e-9)
        picks = reach.best_flyable(np.where(~allowed | ~np.isfinite(value), -np.inf, value))
        if not picks:
            return result(reach.reason or "no candidate left with a finite score")
        best, route = picks[0]
        capture(best, "nbv", float(scores[best]), time.perf_counter() - t, route)
    return result("max views reached")


@dataclass
class Reach:
    """Which candidates the next leg may go to, and how it gets there."""

    mask: np.ndarray
    """(C,) bool: eligible candidates."""
    reason: str
    """Why none is, when none is ("" otherwise)."""
    lengths: np.ndarray
    """(C,) float64 length of the leg to each candidate, metres: straight, or routed through
    known-free space (``--fly known-free``); inf where no route was found."""
    routed: np.ndarray | None = None
    """(C,) bool: eligible candidates whose straight leg is not known free, reached by a route
    around (``--fly known-free``); their ``lengths`` are the route search's upper bounds."""
    router: Routes | None = None
    """Gives those routes' waypoints (:meth:`~nbvplan.occupancy.Routes.path`)."""
    positions: np.ndarray | None = None
    """(C, 3) float64 the candidates' positions, metres."""

    def route(self, index: int) -> tuple[bool, np.ndarray | None]:
        """Whether candidate ``index`` can be flown to, and the waypoints ``(P, 3)`` (start first)
        of its route when the straight leg is not known free (None: the straight leg)."""
        if self.routed is None or not self.routed[index]:
            return True, None
        way = self.router.path(self.positions[index])
        return way is not None, way

    def best_flyable(self, values: np.ndarray, count: int = 1) -> list[tuple[int, np.ndarray | None]]:
        """Up to ``count`` candidates with a finite ``values (C,)``, the highest first (ties: the
        lowest index), each one that can be flown to (:meth:`route`: a route that fails its
        check passes the turn to the next), with its route's waypoints or None."""
        out: list[tuple[int, np.ndarray | None]] = []
        for i in np.argsort(-values, kind="stable"):
            if not np.isfinite(values[i]) or len(out) == count:
                break
            flyable, way = self.route(int(i))
            if flyable:
                out.append((int(i), way))
        return out


def eligible(state: PlanState, budget: Budget, spent: dict, tour: TourBudget | None = None, fly: str = "recon") -> Reach:
    """Candidates the next leg may go to (:class:`Reach`).

    ``spent`` holds the seconds (``"s"``) and metres (``"m"``) flown so far; ``tour``, with
    ``budget.mode == "tour"``, the tour through the views so far (the budgets then bound it);
    ``fly``, where legs may go (``"known-free"`` reads ``state.occupancy``)."""
    positions = state.scene.candidates.positions
    free = ~state.visited
    length = np.linalg.norm(positions - state.position, axis=1)
    if not free.any():
        return Reach(free, "no candidate left", length)
    if tour is not None:
        mask, reason = _tour_eligible(state, budget, tour, free)
        return Reach(mask, reason, length)
    reach = free.copy()
    out = Reach(reach, "", length, positions=positions)
    if fly == "known-free":
        reach, out.reason, out.routed, out.router = _known_free(state, budget, spent, reach, length)
        out.mask = reach
        if not reach.any():
            return out
    if budget.time_s is not None:
        reach &= spent["s"] + budget.leg_seconds(length) <= budget.time_s + 1e-9
        if not reach.any():
            out.reason = "time budget: no reachable candidate"
            return out
    if budget.distance_m is not None:
        reach &= spent["m"] + length <= budget.distance_m + 1e-9
        if not reach.any():
            out.reason = "distance budget: no reachable candidate"
            return out
    if budget.clearance_m is not None and fly != "known-free":
        idx = np.flatnonzero(reach)
        clear = segment_clearance(state.position, positions[idx], state.recon.points, budget.clearance_m)
        safe = np.zeros_like(reach)
        safe[idx] = clear >= budget.clearance_m
        out.mask = safe
        if not safe.any():
            out.reason = "clearance: no safe candidate"
    return out


def leg_record(way: np.ndarray, budget: Budget, recon_points: np.ndarray, occ=None, mesh_clearance=None) -> dict:
    """The leg flown along ``way (P, 3)`` (start first, then any waypoints, then the view):
    ``length_m``, ``travel_s``, ``clearance_recon_m`` (to ``recon_points``), with
    ``mesh_clearance`` (a piece's least distance to the true mesh) ``clearance_mesh_m``, with an
    occupancy map ``occ`` ``clearance_known_free_m``, and the ``waypoints`` of a routed leg."""
    pieces = list(zip(way[:-1], way[1:]))
    length = float(sum(np.linalg.norm(b - a) for a, b in pieces))
    leg = {
        "length_m": length,
        "travel_s": float(budget.leg_seconds(length)),
        "clearance_recon_m": min(float(segment_clearance(a, b[None], recon_points, np.inf)[0]) for a, b in pieces),
    }
    if mesh_clearance is not None:
        leg["clearance_mesh_m"] = min(mesh_clearance(a, b) for a, b in pieces)
    if occ is not None:
        leg["clearance_known_free_m"] = min(occ.piece_clearance(a, b) for a, b in pieces)
    if len(way) > 2:
        leg["waypoints"] = way[1:-1]
    return leg


def _known_free(state: PlanState, budget: Budget, spent: dict, reach: np.ndarray, length: np.ndarray):
    """``--fly known-free``: keep the candidates standing in known-free space with the clearance
    whose leg keeps it too, straight or routed around. ``length`` (C,) is updated in place to the
    routes' lengths (inf where there is none). Returns the mask, the reason when it is empty,
    which candidates are routed, and the :class:`~nbvplan.occupancy.Routes`."""
    occ = state.occupancy
    if occ is None:
        raise PlanningError("--fly known-free needs the occupancy map of the captures; none was kept")
    positions = state.scene.candidates.positions
    margin = budget.margin_m
    reach = reach & (occ.clearance(positions) >= margin)
    routed = np.zeros_like(reach)
    if not reach.any():
        return reach, f"known-free: no candidate stands in known-free space with {margin:g} m clearance", routed, None
    idx = np.flatnonzero(reach)
    blocked = idx[~occ.segment_clear(state.position, positions[idx], margin, from_vehicle=True)]
    router = None
    if len(blocked):
        router = occ.routes(state.position, margin, budget.reach_left_m(spent))
        length[blocked] = router.lengths(positions[blocked])
        reach[blocked] = np.isfinite(length[blocked])
        routed[blocked] = reach[blocked]
    if not reach.any():
        return reach, f"known-free: no leg stays in known-free space with {margin:g} m clearance", routed, router
    return reach, "", routed, router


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
