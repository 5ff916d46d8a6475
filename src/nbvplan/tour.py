"""Fly the planned views as a tour: the shortest path through them, every leg clear of the mesh.

A plan is chosen offline, so the order in which the views are flown is free. The greedy loop's
order zig-zags across the object; the tour is the shortest open path from the start (the first
view, or a take-off point) through every chosen view, or a round trip back to the start.

Legs. Without a clearance a leg is the straight segment. With ``clearance`` c a leg must keep c
from the true mesh and from the reconstruction: a straight segment is tested by sphere tracing
(from each point the segment may advance by the distance to the mesh minus c, so the test is exact
up to a millimetre, with no sampling step to choose). The legs between the views are tested first;
only if one is blocked are all legs between the candidate positions tested, and a pair of views
whose straight leg is blocked is joined by the shortest path through the candidate positions (all of them, chosen or
not: they sit on shells around the object) over legs that are clear; its waypoints are written.

Solver. Google OR-Tools' routing solver (Apache-2.0; LKH-3 through ``elkai`` is faster but its
licence allows non-commercial use only), first solution by cheapest arc, then local search by
greedy descent, which stops at a local optimum: the same plan gives the same tour, bit for bit
(a time-limited metaheuristic would not). A tour longer than the greedy order is never returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .errors import PlanningError

Order = Literal["tour", "greedy"]
"""How the chosen views are flown: the shortest tour through them, or the order the greedy loop chose them in."""

TRACE_TOLERANCE_M = 1e-3
"""Sphere tracing stops this close to a blocking surface, and counts the leg as blocked."""


@dataclass
class Tour:
    """The flying order of a plan's views and its legs."""

    order: list[int]
    """Indices into the plan's views (its greedy steps, from 0) in flying order."""
    legs: list[dict]
    """Per view in flying order, the leg flown to it: ``length_m``, ``waypoints`` (``(K, 3)`` points
    between the two views, metres; empty for a straight leg); the first from the start (length 0
    when the start is the first view)."""
    length_m: float
    """Total flight distance, the return leg included with ``ret``."""
    greedy_length_m: float
    """The same views flown in greedy order over the same legs."""
    return_leg: dict | None = None
    """The leg back to the start with ``ret``."""
    solver_s: float = 0.0
    """Seconds the solver took."""
    notes: list[str] = field(default_factory=list)


def trace_clear(starts: np.ndarray, ends: np.ndarray, distance: Callable[[np.ndarray], np.ndarray], clearance: float) -> np.ndarray:
    """``(N,) bool``: whether each segment ``starts[i] -> ends[i]`` (``(N, 3)``) keeps ``clearance``
    from the surface that ``distance`` (``(K, 3) -> (K,)`` unsigned distance, metres) measures."""
    starts, ends = np.asarray(starts, dtype=np.float64), np.asarray(ends, dtype=np.float64)
    vec = ends - starts
    length = np.linalg.norm(vec, axis=1)
    unit = np.divide(vec, length[:, None], out=np.zeros_like(vec), where=length[:, None] > 0)
    t = np.zeros(len(starts))
    active = np.ones(len(starts), dtype=bool)
    clear = np.ones(len(starts), dtype=bool)
    for _ in range(10_000):
        idx = np.flatnonzero(active)
        if not len(idx):
            break
        d = distance(starts[idx] + t[idx, None] * unit[idx]) - clearance
        blocked = d < TRACE_TOLERANCE_M
        clear[idx[blocked]] = False
        active[idx[blocked]] = False
        go = idx[~blocked]
        t[go] += d[~blocked]
        done = t[go] >= length[go]
        active[go[done]] = False
    clear[active] = False  # still creeping along a surface after all the steps: count it as blocked
    return clear & (distance(ends) - clearance >= 0.0)


def _shortest_paths(nodes: np.ndarray, edge_ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs shortest paths over the clear straight legs between ``nodes`` ``(N, 3)``:
    ``(N, N)`` lengths (inf where unreachable) and predecessors (SciPy, Dijkstra)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    d = np.linalg.norm(nodes[:, None] - nodes[None], axis=2)
    w = np.where(edge_ok, np.maximum(d, 1e-9), 0.0)  # csgraph: a 0 entry is no edge
    np.fill_diagonal(w, 0.0)
    dist, pred = shortest_path(csr_matrix(w), method="D", directed=False, return_predecessors=True)
    return dist, pred


def _path(pred: np.ndarray, a: int, b: int) -> list[int]:
    """Nodes strictly between ``a`` and ``b`` on the shortest path."""
    out, k = [], b
    while True:
        k = int(pred[a, k])
        if k < 0 or k == a:
            break
        out.append(k)
    return out[::-1]


def _solve(cost: np.ndarray, start: int, end: int | None) -> list[int]:
    """Node order of the shortest path over ``cost`` ``(N, N)`` from ``start``, ending anywhere
    (``end`` None) or at ``end``, every node once (OR-Tools routing, deterministic settings)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(cost)
    scaled = np.rint(np.minimum(cost, 1e9) * 1000.0).astype(np.int64)  # millimetres
    if end is None:  # a free end: a dummy node every node reaches at no cost
        scaled = np.pad(scaled, ((0, 1), (0, 1)))
        end = n
    manager = pywrapcp.RoutingIndexManager(len(scaled), 1, [start], [end])
    routing = pywrapcp.RoutingModel(manager)
    table = scaled.tolist()

    def arc(i: int, j: int) -> int:
        return table[manager.IndexToNode(i)][manager.IndexToNode(j)]

    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitCallback(arc))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    solution = routing.SolveWithParameters(params)
    if solution is None:
        raise PlanningError("the tour solver found no route through the views")
    order, i = [], routing.Start(0)
    while not routing.IsEnd(i):
        order.append(manager.IndexToNode(i))
        i = solution.Value(routing.NextVar(i))
    return [k for k in order if k < n]


def plan_tour(
    view_nodes: list[int],
    nodes: np.ndarray,
    distance: Callable[[np.ndarray], np.ndarray] | None = None,
    clearance: float | None = None,
    start: np.ndarray | None = None,
    ret: bool = False,
    known: list[int] | None = None,
) -> Tour:
    """The shortest tour through the views at ``nodes[view_nodes]`` (module docstring).

    Parameters
    ----------
    view_nodes : list of int
        Index of each of the plan's views among ``nodes``, in greedy order.
    nodes : (N, 3) float
        Positions detours may pass through (all candidate positions), metres.
    distance : callable
        ``(K, 3) -> (K,)`` unsigned distance to every surface legs must keep ``clearance`` from.
    clearance : float, optional
        Least distance each leg keeps, metres (None: straight legs, as the greedy loop flies).
    start : (3,) float, optional
        Take-off point (default: the first view).
    ret : bool
        Come back to the start.
    known : list of int, optional
        A tour found already (view indices in flying order, from the first view; e.g. the one a
        plan with tour budgets kept): the shortest of it, the solver's and the greedy order is flown.
    """
    t0 = time.perf_counter()
    nodes = np.asarray(nodes, dtype=np.float64)
    if start is not None:
        nodes = np.vstack([nodes, np.asarray(start, dtype=np.float64)[None]])
        start_node = len(nodes) - 1
    else:
        start_node = view_nodes[0]
    stops = ([start_node] if start is not None else []) + list(view_nodes)
    n = len(nodes)
    pred = None
    pair = np.linalg.norm(nodes[stops][:, None] - nodes[stops][None], axis=2)
    if clearance is not None and distance is not None:
        m = len(stops)
        iu, ju = np.triu_indices(m, k=1)
        ok = trace_clear(nodes[stops][iu], nodes[stops][ju], distance, clearance)
        if not ok.all():  # some straight legs are blocked: detours through all the candidate positions
            iu, ju = np.triu_indices(n, k=1)
            ok = trace_clear(nodes[iu], nodes[ju], distance, clearance)
            edge_ok = np.zeros((n, n), dtype=bool)
            edge_ok[iu[ok], ju[ok]] = True
            edge_ok |= edge_ok.T
            dist, pred = _shortest_paths(nodes, edge_ok)
            pair = dist[np.ix_(stops, stops)]
    notes = []
    if not np.all(np.isfinite(pair)):
        notes.append("some views cannot be reached from each other over legs that keep the clearance; they are flown in greedy order, straight")
        pair, pred = np.linalg.norm(nodes[stops][:, None] - nodes[stops][None], axis=2), None
    offset = 1 if start is not None else 0

    def length(seq: list[int]) -> float:
        legs = sum(pair[a, b] for a, b in zip(seq[:-1], seq[1:]))
        return float(legs + (pair[seq[-1], seq[0]] if ret else 0.0))

    greedy = list(range(len(stops)))
    greedy_len = length(greedy)
    seq = greedy
    if not notes and len(stops) > 2:
        options = [_solve(pair, 0, 0 if ret else None), greedy]
        if known is not None and start is None and known[0] == 0:
            options.append(list(known))
        seq = min(options, key=length)  # ties keep the solver's

    def leg(a: int, b: int) -> dict:
        na, nb = stops[a], stops[b]
        way = [] if pred is None else _path(pred, na, nb)
        return {"length_m": float(pair[a, b]), "waypoints": nodes[way] if way else np.zeros((0, 3))}

    legs = []
    if start is None:
        legs.append({"length_m": 0.0, "waypoints": np.zeros((0, 3))})
        flown = seq
    else:
        flown = seq[1:]
        legs.append(leg(seq[0], seq[1]))
    for a, b in zip(flown[:-1], flown[1:]):
        legs.append(leg(a, b))
    back = leg(seq[-1], seq[0]) if ret else None
    return Tour([k - offset for k in flown], legs, length(seq), greedy_len, back, time.perf_counter() - t0, notes)
