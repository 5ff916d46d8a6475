"""From a mesh file and settings to written results: the library call behind ``nbvplan plan``."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .budget import Budget
from .camera import Intrinsics
from .candidates import load_candidates
from .capture.transforms import append_frames, write_frames
from .io import output_dir
from .mesh import Mesh, MeshOptions
from .policy import PlanResult, Step, check_max_views, plan
from .results import report_document
from .scene import Scene, SceneConfig
from .scoring import make_scorer
from .tour import Order, Tour, plan_tour


@dataclass(frozen=True)
class PlanConfig:
    """Everything one ``nbvplan plan`` run needs."""

    policy: str = "coverage"
    """Scorer name, a key of :data:`nbvplan.scoring.SCORERS`."""
    max_views: int = 20
    """Total views, base views included."""
    seed: int = 0
    """Seeds the base views and random choices."""
    mesh: MeshOptions = field(default_factory=MeshOptions)
    scene: SceneConfig = field(default_factory=SceneConfig)
    weights: str | None = None
    """VIN weights file (None: the shipped ones for the sensor's noise model, see
    :func:`nbvplan.scoring.vin.resolve_weights`)."""
    budget: Budget = field(default_factory=Budget)
    """Time, distance and clearance limits and the selection rule."""
    candidates_file: str | None = None
    """A JSON list of candidate poses replacing the shells."""
    order: Order = "greedy"
    """How the chosen views are flown: in greedy order, or as the shortest tour (:mod:`nbvplan.tour`)."""
    start: tuple[float, float, float] | None = None
    """Take-off point of the tour, metres (None: the first base view)."""
    ret: bool = False
    """The tour comes back to its start."""


@dataclass
class PlanOutcome:
    """A finished plan: the result, the scene it was planned over and its ``report.json`` document."""

    result: PlanResult
    scene: Scene
    report: dict
    tour: Tour | None = None
    """The flying order, when the plan is flown as a tour."""


def settings_dict(config: PlanConfig) -> dict:
    """The settings as ``report.json`` records them."""
    return dataclasses.asdict(config)


def build_scene(mesh: Mesh, config: PlanConfig) -> Scene:
    """The scene of a plan: the default shells, or the poses of ``config.candidates_file``."""
    cands = None
    if config.candidates_file:
        k = Intrinsics.from_fov(config.scene.width, config.scene.height, config.scene.fov_deg)
        cands = load_candidates(config.candidates_file, k, mesh.center)
    return Scene(mesh, config.scene, cands)


def run_plan(
    mesh: Mesh, config: PlanConfig, on_step: Callable[[Step], None] | None = None, scene: Scene | None = None, scorer=None
) -> PlanOutcome:
    """Plan ``config.max_views`` views over ``mesh`` with ``config.policy`` (or a ready ``scorer``)."""
    t0 = time.perf_counter()
    scorer = scorer or make_scorer(config.policy, weights=config.weights, depth_noise=config.scene.depth_noise)
    scene = scene or build_scene(mesh, config)
    check_max_views(config.max_views, len(scene.candidates))
    t1 = time.perf_counter()
    _ = scene.gt
    t2 = time.perf_counter()
    result = plan(scene, scorer, config.max_views, config.seed, on_step=on_step, budget=config.budget)
    t3 = time.perf_counter()
    tour = flight_tour(result, scene, config) if config.order == "tour" else None
    t4 = time.perf_counter()
    timings = {
        "scene_setup_s": t1 - t0,
        "ground_truth_s": t2 - t1,
        "planning_s": t3 - t2,
        "total_s": t4 - t0,
        "renders": scene.renders,
    }
    if tour is not None:
        timings["tour_s"] = t4 - t3
    report = report_document(result, scene, settings_dict(config), timings, tour)
    return PlanOutcome(result, scene, report, tour)


def flight_tour(result: PlanResult, scene: Scene, config: PlanConfig) -> Tour:
    """The shortest tour through a plan's views, its legs clear of the true mesh and of the final
    reconstruction by the plan's clearance (:func:`nbvplan.tour.plan_tour`)."""
    from scipy.spatial import cKDTree  # deferred: SciPy's import is slow

    cands = scene.candidates
    idx = [s.candidate for s in result.steps]
    clearance = config.budget.clearance_m
    tree = cKDTree(result.recon.points) if len(result.recon) else None

    def distance(points: np.ndarray) -> np.ndarray:
        d = scene.sensor.distance(points)
        return d if tree is None else np.minimum(d, tree.query(points)[0])

    start = None if config.start is None else np.asarray(config.start, dtype=np.float64)
    return plan_tour(idx, cands.positions, distance if clearance else None, clearance, start, config.ret, result.tour_order)


FRAME_OUTPUTS = ("transforms.json", "depth", "images", "normals")


def frames_meta(scene: Scene) -> dict:
    """The ``nbvplan`` block of a simulated frames folder: what ``next`` needs to rebuild the scene."""
    return {"scene": scene.geometry()}


def save_frames(outcome: PlanOutcome, folder: str | Path, force: bool = False, depth_format: str = "npy", depth_scale: float = 1000.0) -> Path:
    """Write the plan's captures, in order, as a transforms.json folder that ``nbvplan next`` replays."""
    scene = outcome.scene
    frames = [scene.render(s.candidate) for s in outcome.result.steps]
    with output_dir(folder, FRAME_OUTPUTS, force) as tmp:
        write_frames(tmp, frames, frames_meta(scene), depth_format, depth_scale)
    return Path(folder)


def capture_frames(scene: Scene, poses: list, folder: str | Path, depth_format: str = "npy", depth_scale: float = 1000.0, sensor=None) -> int:
    """Render ``poses`` over ``scene``'s mesh (or the world of ``sensor``, a
    :class:`~nbvplan.capture.simulated.SimulatedSensor`) and append them to the frames folder;
    returns the frame count."""
    k = scene.candidates.intrinsics
    frames = [(sensor or scene.sensor).render(p, k) for p in poses]
    return append_frames(Path(folder), frames, frames_meta(scene), depth_format, depth_scale)
