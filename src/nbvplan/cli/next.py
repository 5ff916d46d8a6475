"""``nbvplan next``: the next view to capture after the frames recorded so far."""

import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from ..budget import Budget
from ..candidates import FreeSpaceConfig, ShellConfig, load_candidates
from ..capture.formats import read_frames
from ..capture.frame import ReadOptions
from ..errors import InputError, OutputExistsError
from ..fusion_cache import FusionCache
from ..io import check_creatable, write_atomic
from ..scoring import make_scorer, policy_names
from ..survey import CAMERA_BODY_M, DONE_CODE, STUCK_CODE, NextConfig, cloud_center, next_document, next_view
from .app import app, console, handle_errors
from .options import (
    GRID_OPTIONS,
    NextSceneChoice,
    Policy,
    UpChoice,
    WeightsOpt,
    budget_options,
    check_grid,
    next_shell_options,
    parse_box,
    parse_numbers,
    positive_length,
    read_options,
)

VoxelOpt, ScoreVoxelOpt = GRID_OPTIONS["voxel"][0], GRID_OPTIONS["score_voxel"][0]


@app.command("next")
@handle_errors
@read_options
@next_shell_options
@budget_options
def next_cmd(
    frames: Annotated[Path, typer.Argument(help="A transforms.json (or its folder), a TUM RGB-D sequence, an Open3D/Redwood folder, or a folder of depth images with --poses and --intrinsics.")],
    policy: Annotated[Policy, typer.Option("--policy", help=f"The policy ({', '.join(policy_names(ground_truth=False))}; the oracle needs the mesh).")] = Policy.vin,
    top: Annotated[int, typer.Option("--top", help="How many ranked candidates to list.")] = 5,
    max_views: Annotated[Optional[int], typer.Option("--max-views", help="No next view once this many frames are in.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the random policy.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as one line of JSON to stdout.")] = False,
    cloud: Annotated[Optional[Path], typer.Option("--cloud", help="Also write the fused reconstruction (with colours, if the frames have them) as PLY.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --cloud file.")] = False,
    center: Annotated[Optional[str], typer.Option("--center", help="Centre of the candidate shells x,y,z in metres, in the frames' world (default: the frames' scene, else the object of interest).")] = None,
    radius: Annotated[Optional[float], typer.Option("--radius", help="Bounding radius the shell radii multiply, metres.")] = None,
    voxel: VoxelOpt = None,
    score_voxel: ScoreVoxelOpt = None,
    candidates_file: Annotated[Optional[Path], typer.Option("--candidates-file", help="JSON list of candidate poses replacing the shells.")] = None,
    up: Annotated[Optional[UpChoice], typer.Option("--up", help="Up axis of the frames' world, or auto: estimated from the cameras and the floor [default: z for frames nbvplan wrote, else auto].")] = None,
    roi: Annotated[Optional[str], typer.Option("--roi", help="Box around the object of interest, xmin,ymin,zmin,xmax,ymax,zmax in metres, in the frames' world (default: the part of the scan above the ground nearest where the cameras looked).")] = None,
    scene: Annotated[Optional[NextSceneChoice], typer.Option("--scene", help="object: candidate shells around the object of interest; interior: candidates in the space the frames show free, looking around; auto: interior when most cameras stand inside the scanned scene's box [default: object for frames nbvplan wrote, else auto].")] = None,
    standoff: Annotated[float, typer.Option("--standoff", help="Least distance of an interior's candidates from anything not known free, metres.")] = FreeSpaceConfig().standoff_m,
    weights: WeightsOpt = None,
    body_radius: Annotated[float, typer.Option("--body-radius", help="The vehicle's (or hand-held camera's) radius, metres: a ball about each camera and the path between frames up to 1 m apart are taken as free.")] = CAMERA_BODY_M,
    free_above: Annotated[Optional[float], typer.Option("--free-above", help="Take all space more than H metres above the ground as free (a site the pilot knows to be clear above H).")] = None,
    free_box: Annotated[Optional[str], typer.Option("--free-box", help="A box the pilot knows to be free, xmin,ymin,zmin,xmax,ymax,zmax in metres, in the frames' world.")] = None,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Neither read nor write the cache kept in .nbvplan-cache/ beside the frames (estimated normals, the fused state of the frames of the last call).")] = False,
    *,
    read_options: ReadOptions,
    shell_config: Optional[ShellConfig],
    budget: Budget,
) -> None:
    """Print the next view to capture after FRAMES: pose, position, look-at, score and the ranking.

    Exits 0 with a next view; 3 when the survey is done (--max-views or a budget is spent); 4 when it
    is stuck (views are left, but none is reachable safely: the JSON's stop_reason says why and what to
    pass); 2 on bad input.
    """
    if budget.mode == "tour":
        raise InputError("--budget-mode tour is for plans flown as a tour; a survey in progress flies leg by leg: leave it out")
    name = policy.value
    scorer = make_scorer(name, weights=weights) if weights is not None else None  # bad weights fail before the frames are read
    c = None
    if center is not None:
        c = parse_numbers(center, "--center")
        if len(c) != 3:
            raise InputError(f"--center '{center}' needs three numbers x,y,z in metres")
    positive_length(radius, "--radius", "5")
    if max_views is not None and max_views < 1:
        raise InputError(f"--max-views {max_views} is not positive")
    check_grid(voxel, score_voxel)
    if not (standoff >= 0 and standoff < float("inf")):
        raise InputError(f"--standoff {standoff} is not a distance; give metres, e.g. 0.6")
    if not (body_radius >= 0 and body_radius < float("inf")):
        raise InputError(f"--body-radius {body_radius} is not a distance; give metres, e.g. 0.2 (0: nothing but the frames' depth is free)")
    if free_above is not None and not (free_above >= 0 and free_above < float("inf")):
        raise InputError(f"--free-above {free_above} is not a height; give metres above the ground, e.g. 30")
    declared_box = None if free_box is None else parse_box(free_box, "--free-box")
    box = None if roi is None else parse_box(roi, "--roi")
    if cloud is not None and cloud.exists() and not force:
        raise OutputExistsError(f"'{cloud}' exists; pass --force to overwrite it or give another --cloud")
    if cloud is not None:
        check_creatable(cloud.parent, "--cloud")
    fs = read_frames(frames, replace(read_options, cache=not no_cache))
    scorer = scorer or make_scorer(name, depth_noise=fs.simulated_noise)  # VIN: the shipped weights for the sensor the frames record
    cands = None
    if candidates_file is not None:
        centre = c if c is not None else cloud_center(fs)  # the default look-at of entries without one
        cands = load_candidates(candidates_file, fs.frames[-1].intrinsics, centre)
    cfg = NextConfig(
        policy=name, weights=str(scorer.weights) if name == "vin" else None, top=top, seed=seed, max_views=max_views,
        budget=budget, center=c, radius=radius, shells=shell_config, voxel=voxel, score_voxel=score_voxel, candidates=cands,
        up=None if up is None else up.value, roi=box, scene=None if scene is None else scene.value,
        free_space=FreeSpaceConfig(standoff_m=standoff), body_radius=body_radius, free_above=free_above, free_box=declared_box,
    )
    fusion = FusionCache(None if fs.normal_cache is None else fs.normal_cache.folder)
    nv = next_view(fs, cfg, scorer, fusion)
    doc = next_document(nv, fs, cfg)
    if cloud is not None:
        rotation = None if nv.frame is None else nv.frame.rotation.T
        write_atomic(cloud, lambda p: nv.recon.write_ply(p, rotation))
    if fs.normal_cache is not None:
        fs.normal_cache.save()
    fusion.save()
    con = console()
    if fusion.reused:
        con.print(f"cache: the fused state of the first {fusion.reused} of {len(fs)} frames reused")
    for note in doc["notes"]:
        con.print(f"warning: {note}" if not note.startswith("up from") else note)
    wf, obj = doc["world_frame"], doc["object"]
    if wf is not None and nv.frame is not None and not nv.frame.identity:
        ground = "" if wf["ground"] is None else f", ground {-wf['ground']['offset_m']:.2f} m along -up from the origin"
        con.print(f"up ({', '.join(f'{x:.3f}' for x in wf['up'])}) from {wf['method']}{ground}")
    con.print(f"scene: {doc['scene']['kind']} ({doc['scene']['method']}); flying {doc['fly']}")
    if obj is not None:
        con.print(f"object of interest ({obj['method']}): centre ({', '.join(f'{x:.2f}' for x in obj['center'])}), radius {obj['radius_m']:.2f} m")
    if nv.done:
        con.print(f"{nv.frames} frames, {len(nv.recon)} points: no next view, {nv.outcome} ({nv.stop_reason})")
    else:
        nxt = doc["next"]

        def fmt(v):
            return ", ".join(f"{x:.3f}" for x in v)

        con.print(
            f"{nv.frames} frames, {len(nv.recon)} points (voxel {nv.scene.voxel_size:.3f} m), spent {nv.spent_s:.1f} s / {nv.spent_m:.1f} m\n"
            f"next: candidate {nxt['candidate']}, score {nxt['score']:.4g}, position ({fmt(nxt['position'])}), "
            f"look-at ({fmt(nxt['look_at'])}), leg {nv.leg['length_m']:.2f} m"
        )
        table = Table(title=f"top {len(doc['ranking'])} of {doc['candidates']} candidates ({name})")
        for col in ("rank", "candidate", "score", "position (m)"):
            table.add_column(col, justify="right")
        for r, v in enumerate(doc["ranking"], start=1):
            table.add_row(str(r), str(v["candidate"]), f"{v['score']:.4g}", fmt(v["position"]))
        con.print(table)
    if json_out:
        sys.stdout.write(json.dumps(doc) + "\n")
    if nv.done:
        raise typer.Exit(DONE_CODE if nv.outcome == "done" else STUCK_CODE)
