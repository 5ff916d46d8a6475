"""The documents of a plan: ``poses.json`` (the views, reproducible) and ``report.json`` (metrics, timings)."""

from __future__ import annotations

from . import __version__
from .camera import CONVENTIONS
from .io import json_safe
from .policy import PlanResult
from .scene import Scene


def poses_document(result: PlanResult, scene: Scene) -> dict:
    """The ``poses.json`` content: chosen views in capture order (no timings: it is reproducible)."""
    cands = scene.candidates
    views = []
    for s in result.steps:
        views.append(
            {
                "step": s.step,
                "candidate": s.candidate,
                "kind": s.kind,
                "camera_to_world": cands.poses[s.candidate],
                "position": cands.positions[s.candidate],
                "look_at": cands.targets[s.candidate],
                "intrinsics": cands.intrinsics.to_dict(),
                "score": s.score,
                "travel_m": s.travel,
                "leg": s.leg or None,
            }
        )
    return json_safe(
        {
            "nbvplan_version": __version__,
            "conventions": CONVENTIONS,
            "mesh": scene.mesh.name,
            "policy": result.policy,
            "seed": result.seed,
            "views": views,
        }
    )


def report_document(result: PlanResult, scene: Scene, settings: dict, timings: dict) -> dict:
    """The ``report.json`` content: settings, per-step metrics and timings."""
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
