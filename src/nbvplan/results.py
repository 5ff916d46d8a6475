"""The documents of a plan: ``poses.json`` (the views, reproducible) and ``report.json`` (metrics, timings)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import __version__
from .camera import CONVENTIONS
from .io import json_safe
from .policy import PlanResult
from .scene import Scene

if TYPE_CHECKING:
    from .tour import Tour


def _view(s, cands) -> dict:
    """The fields of one chosen view that both orders write, from ``candidate`` to ``score``."""
    return {
        "candidate": s.candidate,
        "kind": s.kind,
        "camera_to_world": cands.poses[s.candidate],
        "position": cands.positions[s.candidate],
        "look_at": cands.targets[s.candidate],
        "intrinsics": cands.intrinsics.to_dict(),
        "score": s.score,
    }


def _header(result: PlanResult, scene: Scene) -> dict:
    return {"nbvplan_version": __version__, "conventions": CONVENTIONS, "mesh": scene.mesh.name, "policy": result.policy, "seed": result.seed}


def poses_document(result: PlanResult, scene: Scene, tour: "Tour | None" = None) -> dict:
    """The ``poses.json`` content: chosen views in capture order, or in flying order with ``tour``
    (no timings: it is reproducible)."""
    if tour is not None:
        return _tour_document(result, scene, tour)
    cands = scene.candidates
    views = [{"step": s.step, **_view(s, cands), "travel_m": s.travel, "leg": s.leg or None} for s in result.steps]
    return json_safe({**_header(result, scene), "views": views})


def _tour_document(result: PlanResult, scene: Scene, tour: "Tour") -> dict:
    """``poses.json`` of a plan flown as a tour: the views in flying order, each with the greedy step
    that chose it and the leg flown to it (length, time, waypoints of a detour)."""
    cands = scene.candidates
    budget = result.budget
    views, travel = [], 0.0
    for n, (i, leg) in enumerate(zip(tour.order, tour.legs), start=1):
        s = result.steps[i]
        travel += leg["length_m"]
        flown = n > 1 or leg["length_m"] > 0  # the first view has no leg unless a take-off point precedes it
        views.append({"step": n, "greedy_step": s.step, **_view(s, cands), "travel_m": travel, "leg": _leg(leg, budget) if flown else None})
    back = None if tour.return_leg is None else _leg(tour.return_leg, budget)
    return json_safe({
        **_header(result, scene), "order": "tour",
        "tour": {"length_m": tour.length_m, "greedy_length_m": tour.greedy_length_m, "return_leg": back},
        "views": views,
    })


def _leg(leg: dict, budget) -> dict:
    seconds = float(budget.leg_seconds(leg["length_m"])) if budget is not None else None
    return {"length_m": leg["length_m"], "travel_s": seconds, "waypoints": leg["waypoints"]}


def report_document(result: PlanResult, scene: Scene, settings: dict, timings: dict, tour: "Tour | None" = None) -> dict:
    """The ``report.json`` content: settings, per-step metrics and timings (and the tour's lengths)."""
    doc = _report(result, scene, settings, timings)
    if tour is not None:
        budget = result.budget
        flown = [leg for n, leg in enumerate(tour.legs) if n > 0 or leg["length_m"] > 0] + ([tour.return_leg] if tour.return_leg else [])
        flight = sum(float(budget.leg_seconds(leg["length_m"])) for leg in flown) if budget is not None else None
        doc["tour"] = json_safe({
            "order": [result.steps[i].step for i in tour.order],
            "length_m": tour.length_m, "flight_s": flight,
            "greedy_length_m": tour.greedy_length_m, "greedy_flight_s": result.flight_seconds,
            "ratio": tour.length_m / tour.greedy_length_m if tour.greedy_length_m > 0 else None,
            "solver_s": tour.solver_s, "notes": tour.notes,
        })
    return doc


def _report(result: PlanResult, scene: Scene, settings: dict, timings: dict) -> dict:
    return json_safe(
        {
            "nbvplan_version": __version__,
            "mesh": scene.mesh.name,
            "policy": result.policy,
            "seed": result.seed,
            "stop_reason": result.stop_reason,
            "totals": {
                "views": len(result.steps),
                "travel_m": result.steps[-1].travel if result.steps else 0.0,
                "flight_s": result.flight_seconds,
                "clearance_m": None if result.budget is None else result.budget.clearance_m,
                "legs_closer_than_clearance_to_mesh": None if result.budget is None or result.budget.clearance_m is None else result.unsafe_legs(),
                "least_clearance_mesh_m": min((s.leg["clearance_mesh_m"] for s in result.steps if s.leg), default=None),
            },
            "settings": settings,
            "scene": {
                "bounds": scene.mesh.bounds,
                "diagonal_m": scene.mesh.diagonal,
                "voxel_m": scene.voxel_size,
                "score_voxel_m": scene.score_voxel_size,
                "tau_m": scene.tau,
                "candidates": len(scene.candidates),
                "gt_points": len(scene.gt),
                "gt_mode": scene.config.gt,
                "accuracy": scene.config.accuracy,
            },
            "steps": [
                {
                    "step": s.step,
                    "candidate": s.candidate,
                    "kind": s.kind,
                    "score": s.score,
                    "travel_m": s.travel,
                    "leg": s.leg or None,
                    **s.metrics.to_dict(),
                    "seconds": s.timings,
                }
                for s in result.steps
            ],
            "final": result.steps[-1].metrics.to_dict() if result.steps else None,
            "timings": timings,
        }
    )
