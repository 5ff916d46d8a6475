"""The next view for a survey in progress: from the frames captured so far, with no mesh.

``nbvplan next FRAMES`` fuses the frames into the same voxel reconstruction a plan builds, places
candidates around it, scores them with any scorer that needs no ground truth, applies the time,
distance and clearance budgets from the last frame's position, and returns the best view.

Where the frames came from nbvplan's simulator (``plan --save-frames``, ``capture``), their
``nbvplan`` block gives the scene's grid and shells, so the choice equals the plan's. Otherwise the
grid and shells come from the reconstruction: the centre and bounding radius of the box of its
points (or ``--center``/``--radius``), and voxels of 1/500 (reconstruction) and 1/200 (planning
cloud) of that box's diagonal, as :class:`~nbvplan.scene.SceneConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .budget import Budget, segment_clearance
from .camera import CONVENTIONS, backproject
from .candidates import CandidateSet, ShellConfig, hemisphere_shells
from .capture.frame import FrameSet
from .errors import InputError, PlanningError
from .io import json_safe
from .policy import eligible as eligible_candidates
from .reconstruction import Reconstruction, VoxelGrid, grid_pair, observe_grids
from .scene import SceneConfig
from .scoring import make_scorer
from .state import PlanState

DEFAULT_VOXEL_REL = SceneConfig.voxel_rel
DEFAULT_SCORE_VOXEL_REL = SceneConfig.score_voxel_rel


@dataclass(frozen=True)
class NextConfig:
    """Settings of one ``nbvplan next`` call."""

    policy: str = "vin"
    weights: str | None = None
    """VIN weights file (None: the shipped ones)."""
    top: int = 5
    """How many candidates the ranking lists."""
    seed: int = 0
    max_views: int | None = None
    """Stop (no next view) once this many frames are in."""
    budget: Budget = field(default_factory=Budget)
    center: tuple[float, float, float] | None = None
    """Centre of the shells, metres (default: the frames' scene, else the cloud's box centre)."""
    radius: float | None = None
    """Bounding radius the shell radii multiply (default: as for ``center``)."""
    shells: ShellConfig | None = None
    """Shell layout (default: the frames' scene, else :class:`ShellConfig`)."""
    voxel: float | None = None
    """Reconstruction voxel edge, metres (default: the frames' scene, else 1/500 of the box diagonal)."""
    score_voxel: float | None = None
    """Planning-cloud voxel edge, metres (default: the frames' scene, else 1/200 of the box diagonal)."""
    candidates: CandidateSet | None = None
    """Candidate poses replacing the shells (``--candidates-file``)."""


@dataclass
class FrameScene:
    """The part of a :class:`~nbvplan.scene.Scene` that scorers without ground truth read."""

    candidates: CandidateSet
    voxel_size: float
    grid: VoxelGrid
    center: np.ndarray
    radius: float
    intrinsics: object
    score_voxel_size: float
    score_grid: VoxelGrid
    renders: int = 0


@dataclass
class NextView:
    """What ``next`` found."""

    scene: FrameScene
    recon: Reconstruction
    frames: int
    done: bool
    stop_reason: str
    spent_s: float
    spent_m: float
    choice: int | None = None
    scores: np.ndarray | None = None
    """(C,) float64 scorer value of every candidate (nan where not eligible)."""
    ranking: list[int] = field(default_factory=list)
    leg: dict = field(default_factory=dict)


def _geometry(fs: FrameSet, config: NextConfig) -> tuple[np.ndarray, float, VoxelGrid, VoxelGrid, ShellConfig]:
    """Centre, radius, reconstruction grid, planning grid and shells of the survey."""
    meta = fs.meta.get("scene", {}) if isinstance(fs.meta.get("scene"), dict) else {}
    use_meta = bool(meta) and config.center is None and config.radius is None and config.voxel is None and config.score_voxel is None
    shells = config.shells
    if use_meta:
        try:
            center = np.asarray(meta["center"], dtype=np.float64).reshape(3)
            radius, voxel = float(meta["radius"]), float(meta["voxel_size"])
            grid = VoxelGrid(origin=np.asarray(meta["grid_origin"], dtype=np.float64).reshape(3), size=voxel)
            score_grid = grid
            if "score_voxel_size" in meta:  # frames of versions before the planning grid have one grid
                score = float(meta["score_voxel_size"])
                if score != voxel:
                    score_grid = VoxelGrid(origin=np.asarray(meta["score_grid_origin"], dtype=np.float64).reshape(3), size=score)
            if shells is None:
                sh = dict(meta["shells"])
                sh["radii"] = tuple(sh["radii"])
                shells = ShellConfig(**sh)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"'{fs.source}': the nbvplan block is damaged; remove it or give --center and --radius") from None
        return center, radius, grid, score_grid, shells
    lo, hi = _cloud_box(fs)
    center = np.asarray(config.center, dtype=np.float64) if config.center is not None else 0.5 * (lo + hi)
    radius = float(config.radius) if config.radius is not None else 0.5 * float(np.linalg.norm(hi - lo))
    if not np.isfinite(radius) or radius <= 0:
        raise InputError(f"radius {radius} is not a positive length; give --radius in metres")
    voxel = config.voxel if config.voxel is not None else 2.0 * radius * DEFAULT_VOXEL_REL
    score = config.score_voxel if config.score_voxel is not None else 2.0 * radius * DEFAULT_SCORE_VOXEL_REL
    grid, score_grid = grid_pair(center - radius, voxel, score)
    return center, radius, grid, score_grid, shells or ShellConfig()


def _cloud_box(fs: FrameSet) -> tuple[np.ndarray, np.ndarray]:
    """``(3,), (3,) float64`` corners of the bounding box of all the frames' back-projected points."""
    pts = np.concatenate([_points(f) for f in fs.frames])
    if len(pts) == 0:
        raise PlanningError(f"the frames of '{fs.source}' hold no valid depth; check the depth files and --depth-scale")
    return pts.min(axis=0), pts.max(axis=0)


def cloud_center(fs: FrameSet) -> np.ndarray:
    """``(3,) float64`` centre of the bounding box of all the frames' back-projected points."""
    lo, hi = _cloud_box(fs)
    return 0.5 * (lo + hi)


def _points(frame) -> np.ndarray:
    return backproject(frame.depth, frame.pose, frame.intrinsics)[0]


def _matches(frames_pos: np.ndarray, frames_rot: np.ndarray, cands: CandidateSet, tol: float) -> list[int]:
    """Candidate index each frame coincides with (same centre within ``tol`` and same axes), or -1."""
    out = []
    for p, r in zip(frames_pos, frames_rot):
        d = np.linalg.norm(cands.positions - p, axis=1)
        i = int(np.argmin(d))
        same = d[i] <= tol and np.allclose(cands.poses[i, :3, :3], r, atol=1e-6)
        out.append(i if same else -1)
    return out


def next_view(fs: FrameSet, config: NextConfig = NextConfig(), scorer=None) -> NextView:
    """Reconstruct from ``fs``, score the candidates and pick the next view within the budget."""
    scorer = scorer or make_scorer(config.policy, weights=config.weights)
    if scorer.needs_ground_truth:
        raise InputError(f"policy '{scorer.name}' needs the true mesh, which next does not have; use vin, coverage, random or uniform")
    if config.top < 1:
        raise InputError(f"--top {config.top} is not positive; give at least 1")
    center, radius, grid, score_grid, shells = _geometry(fs, config)
    k = fs.frames[-1].intrinsics
    cands = config.candidates or hemisphere_shells(center, radius, k, shells)
    scene = FrameScene(cands, grid.size, grid, center, radius, cands.intrinsics, score_grid.size, score_grid)
    recon = Reconstruction(grid)
    score_recon = recon if score_grid is grid else Reconstruction(score_grid)
    for f in fs.frames:
        fine, coarse = observe_grids(f, [grid, score_grid])
        recon.fuse(fine)
        if score_recon is not recon:
            score_recon.fuse(coarse)
    if len(recon) == 0:
        raise PlanningError(f"the frames of '{fs.source}' hold no valid depth; check the depth files and --depth-scale")
    pos = fs.positions
    matched = _matches(pos, np.stack([f.pose[:3, :3] for f in fs.frames]), cands, 1e-6 * max(radius, 1.0))
    visited = np.zeros(len(cands), dtype=bool)
    visited[[m for m in matched if m >= 0]] = True
    state = PlanState(scene, recon, visited, [m for m in matched if m >= 0], None, frame_positions=pos, score_recon=score_recon)  # type: ignore[arg-type]
    budget = config.budget
    legs = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    spent = {"s": 0.0, "m": 0.0}
    for length in legs:
        spent["s"] += float(budget.leg_seconds(length))
        spent["m"] += float(length)
    out = NextView(scene, recon, len(fs), True, "", spent["s"], spent["m"])
    if config.max_views is not None and len(fs) >= config.max_views:
        out.stop_reason = "max views reached"
        return out
    eligible, reason = eligible_candidates(state, budget, spent)
    if not eligible.any():
        out.stop_reason = reason
        return out
    scorer.reset(scene, config.seed)
    scores = np.asarray(scorer.score(state), dtype=np.float64)
    value = scores
    if budget.select == "gain-per-second":
        value = scores / np.maximum(budget.leg_seconds(np.linalg.norm(cands.positions - state.position, axis=1)), 1e-9)
    masked = np.where(~eligible | ~np.isfinite(value), -np.inf, value)
    order = np.argsort(-masked, kind="stable")
    best = int(order[0])
    if not np.isfinite(masked[best]):
        out.stop_reason = "no candidate left with a finite score"
        return out
    length = float(np.linalg.norm(cands.positions[best] - state.position))
    out.done, out.stop_reason, out.choice = False, "", best
    out.scores = np.where(eligible, scores, np.nan)
    out.ranking = [int(i) for i in order[: config.top] if np.isfinite(masked[i])]
    out.leg = {
        "length_m": length,
        "travel_s": float(budget.leg_seconds(length)),
        "clearance_recon_m": float(segment_clearance(state.position, cands.positions[best][None], recon.points, np.inf)[0]),
    }
    return out


def next_document(nv: NextView, fs: FrameSet, config: NextConfig) -> dict:
    """The JSON ``next`` prints: the view to fly to (``camera_to_world`` OpenCV axes), the ranking, what was spent."""
    c = nv.scene.candidates

    def view(i: int) -> dict:
        return {
            "candidate": i,
            "camera_to_world": c.poses[i],
            "position": c.positions[i],
            "look_at": c.targets[i],
            "score": None if nv.scores is None else nv.scores[i],
        }

    doc = {
        "frames": nv.frames,
        "source": str(fs.source),
        "policy": config.policy,
        "done": nv.done,
        "stop_reason": nv.stop_reason or None,
        "points": len(nv.recon),
        "voxel_size_m": nv.scene.voxel_size,
        "score_voxel_size_m": nv.scene.score_voxel_size,
        "center": nv.scene.center,
        "radius_m": nv.scene.radius,
        "candidates": len(c),
        "spent": {"seconds": nv.spent_s, "metres": nv.spent_m},
        "budget": {"time_s": config.budget.time_s, "distance_m": config.budget.distance_m, "clearance_m": config.budget.clearance_m, "select": config.budget.select},
        "next": None if nv.choice is None else {**view(nv.choice), "intrinsics": c.intrinsics.to_dict(), "leg": nv.leg},
        "ranking": [view(i) for i in nv.ranking],
        "conventions": CONVENTIONS,
    }
    return json_safe(doc)
