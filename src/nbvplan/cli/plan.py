"""``nbvplan plan``: plan views over a mesh and write the plan's folder."""

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from ..budget import Budget
from ..errors import InputError
from ..io import check_output_dir
from ..mesh import MeshOptions, check_mesh_path, load_mesh, mesh_warnings
from ..pipeline import FRAME_OUTPUTS, PlanConfig, build_scene, run_plan, save_frames
from ..policy import check_max_views
from ..scene import SceneConfig
from ..scoring import make_scorer
from .app import app, console, handle_errors
from .options import (
    DepthFormat,
    DepthFormatOpt,
    ForceOpt,
    JsonOpt,
    OrderChoice,
    Policy,
    QuietOpt,
    WeightsOpt,
    WrittenDepthScaleOpt,
    budget_options,
    mesh_options,
    parse_numbers,
    scene_options,
)


@app.command()
@handle_errors
@mesh_options
@scene_options
@budget_options
def plan(
    mesh: Annotated[Path, typer.Argument(help="Mesh file (OBJ, PLY, STL, OFF, GLB/GLTF).")],
    max_views: Annotated[int, typer.Option("--max-views", help="Total views, the 2 base views included.")] = 20,
    policy: Annotated[Policy, typer.Option("--policy", help="The policy that scores the candidates.")] = Policy.vin,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the base views and random choices.")] = 0,
    out: Annotated[Optional[Path], typer.Option("--out", help="Output folder (default runs/<mesh name>/).")] = None,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    weights: WeightsOpt = None,
    candidates_file: Annotated[Optional[Path], typer.Option("--candidates-file", help="JSON list of candidate poses (poses.json form) replacing the shells.")] = None,
    save_frames_to: Annotated[Optional[Path], typer.Option("--save-frames", help="Also write the captures as a transforms.json folder (replay with 'nbvplan next').")] = None,
    depth_format: DepthFormatOpt = DepthFormat.npy,
    depth_scale: WrittenDepthScaleOpt = 1000.0,
    export: Annotated[Optional[str], typer.Option("--export", help="Also write nerfstudio (camera files) and/or csv (waypoints), comma-separated.")] = None,
    html: Annotated[bool, typer.Option("--html/--no-html", help="Write report.html (3D view, plots, step table).")] = True,
    order: Annotated[Optional[OrderChoice], typer.Option("--order", help="Fly the chosen views as the shortest tour (legs kept at --clearance from the mesh, detours written), or in the greedy order they were chosen in [default: tour; greedy with --fly known-free, whose legs are checked as they are chosen].")] = None,
    start: Annotated[Optional[str], typer.Option("--start", help="Take-off point x,y,z of the tour, metres (default: the first base view).")] = None,
    ret: Annotated[bool, typer.Option("--return", help="The tour comes back to its start.")] = False,
    *,
    mesh_options: MeshOptions,
    scene_config: SceneConfig,
    budget: Budget,
) -> None:
    """Plan views over MESH and write poses.json, cloud.ply, report.json and report.md, report.html."""
    from ..export import parse_exports  # deferred, as the other output modules: every command's start-up stays short
    from ..outputs import plan_outputs, write_plan

    exports = parse_exports(export)
    take_off = None
    if start is not None:
        take_off = parse_numbers(start, "--start")
        if len(take_off) != 3:
            raise InputError(f"--start '{start}' needs three numbers x,y,z in metres")
    if order is None:
        order = OrderChoice("greedy" if budget.fly == "known-free" else "tour")
    elif order.value == "tour" and budget.fly == "known-free":
        raise InputError("--fly known-free checks each leg against what was known when it was chosen, so it flies the greedy order; leave out --order tour")
    if order.value == "greedy" and (take_off is not None or ret):
        raise InputError("--start and --return shape a tour; leave them out with --order greedy")
    if order.value == "greedy" and budget.mode == "tour":
        raise InputError("--budget-mode tour budgets the tour the plan is flown as; it needs --order tour")
    check_mesh_path(mesh)  # the cheap checks first: no heavy import before the input is known good
    if candidates_file is None:
        check_max_views(max_views, scene_config.candidate_count)
    out = out or Path("runs") / mesh.stem
    check_output_dir(out, plan_outputs(exports), force)
    if save_frames_to is not None:
        check_output_dir(save_frames_to, FRAME_OUTPUTS, force, "--save-frames")
    name = policy.value
    scorer = make_scorer(name, weights=weights, depth_noise=scene_config.depth_noise)  # an unknown policy or bad weights fail before any work
    config = PlanConfig(
        policy=name, max_views=max_views, seed=seed, mesh=mesh_options, scene=scene_config,
        weights=str(scorer.weights) if name == "vin" else None, budget=budget,
        candidates_file=str(candidates_file) if candidates_file else None,
        order=order.value, start=take_off, ret=ret,
    )
    m = load_mesh(mesh, mesh_options.up, mesh_options.scale_to)
    con = console()
    if mesh_options.up == "auto":
        con.print(f"--up auto: read {mesh.name} as {m.up_read}-up")
    for warning in mesh_warnings(m):
        con.print(f"warning: {warning}")
    scene = build_scene(m, config)  # a bad candidates file fails here, before any work
    check_max_views(max_views, len(scene.candidates))
    if quiet:
        outcome = run_plan(m, config, scene=scene, scorer=scorer)
    else:
        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[cd]}"), TimeElapsedColumn(), console=con, transient=False,
        ) as progress:
            task = progress.add_task(f"{name} on {m.name}", total=max_views, cd="preparing")

            def on_step(step):
                progress.update(task, completed=step.step, cd=f"Chamfer {100 * step.metrics.chamfer:.2f} cm")

            outcome = run_plan(m, config, on_step, scene=scene, scorer=scorer)
    write_plan(outcome, out, force, exports, html)
    if save_frames_to is not None:
        save_frames(outcome, save_frames_to, force, depth_format.value, depth_scale)
    final = outcome.report["final"]
    if not quiet:
        con.print(
            f"{len(outcome.result.steps)} views, Chamfer {final['chamfer_cm']:.2f} cm, coverage {final['coverage']:.1f} %, "
            f"F1 {final['f1']:.3f} ({outcome.result.stop_reason}) -> {out}"
        )
    if json_out:
        summary = {
            "mesh": str(mesh), "out": str(out), "policy": name, "seed": seed, "views": len(outcome.result.steps),
            "stop_reason": outcome.result.stop_reason, "chamfer_m": final["chamfer"], "coverage": final["coverage"],
            "f1": final["f1"], "travel_m": outcome.tour.length_m if outcome.tour else outcome.result.steps[-1].travel,
            "greedy_travel_m": outcome.result.steps[-1].travel, "seconds": outcome.report["timings"]["total_s"],
        }
        sys.stdout.write(json.dumps(summary) + "\n")

