"""The next view for a survey in progress: from the frames captured so far, with no mesh.

``nbvplan next FRAMES`` fuses the frames into the same voxel reconstruction a plan builds, places
candidates around it, scores them with any scorer that needs no ground truth, applies the time,
distance and clearance budgets from the last frame's position, and returns the best view.

Where the frames came from nbvplan's simulator (``plan --save-frames``, ``capture``), their
``nbvplan`` block gives the scene's grid and shells, so the choice equals the plan's. Otherwise:

1. the frames are turned into a level frame (:mod:`nbvplan.world_frame`: ``--up``, by default
   estimated), in which all planning happens;
2. the shells go around the object of interest (:mod:`nbvplan.interest`, or ``--roi``,
   ``--center``/``--radius``), with voxels of 1/500 (reconstruction) and 1/200 (planning cloud) of
   its box diagonal, as :class:`~nbvplan.scene.SceneConfig`; candidates below the ground are left out;
3. every pose, point and centre in the output is mapped back into the input's own world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .arrays import bounds
from .budget import Budget
from .camera import CONVENTIONS
from .candidates import CandidateSet, ExplorationConfig, FreeSpaceConfig, ShellConfig, exploration_candidates, free_space_candidates, hemisphere_shells, joined
from .capture.frame import FrameSet
from .errors import InputError, PlanningError
from .fusion_cache import FusionCache, MapBox
from .interest import Interest, object_of_interest, seen_from_inside
from .io import json_safe
from .occupancy import ESCAPE_MARGINS, OccupancyMap, frame_region, map_voxel_size
from .policy import eligible as eligible_candidates
from .policy import leg_record
from .reconstruction import Reconstruction, VoxelGrid, grid_pair
from .scene import SceneConfig
from .scoring import make_scorer
from .state import PlanState
from .world_frame import WorldFrame, surface_samples, world_frame

DEFAULT_VOXEL_REL = SceneConfig.voxel_rel
DEFAULT_SCORE_VOXEL_REL = SceneConfig.score_voxel_rel
SIZE_STEPS = 4
"""Recorded frames: the default voxel edges are rounded to a power of ``2 ** (1 / SIZE_STEPS)``
metres (steps of 19 %: up for the reconstruction and the planning cloud, down for the occupancy
map, whose known-free space a coarser voxel would shrink); the grids lie on the
level frame's lattice and the map's box is whole :data:`MAP_BLOCK` blocks of it. A survey's grids
therefore stay the same, to the bit, while new frames move its region of interest and grow its
extent, and the fused state of the earlier frames can be reused (:mod:`nbvplan.fusion_cache`)."""
MAP_BLOCK = 8
"""The occupancy map's box is grown to whole blocks of this many voxels along each axis."""
GRID_BLOCK = 1 << 16
"""The grids' corner is the multiple of this many reconstruction voxels (1.3 km at 2 cm) nearest the
region of interest: voxel keys stay in range wherever the recorder's world frame has its origin
(UTM coordinates included), and the corner moves only where the region crosses a boundary half a
block from it, never near a world origin that lies in the scene (a SLAM system's first camera)."""
PART_ROWS = 240
"""The object of interest is found among the surface samples of about this many pixel rows of
each frame (every 2nd row and column of a 640 x 480 frame; sparser samples split a real room's
walls and ceiling into parts)."""
CAMERA_BODY_M = 0.2
"""Recorded frames: the space the camera stood in is free, a ball of this radius (``--body-radius``,
plus one map voxel) about each camera centre, except where a surface was measured (the sensor was there)."""
SWEPT_MAX_GAP_M = 1.0
"""Consecutive recorded frames at most this far apart are taken to be joined by a straight path the
vehicle flew (a walk, a slow flight): the capsule of ``--body-radius`` along it is free. Farther apart,
the path between them is not known (a routed leg may have gone around), and nothing is swept."""


@dataclass(frozen=True)
class NextConfig:
    """Settings of one ``nbvplan next`` call."""

    policy: str = "vin"
    weights: str | None = None
    """VIN weights file (None: the shipped ones for the sensor's noise model, see
    :func:`nbvplan.scoring.vin.resolve_weights`)."""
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
    """Candidate poses replacing the shells (``--candidates-file``), in the input frame."""
    up: str | None = None
    """``--up``: an axis of the input frame or ``auto`` (None: ``z`` for frames nbvplan wrote, else ``auto``)."""
    roi: tuple[float, float, float, float, float, float] | None = None
    """Box ``xmin, ymin, zmin, xmax, ymax, zmax`` of the object of interest, input frame, metres."""
    scene: str | None = None
    """``object`` (shells around the object of interest), ``interior`` (candidates in the known-free
    space, looking around) or ``auto`` (decided from the cameras); None: ``object`` for frames
    nbvplan wrote, else ``auto``."""
    free_space: FreeSpaceConfig = field(default_factory=FreeSpaceConfig)
    """Layout of an interior's candidates."""
    map_voxel: float | None = None
    """Occupancy-map voxel edge, metres (default: 1/150 of the object's box diagonal, coarser
    where the mapped box would need over 3 million voxels)."""
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    """Recorded frames flown ``known-free`` outside: the candidates placed in the known-free space beside the shells."""
    body_radius: float = CAMERA_BODY_M
    """``--body-radius``: the vehicle's (or hand-held camera's) radius, metres: the ball about each
    camera, and the capsule along the path between consecutive frames less than
    :data:`SWEPT_MAX_GAP_M` apart, are free (the vehicle was there)."""
    free_above: float | None = None
    """``--free-above H``: all space more than H metres above the ground is free (a site the pilot knows)."""
    free_box: tuple[float, float, float, float, float, float] | None = None
    """``--free-box``: a box ``xmin, ymin, zmin, xmax, ymax, zmax`` (input frame, metres) the user declares free."""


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
    frame: WorldFrame | None = None
    """The input's world frame and the rotation into the level frame planning used."""
    interest: Interest | None = None
    """The object the shells were placed around (level frame; None: the frames' own scene)."""
    below_ground: int = 0
    """Candidates left out because they lie below the ground plane."""
    scene_kind: str = "object"
    """``object`` or ``interior``."""
    scene_method: str = ""
    """How the scene kind was chosen."""
    fly: str = "recon"
    """Where the legs may go (``recon`` or ``known-free``)."""
    occupancy: OccupancyMap | None = None
    """The occupancy map of the frames (level frame), when one was built."""
    notes: list[str] = field(default_factory=list)
    """Warnings about the plan for the user, one line each."""
    declared_free: dict = field(default_factory=dict)
    """Voxels made free by the path swept between frames, ``--free-above`` and ``--free-box``."""
    choice: int | None = None
    scores: np.ndarray | None = None
    """(C,) float64 scorer value of every candidate (nan where not eligible)."""
    ranking: list[int] = field(default_factory=list)
    routes: dict = field(default_factory=dict)
    """Ranked candidate -> ``(P, 3)`` waypoints (level frame, start first) of its route around an
    obstacle, or None for a straight leg."""
    leg: dict = field(default_factory=dict)

    @property
    def outcome(self) -> str:
        """``next`` (a view to fly to), ``done`` (``--max-views`` or a budget spent, or every candidate
        captured) or ``stuck`` (views are left, but none is safely reachable): exit codes 0, 3 and 4."""
        if not self.done:
            return "next"
        return "done" if self.stop_reason.startswith(DONE_REASONS) else "stuck"


DONE_REASONS = ("max views reached", "time budget", "distance budget", "no candidate left")
"""Stop reasons that end a survey as planned (the rest: it is stuck)."""
STUCK_CODE, DONE_CODE = 4, 3
"""``nbvplan next``'s exit codes when there is no next view."""


def _meta_geometry(fs: FrameSet, meta: dict, shells: ShellConfig | None) -> tuple[np.ndarray, float, VoxelGrid, VoxelGrid, ShellConfig]:
    """Centre, radius, grids and shells of the scene the frames' ``nbvplan`` block records."""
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


def _interest(level: FrameSet, wf: WorldFrame, config: NextConfig) -> Interest:
    """The object the shells go around, in the level frame (``--roi``, ``--center``/``--radius``, else found)."""
    k = level.frames[0].intrinsics
    points, _ = surface_samples(level, stride=max(1, min(k.width, k.height) // PART_ROWS), normals=False)
    if len(points) == 0:
        raise PlanningError(f"the frames of '{level.source}' hold no valid depth; check the depth files and --depth-scale")
    lo, hi = bounds(points)
    if config.roi is not None:
        box_lo, box_hi = np.asarray(config.roi[:3], dtype=np.float64), np.asarray(config.roi[3:], dtype=np.float64)
        return Interest(wf.to_level(0.5 * (box_lo + box_hi)), 0.5 * float(np.linalg.norm(box_hi - box_lo)), "roi")
    if config.center is not None or config.radius is not None:
        center = wf.to_level(np.asarray(config.center, dtype=np.float64)) if config.center is not None else 0.5 * (lo + hi)
        radius = float(config.radius) if config.radius is not None else 0.5 * float(np.linalg.norm(hi - lo))
        return Interest(center, radius, "center/radius")
    ground_z = None if wf.ground is None else float(wf.to_level(wf.ground.normal * wf.ground.offset)[2])
    return object_of_interest(level, points, ground_z)


def _geometry(level: FrameSet, wf: WorldFrame, config: NextConfig) -> tuple[np.ndarray, float, VoxelGrid, VoxelGrid, ShellConfig, Interest | None]:
    """Centre, radius, reconstruction grid, planning grid and shells of the survey (level frame)."""
    meta = level.meta.get("scene", {}) if isinstance(level.meta.get("scene"), dict) else {}
    settings = (config.center, config.radius, config.voxel, config.score_voxel, config.roi)
    if meta and wf.identity and all(v is None for v in settings):
        return (*_meta_geometry(level, meta, config.shells), None)
    interest = _interest(level, wf, config)
    return (*_grids(interest, config), config.shells or ShellConfig(), interest)


def _grids(interest: Interest, config: NextConfig) -> tuple[np.ndarray, float, VoxelGrid, VoxelGrid]:
    """Centre, radius, reconstruction grid and planning grid about the region of interest (level frame)."""
    center, radius = interest.center, interest.radius
    if not np.isfinite(radius) or radius <= 0:
        raise InputError(f"radius {radius} is not a positive length; give --radius in metres")
    voxel = config.voxel if config.voxel is not None else snap_size(2.0 * radius * DEFAULT_VOXEL_REL)
    score = config.score_voxel if config.score_voxel is not None else snap_size(2.0 * radius * DEFAULT_SCORE_VOXEL_REL)
    block = GRID_BLOCK * min(voxel, score)  # the grids' corner: a whole block of the lattice, the same while the region moves within it
    grid, score_grid = grid_pair(np.round(center / block) * block, voxel, score)
    return center, radius, grid, score_grid


def snap_size(length: float, down: bool = False) -> float:
    """``length`` (metres, positive) rounded up (or ``down``) to a power of ``2 ** (1 / SIZE_STEPS)``."""
    rung = math.log2(length) * SIZE_STEPS
    return float(2.0 ** ((math.floor(rung) if down else math.ceil(rung)) / SIZE_STEPS))


def _cloud_box(fs: FrameSet) -> tuple[np.ndarray, np.ndarray]:
    """``(3,), (3,) float64`` corners of the bounding box of all the frames' back-projected points (or of the scan's cloud)."""
    pts = fs.cloud.points if fs.cloud is not None else np.concatenate([_points(f) for f in fs.frames])
    if len(pts) == 0:
        raise PlanningError(f"the frames of '{fs.source}' hold no valid depth; check the depth files and --depth-scale")
    return bounds(pts)


def cloud_center(fs: FrameSet) -> np.ndarray:
    """``(3,) float64`` centre of the bounding box of all the frames' back-projected points."""
    lo, hi = _cloud_box(fs)
    return 0.5 * (lo + hi)


def _points(frame) -> np.ndarray:
    return frame.world_points[0]


def _matches(frames_pos: np.ndarray, frames_rot: np.ndarray, cands: CandidateSet, tol: float) -> list[int]:
    """Candidate index each frame coincides with (same centre within ``tol`` and same axes), or -1."""
    out = []
    for p, r in zip(frames_pos, frames_rot):
        d = np.linalg.norm(cands.positions - p, axis=1)
        near = np.flatnonzero(d <= tol)  # several candidates may stand there, looking different ways
        same = [int(i) for i in near if np.allclose(cands.poses[i, :3, :3], r, atol=1e-6)]
        out.append(same[0] if same else -1)
    return out


def next_view(fs: FrameSet, config: NextConfig = NextConfig(), scorer=None, cache: FusionCache | None = None) -> NextView:
    """Reconstruct from ``fs``, score the candidates and pick the next view within the budget.

    ``cache``: where the fused state of earlier calls is read from and kept for its
    :meth:`~nbvplan.fusion_cache.FusionCache.save` (None: everything is fused here)."""
    scorer = scorer or make_scorer(config.policy, weights=config.weights, depth_noise=fs.simulated_noise)
    if scorer.needs_ground_truth:
        raise InputError(f"policy '{scorer.name}' needs the true mesh, which next does not have; use vin, coverage, random or uniform")
    if config.top < 1:
        raise InputError(f"--top {config.top} is not positive; give at least 1")
    up = config.up or ("z" if fs.meta.get("scene") else "auto")
    wf = world_frame(fs, up)
    fs = wf.level(fs)
    center, radius, grid, score_grid, shells, interest = _geometry(fs, wf, config)
    k = fs.frames[-1].intrinsics
    recorded = not fs.meta.get("scene")
    kind, method = _scene_kind(fs, interest, config, recorded)
    if kind == "interior" and interest is not None and interest.scene is not None and interest.method == "look-at part":
        interest = interest.as_scene()  # inside, the region is the whole scanned scene, not what the cameras looked at
        center, radius, grid, score_grid = _grids(interest, config)
    fly = config.budget.fly or ("known-free" if recorded and fs.cloud is None else "recon")
    if fly == "known-free" and fs.cloud is not None:
        raise InputError("--fly known-free needs depth frames to tell free space from unknown; a partial scan has none: give --fly recon")
    if kind == "interior" and fs.cloud is not None:
        raise InputError("--scene interior places candidates in the space the depth shows free; a partial scan has no depth: give --scene object")
    margin = config.budget.margin_m
    box, extents = None, None
    if fly == "known-free" or kind == "interior" or scorer.needs_occupancy:
        extents = _frame_extents(fs, cache)
        box = _map_box(extents, center, radius, kind, shells, k, config)
    if fs.cloud is not None:  # a partial scan: the cloud is the reconstruction
        occ = None
        if box is not None:  # its cameras' depth is empty: only the space they stood in is known free
            occ = box.empty()
            for f, extent in zip(fs.frames, extents):
                occ.add_frame(f, box.region(extent))
        poses = np.stack([f.pose for f in fs.frames])
        recon = Reconstruction.from_cloud(fs.cloud, poses, k, grid)
        score_recon = recon if score_grid is grid else Reconstruction.from_cloud(fs.cloud, poses, k, score_grid)
    else:
        fused = (cache or FusionCache(None)).fuse(fs.frames, extents, grid, score_grid, box)
        recon, score_recon, occ = fused.recon, fused.score_recon, fused.occupancy
    ground_z = _ground_height(wf, fs, recon)
    declared = {}
    if occ is not None and fs.cloud is None:
        occ, declared = _declared_free(occ, fs, wf, config, ground_z)
    notes = []
    if config.candidates is not None:
        given = config.candidates
        cands = CandidateSet(np.einsum("ij,njk->nik", wf.matrix, given.poses), given.intrinsics, wf.to_level(given.targets), given.shell)
    elif kind == "interior":
        standoff = max(config.free_space.standoff_m, margin)
        allowed = _free_positions(occ, ground_z, standoff)
        if len(allowed) == 0:  # a cramped start: stand where the clearance allows, and look around from there
            standoff = max(margin, occ.voxel)
            allowed = _free_positions(occ, ground_z, standoff)
            if len(allowed):
                notes.append(f"no space the frames show free lies {max(config.free_space.standoff_m, margin):g} m from every surface "
                             f"and from the unknown: the candidates stand {standoff:.2f} m from them")
        if len(allowed) == 0:
            raise PlanningError(
                f"no space the frames show free lies {standoff:g} m from every surface and from the unknown; "
                "give a smaller --clearance, capture more frames, or declare space free (--free-box, --free-above)"
            )
        cands = free_space_candidates(allowed, k, config.free_space, config.seed, height=float(np.median(fs.positions[:, 2])))
    else:
        cands = hemisphere_shells(center, radius, k, shells)
        if fly == "known-free" and recorded and occ is not None:  # and views from the space the frames show free
            allowed = _free_positions(occ, ground_z, margin + 0.5 * occ.voxel)  # legs' samples need a quarter voxel to spare
            frontier = occ.frontier()
            reach = float(shells.radii_for_shells().max()) * radius  # the survey's region: the ball the shells span
            allowed = allowed[np.linalg.norm(allowed - center, axis=1) <= reach]
            frontier = frontier[np.linalg.norm(frontier - center, axis=1) <= reach]
            explore = exploration_candidates(allowed, frontier, center, k, config.exploration, config.seed)
            cands = joined(cands, explore)
    scene = FrameScene(cands, grid.size, grid, center, radius, cands.intrinsics, score_grid.size, score_grid)
    if len(recon) == 0:
        raise PlanningError(f"the frames of '{fs.source}' hold no valid depth; check the depth files and --depth-scale")
    pos = fs.positions
    matched = _matches(pos, np.stack([f.pose[:3, :3] for f in fs.frames]), cands, 1e-6 * max(radius, 1.0))
    visited = np.zeros(len(cands), dtype=bool)
    visited[[m for m in matched if m >= 0]] = True
    state = PlanState(scene, recon, visited, [m for m in matched if m >= 0], None, frame_positions=pos, score_recon=score_recon, occupancy=occ)  # type: ignore[arg-type]
    budget = config.budget
    legs = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    spent = {"s": 0.0, "m": 0.0}
    for length in legs:
        spent["s"] += float(budget.leg_seconds(length))
        spent["m"] += float(length)
    out = NextView(scene, recon, len(fs), True, "", spent["s"], spent["m"], wf, interest, scene_kind=kind, scene_method=method, fly=fly,
                   occupancy=occ, notes=notes, declared_free=declared)
    if config.max_views is not None and len(fs) >= config.max_views:
        out.stop_reason = "max views reached"
        return out
    if wf.ground is not None and interest is not None:  # nobody flies under the floor (a recorded scene; a simulated one knows its own)
        under = cands.positions[:, 2] <= ground_z + (budget.clearance_m or 0.0)
        state.visited = state.visited | under
        out.below_ground = int(under.sum())
    if fly == "known-free" and occ is not None and budget.clearance_m:
        here = float(occ.clearance(state.position[None])[0])
        if here < budget.clearance_m:
            out.notes.append(
                f"the last camera stands {max(here, 0.0):.2f} m from space no frame has shown free, less than --clearance "
                f"{budget.clearance_m:g}: for their first {ESCAPE_MARGINS * budget.clearance_m:g} m legs need only stay inside "
                f"known-free space, and keep {budget.clearance_m:g} m after that"
            )
    reach = eligible_candidates(state, budget, spent, fly=fly)
    eligible = reach.mask
    hint = ("; declare space the pilot knows is free (--free-above H, --free-box), give a smaller --clearance, or pass --fly recon "
            "to fly through space no frame has seen yet" if fly == "known-free" else "")
    if not eligible.any():
        out.stop_reason = reach.reason + (hint if reach.reason.startswith("known-free") else "")
        return out
    scorer.reset(scene, config.seed)
    scores = np.asarray(scorer.score(state), dtype=np.float64)
    value = scores
    if budget.select == "gain-per-second":
        value = scores / np.maximum(budget.leg_seconds(reach.lengths), 1e-9)
    masked = np.where(~eligible | ~np.isfinite(value), -np.inf, value)
    picks = reach.best_flyable(masked, config.top)  # the best first, each with its route if it needs one
    if not picks:
        out.stop_reason = reach.reason or ("known-free: no route to a candidate keeps the clearance at the map's resolution" + hint if fly == "known-free"
                                           else "stuck: no eligible candidate has a finite score")
        return out
    best, route = picks[0]
    out.done, out.stop_reason, out.choice = False, "", best
    out.scores = np.where(eligible, scores, np.nan)
    out.ranking = [i for i, _ in picks]
    out.routes = dict(picks)
    way = route if route is not None else np.stack([state.position, cands.positions[best]])
    out.leg = leg_record(way, budget, recon.points, occ)
    return out


def _scene_kind(fs: FrameSet, interest: Interest | None, config: NextConfig, recorded: bool) -> tuple[str, str]:
    """``object`` or ``interior``, and how it was chosen."""
    kind = config.scene or ("auto" if recorded else "object")
    if kind != "auto":
        return kind, "--scene" if config.scene else "frames nbvplan wrote: object"
    if interest is None:
        return "object", "the frames' own scene: object"
    inside, why = seen_from_inside(fs, interest)
    return ("interior" if inside else "object"), f"auto: {why}"


def _frame_extents(fs: FrameSet, cache: FusionCache | None) -> np.ndarray:
    """``(F, 2, 3) float64`` box of each frame's points and camera (a partial scan's frames: of the cloud and the camera)."""
    if fs.cloud is not None:
        lo, hi = bounds(fs.cloud.points)
        return np.stack([np.stack([np.minimum(lo, p), np.maximum(hi, p)]) for p in fs.positions])
    return (cache or FusionCache(None)).extents(fs.frames)


def _map_box(extents: np.ndarray, center: np.ndarray, radius: float, kind: str, shells: ShellConfig, k, config: NextConfig) -> MapBox:
    """The occupancy map of the frames (level frame): over every frame's region (the box of its
    points and camera, the space the camera stood in, :data:`CAMERA_BODY_M`) and an object's
    shells, grown to whole :data:`MAP_BLOCK` blocks of the lattice."""
    lo, hi = extents[:, 0].min(axis=0), extents[:, 1].max(axis=0)
    shell_box = None
    if kind == "object":
        pos = hemisphere_shells(center, radius, k, shells).positions
        shell_box = (pos.min(axis=0), pos.max(axis=0))
        lo, hi = np.minimum(lo, shell_box[0]), np.maximum(hi, shell_box[1])
    voxel = map_voxel_size(lo, hi, config.map_voxel if config.map_voxel is not None else 2.0 * radius / 150.0)
    voxel = snap_size(map_voxel_size(lo - 2.0 * voxel, hi + 2.0 * voxel, voxel), down=True)  # finer, never coarser: known-free space is not lost
    ranges = [frame_region(e, voxel, config.body_radius) for e in extents]
    if shell_box is not None:
        ranges.append((np.floor(shell_box[0] / voxel).astype(np.int64) - 2, np.floor(shell_box[1] / voxel).astype(np.int64) + 3))
    lo_i = np.min([r[0] for r in ranges], axis=0) // MAP_BLOCK * MAP_BLOCK
    hi_i = -(-np.max([r[1] for r in ranges], axis=0) // MAP_BLOCK) * MAP_BLOCK
    return MapBox(tuple(int(x) for x in lo_i), tuple(int(x) for x in hi_i), voxel, config.body_radius)


def _ground_height(wf: WorldFrame, fs: FrameSet, recon: Reconstruction) -> float | None:
    """The ground's height in the level frame: the ground plane found, else for frames nbvplan wrote
    z = 0 (the scene's), else the lowest reconstructed point (None: no points)."""
    if wf.ground is not None:
        return float(wf.to_level(wf.ground.normal * wf.ground.offset)[2])
    if fs.meta.get("scene"):
        return 0.0
    return float(recon.points[:, 2].min()) if len(recon) else None


def _declared_free(occ: OccupancyMap, fs: FrameSet, wf: WorldFrame, config: NextConfig, ground_z: float | None) -> tuple[OccupancyMap, dict]:
    """The map with the space vouched for taken as free (a copy: the cached map stays the frames'
    own): the path swept between consecutive frames, ``--free-above``, ``--free-box``; and how many
    voxels each made free."""
    occ = occ.copy()
    out = {}
    pos = fs.positions
    swept = np.zeros(occ.shape, dtype=bool)
    if config.body_radius > 0:
        for a, b in zip(pos[:-1], pos[1:]):
            if np.linalg.norm(b - a) <= SWEPT_MAX_GAP_M:
                swept |= occ.capsule_mask(a, b, config.body_radius)
    out["swept_path"] = occ.declare_free(swept)
    if config.free_above is not None:
        if ground_z is None:
            raise PlanningError("--free-above needs the ground, and the frames show none; give --free-box instead")
        heights = occ.centres()[:, 2].astype(np.float64).reshape(occ.shape)
        out["free_above"] = occ.declare_free(heights > ground_z + config.free_above)
    if config.free_box is not None:
        lo, hi = np.asarray(config.free_box[:3]), np.asarray(config.free_box[3:])
        inp = wf.to_input(occ.centres().astype(np.float64)).reshape(*occ.shape, 3)
        out["free_box"] = occ.declare_free(np.all((inp >= lo) & (inp <= hi), axis=-1))
    return occ, out


def _free_positions(occ: OccupancyMap, ground_z: float | None, standoff: float) -> np.ndarray:
    """``(N, 3) float64`` centres of free voxels (every other one along each axis) at least
    ``standoff`` from anything not known free, and as high above the ground (level frame); may be empty."""
    idx = 2 * np.argwhere(occ.free_mask()[::2, ::2, ::2])  # every other voxel along each axis, in C order
    idx = idx[occ.centres_clear(idx, standoff)]
    pts = occ.origin + (idx + 0.5) * occ.voxel
    if ground_z is not None:
        pts = pts[pts[:, 2] >= ground_z + standoff]
    return pts


def _leg_document(leg: dict, to_input) -> dict:
    """The leg with its waypoints (if routed) in the input's frame."""
    if "waypoints" not in leg:
        return leg
    return {**leg, "waypoints": to_input(np.asarray(leg["waypoints"]))}


def next_document(nv: NextView, fs: FrameSet, config: NextConfig) -> dict:
    """The JSON ``next`` prints: the view to fly to (``camera_to_world``, OpenCV axes), the ranking,
    what was spent, the world frame and the object of interest; every pose and point in the input's
    own world frame."""
    c = nv.scene.candidates
    wf = nv.frame
    poses = c.poses if wf is None else wf.poses_to_input(c.poses)
    targets = c.targets if wf is None else wf.to_input(c.targets)

    def view(i: int) -> dict:
        return {
            "candidate": i,
            "camera_to_world": poses[i],
            "position": poses[i, :3, 3],
            "look_at": targets[i],
            "score": None if nv.scores is None else nv.scores[i],
        }

    def to_input(p):
        return p if wf is None else wf.to_input(p)

    interest = None
    if nv.interest is not None:
        it = nv.interest
        interest = {"method": it.method, "center": to_input(it.center), "radius_m": it.radius,
                    "look_at": None if it.look_at is None else to_input(it.look_at)}
    doc = {
        "frames": nv.frames,
        "source": str(fs.source),
        "format": fs.format or None,
        "policy": config.policy,
        "weights": config.weights,
        "done": nv.done,
        "outcome": nv.outcome,
        "stop_reason": nv.stop_reason or None,
        "points": len(nv.recon),
        "voxel_size_m": nv.scene.voxel_size,
        "score_voxel_size_m": nv.scene.score_voxel_size,
        "center": to_input(nv.scene.center),
        "radius_m": nv.scene.radius,
        "candidates": len(c),
        "world_frame": None if wf is None else {**wf.describe(), "input_to_level": wf.matrix},
        "object": interest,
        "below_ground": nv.below_ground,
        "scene": {"kind": nv.scene_kind, "method": nv.scene_method},
        "fly": nv.fly,
        "occupancy": None if nv.occupancy is None else {"voxel_m": nv.occupancy.voxel, **nv.occupancy.counts(), "declared_free": nv.declared_free},
        "spent": {"seconds": nv.spent_s, "metres": nv.spent_m},
        "budget": {"time_s": config.budget.time_s, "distance_m": config.budget.distance_m, "clearance_m": config.budget.clearance_m, "select": config.budget.select},
        "next": None if nv.choice is None else {**view(nv.choice), "intrinsics": c.intrinsics.to_dict(), "leg": _leg_document(nv.leg, to_input)},
        "ranking": [view(i) for i in nv.ranking],
        "notes": list(fs.notes) + ([] if wf is None else list(wf.notes)) + list(nv.notes),
        "conventions": CONVENTIONS if wf is None or wf.identity else {**CONVENTIONS, "world": "the input's own world frame (its up: world_frame.up), metres"},
    }
    return json_safe(doc)
