"""The ``nbvplan`` command line: parse options, build a config, call the library, print."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import __version__

app = typer.Typer(
    name="nbvplan",
    help="Next-best-view planning for 3D reconstruction (VIN-NBV and its baselines).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
generate_app = typer.Typer(help="Generate meshes (procedural houses).", no_args_is_help=True)
app.add_typer(generate_app, name="generate")
train_app = typer.Typer(help="Train VIN: oracle data, fitting, or the whole recipe.", no_args_is_help=True)
app.add_typer(train_app, name="train")

_console = None


def console():
    """The one rich console; human output goes to stderr so stdout stays clean for --json."""
    global _console
    if _console is None:
        from rich.console import Console

        _console = Console(stderr=True, highlight=False)
    return _console


class Up(str, Enum):
    z = "z"
    y = "y"


class GTChoice(str, Enum):
    visible = "visible"
    surface = "surface"


class AccuracyChoice(str, Enum):
    samples = "samples"
    surface = "surface"


def handle_errors(fn):
    """Turn the library's errors into one red line and the error's exit code (2 for bad input)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from .errors import NbvplanError

        try:
            return fn(*args, **kwargs)
        except NbvplanError as exc:
            console().print(f"[bold red]error:[/] {exc}", markup=True, soft_wrap=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            console().print("[red]interrupted; nothing half-written was left (evaluate and train data resume on a rerun)[/]", markup=True)
            raise typer.Exit(130) from None

    return wrapper


def _floats(text: str, what: str) -> tuple[float, ...]:
    from .errors import InputError

    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"{what} '{text}' is not a comma-separated list of numbers; give e.g. 1.5,2.0,2.5") from None
    if not vals:
        raise InputError(f"{what} is empty; give e.g. 1.5,2.0,2.5")
    return vals


def _ints(text: str, what: str) -> tuple[int, ...]:
    from .errors import InputError

    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"{what} '{text}' is not a comma-separated list of integers; give e.g. 0,1,2") from None
    if not vals:
        raise InputError(f"{what} is empty; give e.g. 0,1,2")
    return vals


# Options shared by plan and evaluate.
UpOpt = Annotated[Up, typer.Option("--up", help="Up axis of the mesh file; y rotates +Y onto +Z.")]
ScaleOpt = Annotated[Optional[float], typer.Option("--scale-to", help="Rescale so the longest side is this many metres.")]
CandOpt = Annotated[int, typer.Option("--candidates", help="Number of candidate views.")]
ShellsOpt = Annotated[int, typer.Option("--shells", help="Number of hemispherical shells.")]
RadiiOpt = Annotated[str, typer.Option("--radii", help="Shell radii as multiples of the bounding-sphere radius.")]
ElevOpt = Annotated[str, typer.Option("--elevation", help="Elevation range of the candidates in degrees, MIN,MAX.")]
WidthOpt = Annotated[int, typer.Option("--width", help="Image width, pixels.")]
HeightOpt = Annotated[int, typer.Option("--height", help="Image height, pixels.")]
FovOpt = Annotated[float, typer.Option("--fov", help="Horizontal field of view, degrees.")]
VoxelOpt = Annotated[Optional[float], typer.Option("--voxel", help="Reconstruction voxel edge in metres (default: bbox diagonal / 500).")]
ScoreVoxelOpt = Annotated[Optional[float], typer.Option("--score-voxel", help="Voxel edge of the planning cloud the scorers read, metres (default: bbox diagonal / 200; at least --voxel).")]
TauOpt = Annotated[Optional[float], typer.Option("--tau", help="Metric threshold in metres (default: bbox diagonal / 100).")]
GTOpt = Annotated[GTChoice, typer.Option("--gt", help="Ground truth: surface visible from above the ground, or all of it.")]
AccuracyOpt = Annotated[AccuracyChoice, typer.Option("--accuracy", help="Accuracy of a reconstruction point: distance to the mesh surface (exact), or to the nearest ground-truth sample (the paper's point-cloud Chamfer).")]
TimeOpt = Annotated[Optional[float], typer.Option("--time-budget", help="Flight time budget in seconds (plus capture times).")]
DistOpt = Annotated[Optional[float], typer.Option("--distance-budget", help="Travel distance budget in metres.")]
SpeedOpt = Annotated[str, typer.Option("--speed", help="Flight speed: 4mph, 1.8m/s, 6.5km/h.")]
CaptureOpt = Annotated[float, typer.Option("--capture-time", help="Seconds each capture costs against the time budget.")]
ClearOpt = Annotated[Optional[float], typer.Option("--clearance", help="Least distance each leg keeps from the reconstruction, metres.")]
SelectOpt = Annotated[str, typer.Option("--select", help="gain, or gain-per-second (score over leg and capture time).")]
NoiseOpt = Annotated[str, typer.Option("--depth-noise", help="Simulated depth noise: none, kinect or realsense.")]
NoiseSeedOpt = Annotated[int, typer.Option("--noise-seed", help="Seeds the depth noise (fixed per view and pose).")]
DepthFmtOpt = Annotated[str, typer.Option("--depth-format", help="Depth files written: npy (exact float), png (16-bit) or exr.")]
DepthScaleOpt = Annotated[Optional[float], typer.Option("--depth-scale", help="Integer depth units per metre (default: the file's own, else 1000).")]
WorkersOpt = Annotated[int, typer.Option("--workers", help="Meshes run in this many parallel processes.")]
RayOpt = Annotated[Optional[str], typer.Option("--ray", help="Run the meshes on Ray: local (a private instance), auto, or a cluster address (needs nbvplan[ray]).")]
WeightsOpt = Annotated[Optional[Path], typer.Option("--weights", help="VIN weights (.safetensors with its .json); default: the shipped ones.")]
MirrorOpt = Annotated[bool, typer.Option("--vin-mirror", help="VIN scores each view as the mean over it and its mirror image (one network batch of twice the candidates; off: the view alone, as the paper).")]
EpochsOpt = Annotated[int, typer.Option("--epochs", help="Training epochs.")]
HiddenOpt = Annotated[int, typer.Option("--hidden", help="Encoder channels (paper 256).")]
ClassesOpt = Annotated[int, typer.Option("--classes", help="Ordinal classes of the RRI labels, equal-frequency (the paper and the shipped weights: 15).")]
PoseOpt = Annotated[bool, typer.Option("--pose/--no-pose", help="VIN's MLP also reads F_pose, each candidate's place against the captures so far (off: the paper's input).")]
MembersOpt = Annotated[int, typer.Option("--members", help="An ensemble of this many VINs, member k fitted on its own at one thread with the fit's seed + k (train all: seed 0); the policy averages their scores (1: one VIN, as the paper).")]
LrOpt = Annotated[float, typer.Option("--lr", help="AdamW learning rate (cosine annealed).")]
StageWeightOpt = Annotated[str, typer.Option("--stage-weight", help="Loss weights of capture stages, e.g. '3=3,4=3,5=3' (the shipped recipe's; stage = views before the decision; others 1).")]
CategoryWeightOpt = Annotated[str, typer.Option("--category-weight", help="Loss weights of mesh categories of the dataset, e.g. 'buildings-flightgear=3' (others 1; on top of --stage-weight).")]
POracleOpt = Annotated[float, typer.Option("--p-oracle", help="Share of the rollouts' steps that follow the oracle.")]
PCoverageOpt = Annotated[float, typer.Option("--p-coverage", help="Share of the steps that follow coverage (the rest of oracle, coverage and --p-vin is random).")]
PVinOpt = Annotated[float, typer.Option("--p-vin", help="Share of the steps that follow the VIN of --vin-weights (a DAgger round: states VIN meets itself, oracle labels).")]
TrajectoriesOpt = Annotated[int, typer.Option("--trajectories", help="Capture trajectories per mesh, each from its own random base views; they share the per-mesh oracle set-up.")]
VinWeightsOpt = Annotated[Optional[Path], typer.Option("--vin-weights", help="Weights of the VIN that steers the --p-vin steps.")]


def _shell_config(candidates, shells, radii, elevation):
    from .candidates import ShellConfig
    from .errors import InputError

    elev = _floats(elevation, "--elevation")
    if len(elev) != 2:
        raise InputError(f"--elevation '{elevation}' needs two numbers MIN,MAX in degrees, e.g. 10,80")
    return ShellConfig(candidates, shells, _floats(radii, "--radii"), elev[0], elev[1])


def _check_voxels(voxel, score_voxel) -> None:
    from .errors import InputError

    if voxel is not None and not voxel > 0:
        raise InputError(f"--voxel {voxel} is not a positive length; give metres, e.g. 0.05")
    if score_voxel is not None and not score_voxel > 0:
        raise InputError(f"--score-voxel {score_voxel} is not a positive length; give metres, e.g. 0.1")


def _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, score_voxel, tau, gt, depth_noise="none", noise_seed=0, accuracy=AccuracyChoice.surface):
    from .errors import InputError
    from .scene import SceneConfig

    shell_cfg = _shell_config(candidates, shells, radii, elevation)
    _check_voxels(voxel, score_voxel)
    if tau is not None and not tau > 0:
        raise InputError(f"--tau {tau} is not a positive length; give metres, e.g. 0.05")
    from .noise import noise_model

    noise_model(depth_noise)  # an unknown name fails here
    return SceneConfig(
        width=width, height=height, fov_deg=fov, shells=shell_cfg, tau=tau, gt=gt.value, voxel=voxel, score_voxel=score_voxel,
        depth_noise=depth_noise, noise_seed=noise_seed, accuracy=accuracy.value,
    )


def _depth_format(fmt: str) -> str:
    from .errors import InputError
    from .frames import DEPTH_FORMATS

    if fmt not in DEPTH_FORMATS:
        raise InputError(f"unknown --depth-format '{fmt}'; choose one of: {', '.join(DEPTH_FORMATS)}")
    return fmt


@app.command()
@handle_errors
def plan(
    mesh: Annotated[Path, typer.Argument(help="Mesh file (OBJ, PLY, STL, OFF, GLB/GLTF).")],
    max_views: Annotated[int, typer.Option("--max-views", help="Total views, the 2 base views included.")] = 20,
    policy: Annotated[str, typer.Option("--policy", help="vin, coverage, random, uniform or oracle.")] = "vin",
    seed: Annotated[int, typer.Option("--seed", help="Seeds the base views and random choices.")] = 0,
    out: Annotated[Optional[Path], typer.Option("--out", help="Output folder (default runs/<mesh name>/).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite results already in --out.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print a one-line JSON summary to stdout.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")] = False,
    up: UpOpt = Up.z,
    scale_to: ScaleOpt = None,
    candidates: CandOpt = 120,
    shells: ShellsOpt = 3,
    radii: RadiiOpt = "1.5,2.0,2.5",
    elevation: ElevOpt = "10,80",
    width: WidthOpt = 512,
    height: HeightOpt = 512,
    fov: FovOpt = 60.0,
    voxel: VoxelOpt = None,
    score_voxel: ScoreVoxelOpt = None,
    tau: TauOpt = None,
    gt: GTOpt = GTChoice.visible,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    weights: WeightsOpt = None,
    vin_mirror: MirrorOpt = False,
    time_budget: TimeOpt = None,
    distance_budget: DistOpt = None,
    speed: SpeedOpt = "4mph",
    capture_time: CaptureOpt = 0.0,
    clearance: ClearOpt = None,
    select: SelectOpt = "gain",
    candidates_file: Annotated[Optional[Path], typer.Option("--candidates-file", help="JSON list of candidate poses (poses.json form) replacing the shells.")] = None,
    depth_noise: NoiseOpt = "none",
    noise_seed: NoiseSeedOpt = 0,
    save_frames: Annotated[Optional[Path], typer.Option("--save-frames", help="Also write the captures as a transforms.json folder (replay with 'nbvplan next').")] = None,
    depth_format: DepthFmtOpt = "npy",
    depth_scale: Annotated[float, typer.Option("--depth-scale", help="Depth units per metre of --depth-format png.")] = 1000.0,
    export: Annotated[Optional[str], typer.Option("--export", help="Also write nerfstudio (camera files) and/or csv (waypoints), comma-separated.")] = None,
    html: Annotated[bool, typer.Option("--html/--no-html", help="Write report.html (3D view, plots, step table).")] = True,
) -> None:
    """Plan views over MESH and write poses.json, cloud.ply, report.json and report.md, report.html."""
    from .budget import Budget, parse_speed
    from .export import parse_exports
    from .io import check_output_dir
    from .mesh import load_mesh
    from .pipeline import FRAME_OUTPUTS, MeshOptions, PlanConfig, build_scene, plan_outputs, run_plan, save_frames as write_frames, write_plan
    from .policy import check_max_views
    from .scoring import make_scorer

    budget = Budget(time_budget, distance_budget, parse_speed(speed), capture_time, clearance, select)
    exports = parse_exports(export)
    _depth_format(depth_format)
    scorer = make_scorer(policy, weights=weights, mirror=vin_mirror)  # an unknown policy or bad weights fail before any work
    scene_cfg = _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, score_voxel, tau, gt, depth_noise, noise_seed, accuracy)
    config = PlanConfig(
        policy=policy, max_views=max_views, seed=seed, mesh=MeshOptions(up.value, scale_to), scene=scene_cfg,
        weights=str(scorer.weights) if policy == "vin" else None, budget=budget,
        candidates_file=str(candidates_file) if candidates_file else None, vin_mirror=vin_mirror,
    )
    if candidates_file is None:
        check_max_views(max_views, candidates)
    m = load_mesh(mesh, config.mesh.up, config.mesh.scale_to)
    scene = build_scene(m, config)  # a bad candidates file fails here, before any work
    check_max_views(max_views, len(scene.candidates))
    out = out or Path("runs") / m.name
    check_output_dir(out, plan_outputs(exports), force)
    if save_frames is not None:
        check_output_dir(save_frames, FRAME_OUTPUTS, force)
    con = console()
    if quiet:
        outcome = run_plan(m, config, scene=scene, scorer=scorer)
    else:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[cd]}"), TimeElapsedColumn(), console=con, transient=False,
        ) as progress:
            task = progress.add_task(f"{policy} on {m.name}", total=max_views, cd="preparing")

            def on_step(step):
                progress.update(task, completed=step.step, cd=f"Chamfer {100 * step.metrics.chamfer:.2f} cm")

            outcome = run_plan(m, config, on_step, scene=scene, scorer=scorer)
    write_plan(outcome, out, force, exports, html)
    if save_frames is not None:
        write_frames(outcome, save_frames, force, depth_format, depth_scale)
    final = outcome.report["final"]
    if not quiet:
        con.print(
            f"{len(outcome.result.steps)} views, Chamfer {final['chamfer_cm']:.2f} cm, coverage {final['coverage']:.1f} %, "
            f"F1 {final['f1']:.3f} ({outcome.result.stop_reason}) -> {out}"
        )
    if json_out:
        summary = {
            "mesh": str(mesh), "out": str(out), "policy": policy, "seed": seed, "views": len(outcome.result.steps),
            "stop_reason": outcome.result.stop_reason, "chamfer_m": final["chamfer"], "coverage": final["coverage"],
            "f1": final["f1"], "travel_m": outcome.result.steps[-1].travel, "seconds": outcome.report["timings"]["total_s"],
        }
        sys.stdout.write(json.dumps(summary) + "\n")


@app.command()
@handle_errors
def evaluate(
    meshes: Annotated[list[Path], typer.Argument(help="Mesh files or folders (searched recursively).")],
    policies: Annotated[str, typer.Option("--policies", help="Comma-separated policies to compare.")] = "vin,coverage,random,uniform,oracle",
    max_views: Annotated[int, typer.Option("--max-views", help="Total views per plan.")] = 20,
    seeds: Annotated[str, typer.Option("--seeds", help="Comma-separated seeds, shared by all policies.")] = "0",
    out: Annotated[Path, typer.Option("--out", help="Output folder for evaluate.json and evaluate.md.")] = Path("runs/evaluate"),
    force: Annotated[bool, typer.Option("--force", help="Overwrite results already in --out.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one line of JSON to stdout.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")] = False,
    up: UpOpt = Up.z,
    scale_to: ScaleOpt = None,
    candidates: CandOpt = 120,
    shells: ShellsOpt = 3,
    radii: RadiiOpt = "1.5,2.0,2.5",
    elevation: ElevOpt = "10,80",
    width: WidthOpt = 512,
    height: HeightOpt = 512,
    fov: FovOpt = 60.0,
    voxel: VoxelOpt = None,
    score_voxel: ScoreVoxelOpt = None,
    tau: TauOpt = None,
    gt: GTOpt = GTChoice.visible,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    weights: WeightsOpt = None,
    vin_mirror: MirrorOpt = False,
    time_budgets: Annotated[Optional[str], typer.Option("--time-budgets", help="A time-budget sweep in seconds, e.g. 15,30,45,60 (no view cap).")] = None,
    clearances: Annotated[str, typer.Option("--clearances", help="Clearances compared in the sweep, metres (0: none), e.g. 0,1.")] = "0",
    select: Annotated[str, typer.Option("--select", help="Selection rules compared in the sweep: gain,gain-per-second.")] = "gain",
    speed: SpeedOpt = "4mph",
    capture_time: CaptureOpt = 0.0,
    depth_noise: NoiseOpt = "none",
    noise_seed: NoiseSeedOpt = 0,
    workers: WorkersOpt = 1,
    ray: RayOpt = None,
    html: Annotated[bool, typer.Option("--html/--no-html", help="Also write report.html and plots/ (matplotlib, plotly).")] = True,
    categories: Annotated[Optional[Path], typer.Option("--categories", help="Manifest JSON giving each mesh file's category (default: its sub-folder).")] = None,
) -> None:
    """Run several policies over every mesh with the same seeds; write evaluate.json and evaluate.md.

    Each mesh's result is stored in OUT/meshes/ as it finishes; rerunning an interrupted
    evaluation with the same settings picks up where it stopped.
    """
    from .evaluation import EvaluateConfig, evaluate as run_evaluate, evaluate_outputs, find_meshes_with_categories, parse_policies, write_evaluation
    from .io import check_output_dir
    from .pipeline import MeshOptions
    from .policy import check_max_views

    names = parse_policies(policies)
    seed_list = _ints(seeds, "--seeds")
    check_max_views(max_views, candidates)
    scene_cfg = _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, score_voxel, tau, gt, depth_noise, noise_seed, accuracy)
    if "vin" in names:
        from .scoring import make_scorer

        weights = make_scorer("vin", weights=weights).weights  # bad weights fail before any work
    from .budget import Budget, parse_speed

    sweep = _floats(time_budgets, "--time-budgets") if time_budgets else ()
    clear = _floats(clearances, "--clearances")
    selects = tuple(x.strip() for x in select.split(",") if x.strip())
    for tb in sweep or (None,):
        for c in clear:
            for sel in selects:
                Budget(time_s=tb, clearance_m=c or None, select=sel)  # bad values fail before any work
    config = EvaluateConfig(
        names, seed_list, max_views, MeshOptions(up.value, scale_to), scene_cfg, str(weights) if weights else None,
        sweep, clear, selects, parse_speed(speed), capture_time, vin_mirror,
    )
    from .parallel import check_backend

    check_backend(workers, ray)
    check_output_dir(out, evaluate_outputs(html), force)
    per_mesh = len(names) * len(seed_list) * max(1, len(sweep) * len(clear) * len(selects))
    total = len(find_meshes_with_categories(meshes, categories)) * per_mesh
    store = out / "meshes"
    con = console()
    if quiet:
        doc = run_evaluate(meshes, config, workers=workers, ray_address=ray, store=store, categories=categories)
    else:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        with Progress(
            TextColumn("[bold]evaluate"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"), TextColumn("{task.fields[last]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=con,
        ) as progress:
            task = progress.add_task("evaluate", total=total, last="")

            def on_mesh(res):
                runs = res["runs"]
                if res["skipped"]:
                    progress.update(task, advance=per_mesh)
                    progress.console.print(f"[yellow]skipped[/] {res['skipped']['reason']}")
                    return
                progress.update(task, advance=len(runs), last=runs[-1]["name"])
                finals: dict[str, list[float]] = {}
                for r in runs:
                    finals.setdefault(r["policy"], []).append(r["steps"][-1]["chamfer_cm"])
                parts = ", ".join(f"{p} {sum(v) / len(v):.2f}" for p, v in finals.items())
                tag = " [dim](resumed)[/]" if res["resumed"] else ""
                progress.console.print(f"{runs[0]['name']} ({runs[0]['category']}): final Chamfer cm {parts}{tag}")

            doc = run_evaluate(meshes, config, workers=workers, ray_address=ray, store=store, on_mesh=on_mesh, categories=categories)
    write_evaluation(doc, out, force, html=html)
    if not quiet:
        if doc["summary"]:
            _print_summary(doc)
        con.print(f"-> {out / 'evaluate.md'}" + (f", {out / 'report.html'}" if html else ""))
    if json_out:
        sys.stdout.write(json.dumps({"out": str(out), "meshes": doc["meshes"], "summary": doc["summary"]}) + "\n")


def _print_summary(doc: dict) -> None:
    from rich.table import Table

    summary = doc["summary"]
    policies = list(summary)
    table = Table(title=f"mean Chamfer distance (cm) over {doc['meshes']} meshes; coverage % in brackets")
    table.add_column("views", justify="right")
    for p in policies:
        table.add_column(p, justify="right")
    for i, v in enumerate(summary[policies[0]]["views"]):
        table.add_row(str(v), *(f"{summary[p]['chamfer_cm'][i]:.2f} ({summary[p]['coverage'][i]:.0f})" for p in policies))
    console().print(table)


@app.command("next")
@handle_errors
def next_cmd(
    frames: Annotated[Path, typer.Argument(help="A transforms.json (or its folder), or an Open3D/Redwood folder (depth/, trajectory.log).")],
    policy: Annotated[str, typer.Option("--policy", help="vin, coverage, random or uniform (the oracle needs the mesh).")] = "vin",
    top: Annotated[int, typer.Option("--top", help="How many ranked candidates to list.")] = 5,
    max_views: Annotated[Optional[int], typer.Option("--max-views", help="No next view once this many frames are in.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the random policy.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as one line of JSON to stdout.")] = False,
    cloud: Annotated[Optional[Path], typer.Option("--cloud", help="Also write the fused reconstruction (with colours, if the frames have them) as PLY.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --cloud file.")] = False,
    center: Annotated[Optional[str], typer.Option("--center", help="Centre of the candidate shells x,y,z in metres (default: the frames' scene, else the cloud's box).")] = None,
    radius: Annotated[Optional[float], typer.Option("--radius", help="Bounding radius the shell radii multiply, metres.")] = None,
    candidates: CandOpt = 120,
    shells: ShellsOpt = 3,
    radii: RadiiOpt = "1.5,2.0,2.5",
    elevation: ElevOpt = "10,80",
    voxel: VoxelOpt = None,
    score_voxel: ScoreVoxelOpt = None,
    candidates_file: Annotated[Optional[Path], typer.Option("--candidates-file", help="JSON list of candidate poses replacing the shells.")] = None,
    depth_scale: DepthScaleOpt = None,
    weights: WeightsOpt = None,
    vin_mirror: MirrorOpt = False,
    time_budget: TimeOpt = None,
    distance_budget: DistOpt = None,
    speed: SpeedOpt = "4mph",
    capture_time: CaptureOpt = 0.0,
    clearance: ClearOpt = None,
    select: SelectOpt = "gain",
) -> None:
    """Print the next view to capture after FRAMES: pose, position, look-at, score and the ranking.

    Exits 0 with a next view, 3 when there is none (the budget or --max-views is spent), 2 on bad input.
    """
    from .budget import Budget, parse_speed
    from .candidates import load_candidates
    from .errors import InputError
    from .frames import read_frames
    from .scoring import make_scorer
    from .survey import NextConfig, next_document, next_view

    budget = Budget(time_budget, distance_budget, parse_speed(speed), capture_time, clearance, select)
    scorer = make_scorer(policy, weights=weights, mirror=vin_mirror)
    c = None
    if center is not None:
        c = _floats(center, "--center")
        if len(c) != 3:
            raise InputError(f"--center '{center}' needs three numbers x,y,z in metres")
    if radius is not None and not radius > 0:
        raise InputError(f"--radius {radius} is not a positive length; give metres")
    if max_views is not None and max_views < 1:
        raise InputError(f"--max-views {max_views} is not positive")
    _check_voxels(voxel, score_voxel)
    shell_given = (candidates, shells, radii, elevation) != (120, 3, "1.5,2.0,2.5", "10,80")
    shell_cfg = _shell_config(candidates, shells, radii, elevation) if shell_given else None
    fs = read_frames(frames, depth_scale)
    cands = None
    if candidates_file is not None:
        from .survey import cloud_center

        centre = c if c is not None else cloud_center(fs)  # the default look-at of entries without one
        cands = load_candidates(candidates_file, fs.frames[-1].intrinsics, centre)
    cfg = NextConfig(
        policy=policy, weights=str(scorer.weights) if policy == "vin" else None, vin_mirror=vin_mirror, top=top, seed=seed, max_views=max_views,
        budget=budget, center=c, radius=radius, shells=shell_cfg, voxel=voxel, score_voxel=score_voxel, candidates=cands,
    )
    if cloud is not None and cloud.exists() and not force:
        from .errors import OutputExistsError

        raise OutputExistsError(f"'{cloud}' exists; pass --force to overwrite it or give another --cloud")
    nv = next_view(fs, cfg, scorer)
    doc = next_document(nv, fs, cfg)
    if cloud is not None:
        from .io import write_atomic

        write_atomic(cloud, nv.recon.write_ply)
    con = console()
    if nv.done:
        con.print(f"{nv.frames} frames, {len(nv.recon)} points: no next view ({nv.stop_reason})")
    else:
        from rich.table import Table

        nxt = doc["next"]
        fmt = lambda v: ", ".join(f"{x:.3f}" for x in v)  # noqa: E731
        con.print(
            f"{nv.frames} frames, {len(nv.recon)} points (voxel {nv.scene.voxel_size:.3f} m), spent {nv.spent_s:.1f} s / {nv.spent_m:.1f} m\n"
            f"next: candidate {nxt['candidate']}, score {nxt['score']:.4g}, position ({fmt(nxt['position'])}), "
            f"look-at ({fmt(nxt['look_at'])}), leg {nv.leg['length_m']:.2f} m"
        )
        table = Table(title=f"top {len(doc['ranking'])} of {doc['candidates']} candidates ({policy})")
        for col in ("rank", "candidate", "score", "position (m)"):
            table.add_column(col, justify="right")
        for r, v in enumerate(doc["ranking"], start=1):
            table.add_row(str(r), str(v["candidate"]), f"{v['score']:.4g}", fmt(v["position"]))
        con.print(table)
    if json_out:
        sys.stdout.write(json.dumps(doc) + "\n")
    if nv.done:
        raise typer.Exit(3)


@app.command()
@handle_errors
def capture(
    mesh: Annotated[Path, typer.Argument(help="Mesh file to render (the simulated world).")],
    out: Annotated[Path, typer.Option("--out", help="Frames folder; its transforms.json is created or appended to.")],
    pose: Annotated[Optional[Path], typer.Option("--pose", help="JSON pose: {camera_to_world}, {position, look_at}, or the output of 'nbvplan next --json'.")] = None,
    base_views: Annotated[bool, typer.Option("--base-views", help="Capture the two base views a plan with --seed starts from.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the base views.")] = 0,
    up: UpOpt = Up.z,
    scale_to: ScaleOpt = None,
    candidates: CandOpt = 120,
    shells: ShellsOpt = 3,
    radii: RadiiOpt = "1.5,2.0,2.5",
    elevation: ElevOpt = "10,80",
    width: WidthOpt = 512,
    height: HeightOpt = 512,
    fov: FovOpt = 60.0,
    voxel: VoxelOpt = None,
    score_voxel: ScoreVoxelOpt = None,
    depth_noise: NoiseOpt = "none",
    noise_seed: NoiseSeedOpt = 0,
    depth_format: DepthFmtOpt = "npy",
    depth_scale: Annotated[float, typer.Option("--depth-scale", help="Depth units per metre of --depth-format png.")] = 1000.0,
) -> None:
    """Render one simulated frame (or the two base views) of MESH into a frames folder."""
    from .candidates import load_pose
    from .errors import InputError
    from .mesh import load_mesh
    from .pipeline import capture_frames
    from .policy import base_views as plan_base_views
    from .scene import Scene

    if (pose is None) == (not base_views):
        raise InputError("give either --pose POSE.json or --base-views")
    _depth_format(depth_format)
    scene_cfg = _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, score_voxel, None, GTChoice.visible, depth_noise, noise_seed)
    poses = [load_pose(pose)] if pose is not None else None
    scene = Scene(load_mesh(mesh, up.value, scale_to), scene_cfg)
    if poses is None:
        poses = [scene.candidates.poses[i] for i in plan_base_views(scene, seed)]
    n = capture_frames(scene, poses, out, depth_format, depth_scale)
    console().print(f"{len(poses)} frame(s) -> {out / 'transforms.json'} ({n} in all)")


@generate_app.command("houses")
@handle_errors
def generate_houses(
    count: Annotated[int, typer.Option("--count", help="How many houses.")] = 10,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("houses"),
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first house; house i uses seed + i.")] = 0,
    fmt: Annotated[str, typer.Option("--format", help="File format: obj, ply, stl, off or glb.")] = "obj",
    force: Annotated[bool, typer.Option("--force", help="Overwrite houses already in --out.")] = False,
) -> None:
    """Write COUNT procedural houses (with fences, walls and trees around them) to OUT."""
    from .errors import InputError
    from .houses import generate_house, write_mesh
    from .io import output_dir

    if count < 1:
        raise InputError(f"--count {count} is not positive; give at least 1")
    if fmt not in ("obj", "ply", "stl", "off", "glb"):
        raise InputError(f"unknown format '{fmt}'; choose one of: obj, ply, stl, off, glb")
    names = tuple(f"house_{seed + i:04d}.{fmt}" for i in range(count))
    with output_dir(out, names, force) as tmp:
        for i, name in enumerate(names):
            write_mesh(generate_house(seed + i), tmp / name)
    console().print(f"{count} houses -> {out}")


def _check_fit_settings(epochs: int, hidden: int, members: int, lr: float, classes: int) -> None:
    """The sizes, number of classes and learning rate ``train fit`` and ``train all`` share."""
    from .errors import InputError

    if epochs < 1 or hidden < 8 or members < 1:
        raise InputError("--epochs and --members must be at least 1 and --hidden at least 8")
    if classes < 2:
        raise InputError(f"--classes {classes} leaves nothing to rank; give at least 2 (the paper: 15)")
    if not (lr > 0 and math.isfinite(lr)):
        raise InputError(f"--lr {lr} is not a positive number; give e.g. --lr 1e-3")


@train_app.command("data")
@handle_errors
def train_data(
    meshes: Annotated[list[Path], typer.Argument(help="Mesh files or folders (searched recursively).")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder (shards and manifest.json); reruns resume.")] = Path("runs/dataset"),
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes.")] = 2,
    stages: Annotated[int, typer.Option("--stages", help="Capture stages recorded per trajectory.")] = 9,
    trajectories: TrajectoriesOpt = 1,
    val_every: Annotated[int, typer.Option("--val-every", help="Every n-th mesh goes to the validation split.")] = 5,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the trajectories.")] = 0,
    gt_max_points: Annotated[int, typer.Option("--gt-max-points", help="Ground-truth points per mesh for the labels.")] = 150_000,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    p_oracle: POracleOpt = 0.5,
    p_coverage: PCoverageOpt = 0.25,
    p_vin: PVinOpt = 0.0,
    vin_weights: VinWeightsOpt = None,
    ray: RayOpt = None,
) -> None:
    """Roll out oracle trajectories and store VIN features with exact oracle RRI labels."""
    from .errors import InputError
    from .evaluation import find_meshes_with_categories
    from .scene import SceneConfig
    from .training import DataConfig, assign_splits, build_dataset, steered_config

    from .parallel import check_backend

    if workers < 1 or val_every < 2:
        raise InputError("--workers must be at least 1 and --val-every at least 2")
    check_backend(workers, ray)
    data = steered_config(DataConfig(stages=stages, trajectories=trajectories, seed=seed), vin_weights, p_vin, p_oracle, p_coverage)
    listed = assign_splits(find_meshes_with_categories(meshes), val_every)
    con = console()
    manifest = build_dataset(
        listed, out, data, workers,
        lambda e: con.print(f"{e['mesh']} ({e['split']}): {e['samples']} samples, {e['seconds']:.0f} s"),
        SceneConfig(gt_max_points=gt_max_points, accuracy=accuracy.value), ray_address=ray,
    )
    con.print(f"{len(manifest['meshes'])} meshes -> {out}")


@train_app.command("fit")
@handle_errors
def train_fit(
    dataset: Annotated[list[Path], typer.Argument(help="Dataset folders made by 'nbvplan train data'; several are fitted as one (e.g. a DAgger round: the base dataset and one made with --p-vin).")],
    out: Annotated[Path, typer.Option("--out", help="Weights file (.safetensors; a .json is written beside it).")] = Path("weights/vin.safetensors"),
    epochs: EpochsOpt = 14,
    lr: LrOpt = 1e-3,
    hidden: HiddenOpt = 32,
    classes: ClassesOpt = 15,
    members: MembersOpt = 1,
    pose: PoseOpt = False,
    workers: Annotated[int, typer.Option("--workers", help="Ensemble members fitted side by side in this many processes.")] = 1,
    device: Annotated[str, typer.Option("--device", help="auto, cpu or cuda.")] = "auto",
    labels: Annotated[str, typer.Option("--labels", help="Label z-score over each capture 'stage' (the paper, the shipped weights) or each decision's candidates ('view').")] = "stage",
    listwise: Annotated[float, typer.Option("--listwise", help="Weight of the listwise term added to the CORAL loss (0: CORAL alone).")] = 0.0,
    temperature: Annotated[float, typer.Option("--temperature", help="Temperature of the listwise target (on the RRI z-score).")] = 0.5,
    seed: Annotated[int, typer.Option("--seed", help="Seeds the initial weights and the batch order.")] = 0,
    mirror_augment: Annotated[bool, typer.Option("--mirror-augment", help="Mirror each training batch with probability 1/2 (see --vin-mirror).")] = False,
    stage_weight: StageWeightOpt = "",
    category_weight: CategoryWeightOpt = "",
    weight_decay: Annotated[float, typer.Option("--weight-decay", help="AdamW's decoupled weight decay.")] = 1e-2,
    dropout: Annotated[float, typer.Option("--dropout", help="Dropout probability on the rank MLP's hidden layers while training (0: none, as the paper and the shipped weights).")] = 0.0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing weights.")] = False,
) -> None:
    """Train VIN with the CORAL loss on a dataset and write the weights.

    Data-parallel over processes or machines with torch DDP: launch it with torchrun, e.g.
    torchrun --nproc-per-node 2 -m nbvplan.cli train fit DATASET (add --nnodes and --rdzv-endpoint
    for several machines).
    """
    from .errors import InputError, OutputExistsError
    from .model import save_weights
    from .parallel import check_backend
    from .training import FitConfig, fit

    if out.exists() and not force:
        raise OutputExistsError(f"weights '{out}' exist; pass --force to overwrite them or give another --out")
    _check_fit_settings(epochs, hidden, members, lr, classes)
    check_backend(workers, None)
    if labels not in ("stage", "view"):
        raise InputError(f"--labels {labels!r} is unknown; use 'stage' or 'view'")
    if listwise < 0 or temperature <= 0:
        raise InputError("--listwise must be at least 0 and --temperature above 0")
    if not weight_decay >= 0 or not 0 <= dropout < 1:
        raise InputError(f"--weight-decay must be at least 0 and --dropout in [0, 1); got {weight_decay} and {dropout}")
    con = console()
    show = _epoch_printer(con) if os.environ.get("RANK", "0") == "0" else None
    fit_cfg = FitConfig(
        epochs=epochs, lr=lr, device=device, labels=labels, listwise=listwise, temperature=temperature, seed=seed,
        mirror_augment=mirror_augment, stage_weights=_stage_weights(stage_weight),
        category_weights=_category_weights(category_weight), weight_decay=weight_decay,
    )
    from .training import dataset_channels, open_datasets

    channels = dataset_channels(open_datasets(dataset))  # 11 for 'train data'; an experiment's may hold more
    model_cfg = dataclasses.replace(_vin_config(hidden, members, pose, classes), dropout=dropout, in_channels=channels)
    bundle = fit(dataset, model_cfg, fit_cfg, show, workers)
    bundle.meta["command"] = "nbvplan train fit " + " ".join(sys.argv[3:])
    if os.environ.get("RANK", "0") == "0":  # under torchrun, rank 0 writes
        save_weights(bundle, out)
        con.print(f"-> {out}")


def _vin_config(hidden: int, members: int, pose: bool, classes: int):
    from .features import POSE_FEATURES
    from .model import VINConfig

    return VINConfig(hidden=hidden, members=members, pose=POSE_FEATURES if pose else 0, classes=classes)


def _stage_weights(text: str) -> tuple[tuple[int, float], ...]:
    """'3=3,4=2' -> ((3, 3.0), (4, 2.0)); InputError naming the bad part."""
    return _keyed_weights(text, "--stage-weight", "STAGE", "an integer >= 1", "'3=3,4=3'", _stage_key)


def _category_weights(text: str) -> tuple[tuple[str, float], ...]:
    """'buildings-flightgear=3' -> (('buildings-flightgear', 3.0),); InputError naming the bad part."""
    return _keyed_weights(text, "--category-weight", "CATEGORY", "a name in the dataset", "'buildings-flightgear=3'", lambda k: k or None)


def _stage_key(text: str) -> int | None:
    try:
        stage = int(text)
    except ValueError:
        return None
    return stage if stage >= 1 else None


def _keyed_weights(text: str, option: str, what: str, rule: str, example: str, key) -> tuple:
    """'K=W,K=W' -> sorted ((key(K), float(W)), ...): weights >= 0; InputError naming the bad part."""
    from .errors import InputError

    pairs = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, weight = part.partition("=")
        try:
            value = float(weight)
        except ValueError:
            value = float("nan")
        k = key(name.strip())
        if k is None or not (value >= 0 and math.isfinite(value)):
            raise InputError(f"{option} part {part!r} is not {what}=WEIGHT ({what.lower()} {rule}, weight a number >= 0), e.g. {example}")
        pairs.append((k, value))
    if len({k for k, _ in pairs}) < len(pairs):
        raise InputError(f"{option} names a {what.lower()} twice; give each once")
    return tuple(sorted(pairs))


def _epoch_printer(con):
    def show(e):
        if "epoch" not in e:
            con.print(f"data: {e['mesh']} ({e['split']}) {e['samples']} samples, {e['seconds']:.0f} s")
            return
        v = e["val"] or {}
        member = f"member {e['member']} " if "member" in e else ""
        con.print(
            f"{member}epoch {e['epoch']}: loss {e['train_loss']:.3f} (first quarter {e['train_loss_first_quarter']:.3f}, "
            f"last {e['train_loss_last_quarter']:.3f}); val loss {v.get('loss', float('nan')):.3f}, "
            f"Spearman {v.get('spearman', float('nan')):.3f}, top-1 in oracle top-5 {v.get('top1_in_oracle_top5', float('nan')):.2f}, "
            f"top-1 RRI / best {v.get('top1_rri_share', float('nan')):.2f} "
            f"[{e['seconds']:.0f} s]"
        )

    return show


@train_app.command("all")
@handle_errors
def train_all_cmd(
    out: Annotated[Path, typer.Option("--out", help="Working folder (houses, dataset); reruns resume.")] = Path("runs/train"),
    weights: Annotated[Path, typer.Option("--weights", help="Where to write the weights.")] = Path("weights/vin.safetensors"),
    real: Annotated[Optional[Path], typer.Option("--real", help="Folder of real mesh sub-folders to add (e.g. ../shared/meshes).")] = None,
    houses: Annotated[int, typer.Option("--houses", help="Procedural training houses.")] = 120,
    real_count: Annotated[int, typer.Option("--real-count", help="Real meshes taken from --real.")] = 36,
    workers: Annotated[int, typer.Option("--workers", help="Parallel processes for the data step and the ensemble members.")] = 2,
    epochs: EpochsOpt = 14,
    hidden: HiddenOpt = 32,
    classes: ClassesOpt = 15,
    members: MembersOpt = 1,
    pose: PoseOpt = False,
    stage_weight: StageWeightOpt = "",
    category_weight: CategoryWeightOpt = "",
    lr: LrOpt = 1e-3,
    accuracy: AccuracyOpt = AccuracyChoice.surface,
    trajectories: TrajectoriesOpt = 1,
    p_oracle: POracleOpt = 0.5,
    p_coverage: PCoverageOpt = 0.25,
    p_vin: PVinOpt = 0.0,
    vin_weights: VinWeightsOpt = None,
    quick: Annotated[bool, typer.Option("--quick", help="2 meshes, 1 epoch: a smoke test of the recipe.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing weights.")] = False,
) -> None:
    """Generate houses, roll out oracle data and fit VIN: the recipe of the shipped weights."""
    from .errors import OutputExistsError
    from .training import DataConfig, FitConfig, TrainAllConfig, steered_config, train_all

    if weights.exists() and not force:
        raise OutputExistsError(f"weights '{weights}' exist; pass --force to overwrite them or give another --weights")
    _check_fit_settings(epochs, hidden, members, lr, classes)
    data = steered_config(DataConfig(trajectories=trajectories), vin_weights, p_vin, p_oracle, p_coverage)
    cfg = TrainAllConfig(
        houses=houses, real_root=str(real) if real else None, real_count=real_count, workers=workers,
        accuracy=accuracy.value, data=data, fit=FitConfig(
            epochs=epochs, lr=lr, stage_weights=_stage_weights(stage_weight), category_weights=_category_weights(category_weight),
        ),
        quick=quick,
    )
    con = console()
    bundle = train_all(cfg, out, weights, _vin_config(hidden, members, pose, classes), "nbvplan train " + " ".join(sys.argv[2:]), _epoch_printer(con))
    sec = bundle.meta["seconds"]
    con.print(f"-> {weights} (generate {sec['generate']:.0f} s, data {sec['data']:.0f} s, fit {sec['fit']:.0f} s)")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"nbvplan {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")] = False,
) -> None:
    """Next-best-view planning for 3D reconstruction."""


def main() -> None:
    from .parallel import keep_freed_memory

    keep_freed_memory()
    app()


if __name__ == "__main__":
    main()
