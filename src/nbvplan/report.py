"""What a plan or an evaluation writes: poses.json, report.json, report.md, evaluate.json/.md."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import __version__
from .policy import PlanResult
from .scene import Scene

CONVENTIONS = {
    "world": "Z up, metres",
    "pose": "4x4 camera-to-world matrix (x_world = T @ x_cam)",
    "camera_axes": "OpenCV: x right, y down, z forward",
    "pixels": "(u, v) = (column, row); pixel centres at integer coordinates",
    "depth": "camera z in metres",
}

METRIC_KEYS = ("chamfer", "accuracy", "completeness", "coverage", "precision", "recall", "f1")


def json_safe(x: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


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
                "legs_closer_than_clearance_to_mesh": result.unsafe_legs(),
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


def _fmt(x: float | None, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def report_markdown(report: dict) -> str:
    """A person's version of ``report.json``."""
    sc = report["scene"]
    lines = [
        f"# nbvplan plan: {report['mesh']}",
        "",
        f"- policy: `{report['policy']}`, seed {report['seed']}, views: {len(report['steps'])} ({report['stop_reason']})",
        f"- candidates: {sc['candidates']}, voxel {sc['voxel_m'] * 100:.1f} cm (planning cloud {sc['score_voxel_m'] * 100:.1f} cm), tau {sc['tau_m'] * 100:.1f} cm, "
        f"ground truth: {sc['gt_mode']} ({sc['gt_points']} points), accuracy to the {sc.get('accuracy', 'samples')}",
        f"- travel {report['totals']['travel_m']:.1f} m, flight {report['totals']['flight_s']:.1f} s; "
        f"legs closer than the clearance to the true mesh: {report['totals']['legs_closer_than_clearance_to_mesh']}",
        f"- nbvplan {report['nbvplan_version']}; total {report['timings'].get('total_s', 0):.1f} s",
        "",
        "| views | candidate | Chamfer (cm) | accuracy (cm) | completeness (cm) | coverage % | F1 | travel (m) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in report["steps"]:
        cm = lambda v: None if v is None else 100 * v  # noqa: E731
        lines.append(
            f"| {s['step']} | {s['candidate']} | {_fmt(cm(s['chamfer']))} | {_fmt(cm(s['accuracy']))} | "
            f"{_fmt(cm(s['completeness']))} | {_fmt(s['coverage'], 1)} | {_fmt(s['f1'], 3)} | {_fmt(s['travel_m'], 1)} |"
        )
    return "\n".join(lines) + "\n"
