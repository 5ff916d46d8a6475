"""``nbvplan capture``: render simulated frames of a mesh into a frames folder."""

from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from ..candidates import load_pose
from ..capture.transforms import frame_poses
from ..errors import InputError
from ..io import check_creatable
from ..mesh import MeshOptions, check_mesh_path, load_mesh, mesh_warnings
from ..pipeline import capture_frames
from ..policy import base_views as plan_base_views
from ..scene import Scene, SceneConfig
from .app import app, console, handle_errors
from .options import DepthFormat, DepthFormatOpt, WrittenDepthScaleOpt, mesh_options, sensor_scene_options


@app.command()
@handle_errors
@mesh_options
@sensor_scene_options
def capture(
    mesh: Annotated[Path, typer.Argument(help="Mesh file to render (the simulated world).")],
    out: Annotated[Path, typer.Option("--out", help="Frames folder; its transforms.json is created or appended to.")],
    pose: Annotated[Optional[Path], typer.Option("--pose", help="JSON pose: {camera_to_world}, {position, look_at}, or the output of 'nbvplan next --json'.")] = None,
    base_views: Annotated[bool, typer.Option("--base-views", help="Capture the two base views a plan with --seed starts from.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the base views.")] = 0,
    append: Annotated[bool, typer.Option("--append", help="Add the frames even if the folder already holds frames (--base-views) or the same pose (--pose).")] = False,
    depth_format: DepthFormatOpt = DepthFormat.npy,
    depth_scale: WrittenDepthScaleOpt = 1000.0,
    ground: Annotated[bool, typer.Option("--ground", help="Render a ground plane too, under the mesh out to 10 times its bounding radius, as a drone sees the ground around a building (the frames' nbvplan block still records the mesh's scene).")] = False,
    *,
    mesh_options: MeshOptions,
    scene_config: SceneConfig,
) -> None:
    """Render one simulated frame (or the two base views) of MESH into a frames folder."""
    if (pose is None) == (not base_views):
        raise InputError("give either --pose POSE.json or --base-views")
    poses = [load_pose(pose)] if pose is not None else None
    check_creatable(out)
    held = frame_poses(out)
    if not append and len(held):
        if base_views:
            raise InputError(f"'{out}' already holds {len(held)} frame(s); --base-views would add the base views again: pass --append to add them anyway, or give another --out")
        if any(np.allclose(poses[0], h, atol=1e-9) for h in held):
            raise InputError(f"'{out}' already holds a frame at this pose; pass --append to capture it again, or give another --pose")
    check_mesh_path(mesh)  # the cheap checks first: no heavy import before the input is known good
    m = load_mesh(mesh, mesh_options.up, mesh_options.scale_to)
    for warning in mesh_warnings(m):
        console().print(f"warning: {warning}")
    scene = Scene(m, scene_config)
    if poses is None:
        poses = [scene.candidates.poses[i] for i in plan_base_views(scene, seed)]
    sensor = None
    if ground:
        from ..capture.simulated import SimulatedSensor
        from ..mesh import with_ground

        sensor = SimulatedSensor(with_ground(m, 10.0 * scene.radius), scene_config.depth_noise, scene_config.noise_seed)
    n = capture_frames(scene, poses, out, depth_format.value, depth_scale, sensor)
    console().print(f"{len(poses)} frame(s) -> {out / 'transforms.json'} ({n} in all)")
