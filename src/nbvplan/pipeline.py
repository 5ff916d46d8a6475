"""From a mesh file and settings to written results: the library call behind ``nbvplan plan``."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Literal

from .budget import Budget
from .io import output_dir, write_json_atomic, write_text_atomic
from .mesh import Mesh, load_mesh
from .policy import PlanResult, Step, check_max_views, plan
from .report import poses_document, report_document, report_markdown
from .scene import Scene, SceneConfig
from .scoring import make_scorer

PLAN_OUTPUTS = ("poses.json", "cloud.ply", "report.json", "report.md", "report.html")


@dataclass(frozen=True)
class MeshOptions:
    """How a mesh file is read."""

    up: Literal["z", "y"] = "z"
    """The file's up axis."""
    scale_to: float | None = None
    """Rescale so the longest side has this length, metres."""


@dataclass(frozen=True)
class PlanConfig:
    """Everything one ``nbvplan plan`` run needs."""

    policy: str = "coverage"
    """Scorer name, see :data:`nbvplan.scoring.POLICIES`."""
    max_views: int = 20
    """Total views, base views included."""
    seed: int = 0
    """Seeds the base views and random choices."""
    mesh: MeshOptions = field(default_factory=MeshOptions)
    scene: SceneConfig = field(default_factory=SceneConfig)
    weights: str | None = None
    """VIN weights file (None: the shipped ones)."""
    budget: Budget = field(default_factory=Budget)
    """Time, distance and clearance limits and the selection rule."""
    candidates_file: str | None = None
    """A JSON list of candidate poses replacing the shells."""
    vin_mirror: bool = False
    """VIN scores each view as the mean over it and its mirror image (off: one pass, as the paper)."""


@dataclass
class PlanOutcome:
    result: PlanResult
    scene: Scene
    report: dict


def settings_dict(config: PlanConfig) -> dict:
    return dataclasses.asdict(config)


def build_scene(mesh: Mesh, config: PlanConfig) -> Scene:
    """The scene of a plan: the default shells, or the poses of ``config.candidates_file``."""
    cands = None
    if config.candidates_file:
        from .camera import Intrinsics
        from .candidates import load_candidates

        k = Intrinsics.from_fov(config.scene.width, config.scene.height, config.scene.fov_deg)
        cands = load_candidates(config.candidates_file, k, mesh.center)
    return Scene(mesh, config.scene, cands)


def run_plan(
    mesh: Mesh, config: PlanConfig, on_step: Callable[[Step], None] | None = None, scene: Scene | None = None, scorer=None
) -> PlanOutcome:
    """Plan ``config.max_views`` views over ``mesh`` with ``config.policy`` (or a ready ``scorer``)."""
    t0 = time.perf_counter()
    scorer = scorer or make_scorer(config.policy, weights=config.weights, mirror=config.vin_mirror)
    scene = scene or build_scene(mesh, config)
    check_max_views(config.max_views, len(scene.candidates))
    t1 = time.perf_counter()
    _ = scene.gt
    t2 = time.perf_counter()
    result = plan(scene, scorer, config.max_views, config.seed, on_step=on_step, budget=config.budget)
    t3 = time.perf_counter()
    timings = {
        "scene_setup_s": t1 - t0,
        "ground_truth_s": t2 - t1,
        "planning_s": t3 - t2,
        "total_s": t3 - t0,
        "renders": scene.renders,
    }
    report = report_document(result, scene, settings_dict(config), timings)
    return PlanOutcome(result, scene, report)


def plan_outputs(exports: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The names a plan writes into its ``--out`` folder with ``exports``."""
    from .export import EXPORT_OUTPUTS

    return PLAN_OUTPUTS + tuple(EXPORT_OUTPUTS[e] for e in exports)


def write_plan(outcome: PlanOutcome, out: str | Path, force: bool = False, exports: tuple[str, ...] = (), html: bool = True) -> Path:
    """Write poses.json, cloud.ply, report.json, report.md, report.html (and ``exports``) into ``out``, atomically."""
    from .export import write_exports

    with output_dir(out, plan_outputs(exports), force) as tmp:
        write_json_atomic(tmp / "poses.json", poses_document(outcome.result, outcome.scene))
        outcome.result.recon.write_ply(tmp / "cloud.ply")
        write_json_atomic(tmp / "report.json", outcome.report)
        write_text_atomic(tmp / "report.md", report_markdown(outcome.report))
        cands = outcome.scene.candidates
        if html:
            from .html_report import plan_html

            recon = outcome.result.recon
            poses = cands.poses[[s.candidate for s in outcome.result.steps]]
            page = plan_html(outcome.report, recon.points, recon.colors, poses, cands.intrinsics, outcome.scene.radius)
            write_text_atomic(tmp / "report.html", page)
        write_exports(tmp, exports, cands.poses[[s.candidate for s in outcome.result.steps]], cands.intrinsics)
    return Path(out)


FRAME_OUTPUTS = ("transforms.json", "depth", "images", "normals")


def frames_meta(scene: Scene) -> dict:
    """The ``nbvplan`` block of a simulated frames folder: what ``next`` needs to rebuild the scene."""
    return {"scene": scene.geometry()}


def save_frames(outcome: PlanOutcome, folder: str | Path, force: bool = False, depth_format: str = "npy", depth_scale: float = 1000.0) -> Path:
    """Write the plan's captures, in order, as a transforms.json folder that ``nbvplan next`` replays."""
    from .frames import write_frames

    scene = outcome.scene
    frames = [scene.render(s.candidate) for s in outcome.result.steps]
    with output_dir(folder, FRAME_OUTPUTS, force) as tmp:
        write_frames(tmp, frames, frames_meta(scene), depth_format, depth_scale)
    return Path(folder)


def capture_frames(scene: Scene, poses: list, folder: str | Path, depth_format: str = "npy", depth_scale: float = 1000.0) -> int:
    """Render ``poses`` over ``scene``'s mesh and append them to the frames folder; returns the frame count."""
    from .frames import append_frames

    k = scene.candidates.intrinsics
    frames = [scene.sensor.render(p, k) for p in poses]
    return append_frames(Path(folder), frames, frames_meta(scene), depth_format, depth_scale)


def plan_file(path: str | Path, config: PlanConfig, on_step=None) -> PlanOutcome:
    """Load the mesh at ``path`` (with ``config.mesh``) and plan over it."""
    return run_plan(load_mesh(path, config.mesh.up, config.mesh.scale_to), config, on_step)
