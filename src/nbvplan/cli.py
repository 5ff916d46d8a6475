"""The ``nbvplan`` command line: parse options, build a config, call the library, print."""

from __future__ import annotations

import functools
import json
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
            console().print("[red]interrupted; nothing was written[/]", markup=True)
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
VoxelOpt = Annotated[Optional[float], typer.Option("--voxel", help="Voxel edge in metres (default: bbox diagonal / 200).")]
TauOpt = Annotated[Optional[float], typer.Option("--tau", help="Metric threshold in metres (default: bbox diagonal / 100).")]
GTOpt = Annotated[GTChoice, typer.Option("--gt", help="Ground truth: surface visible from above the ground, or all of it.")]


def _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, tau, gt):
    from .candidates import ShellConfig
    from .errors import InputError
    from .scene import SceneConfig

    elev = _floats(elevation, "--elevation")
    if len(elev) != 2:
        raise InputError(f"--elevation '{elevation}' needs two numbers MIN,MAX in degrees, e.g. 10,80")
    if voxel is not None and not voxel > 0:
        raise InputError(f"--voxel {voxel} is not a positive length; give metres, e.g. 0.05")
    if tau is not None and not tau > 0:
        raise InputError(f"--tau {tau} is not a positive length; give metres, e.g. 0.05")
    shell_cfg = ShellConfig(candidates, shells, _floats(radii, "--radii"), elev[0], elev[1])
    return SceneConfig(width=width, height=height, fov_deg=fov, shells=shell_cfg, tau=tau, gt=gt.value, voxel=voxel)


@app.command()
@handle_errors
def plan(
    mesh: Annotated[Path, typer.Argument(help="Mesh file (OBJ, PLY, STL, OFF, GLB/GLTF).")],
    max_views: Annotated[int, typer.Option("--max-views", help="Total views, the 2 base views included.")] = 20,
    policy: Annotated[str, typer.Option("--policy", help="coverage, random, uniform or oracle.")] = "coverage",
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
    tau: TauOpt = None,
    gt: GTOpt = GTChoice.visible,
) -> None:
    """Plan views over MESH and write poses.json, cloud.ply, report.json and report.md."""
    from .io import check_output_dir
    from .mesh import load_mesh
    from .pipeline import PLAN_OUTPUTS, MeshOptions, PlanConfig, run_plan, write_plan
    from .policy import check_max_views
    from .scoring import make_scorer

    make_scorer(policy)  # an unknown policy fails before any work
    scene_cfg = _scene_config(candidates, shells, radii, elevation, width, height, fov, voxel, tau, gt)
    config = PlanConfig(policy=policy, max_views=max_views, seed=seed, mesh=MeshOptions(up.value, scale_to), scene=scene_cfg)
    check_max_views(max_views, candidates)
    m = load_mesh(mesh, config.mesh.up, config.mesh.scale_to)
    out = out or Path("runs") / m.name
    check_output_dir(out, PLAN_OUTPUTS, force)
    con = console()
    if quiet:
        outcome = run_plan(m, config)
    else:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[cd]}"), TimeElapsedColumn(), console=con, transient=False,
        ) as progress:
            task = progress.add_task(f"{policy} on {m.name}", total=max_views, cd="preparing")

            def on_step(step):
                progress.update(task, completed=step.step, cd=f"Chamfer {100 * step.metrics.chamfer:.2f} cm")

            outcome = run_plan(m, config, on_step)
    write_plan(outcome, out, force)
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
    policies: Annotated[str, typer.Option("--policies", help="Comma-separated policies to compare.")] = "coverage,random,uniform,oracle",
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
    tau: TauOpt = None,
    gt: GTOpt = GTChoice.visible,
) -> None:
    """Run several policies over every mesh with the same seeds; write evaluate.json and evaluate.md."""
    from .errors import InputError
    from .evaluation import EVALUATE_OUTPUTS, EvaluateConfig, evaluate as run_evaluate, find_meshes_with_categories, parse_policies, write_evaluation
    from .io import check_output_dir
    from .pipeline import MeshOptions
    from .policy import check_max_views

    if voxel is not None:
        raise InputError("--voxel is a per-mesh size; evaluate uses the relative default so meshes of any size compare")
    names = parse_policies(policies)
    seed_list = _ints(seeds, "--seeds")
    check_max_views(max_views, candidates)
    scene_cfg = _scene_config(candidates, shells, radii, elevation, width, height, fov, None, tau, gt)
    config = EvaluateConfig(names, seed_list, max_views, MeshOptions(up.value, scale_to), scene_cfg)
    check_output_dir(out, EVALUATE_OUTPUTS, force)
    total = len(find_meshes_with_categories(meshes)) * len(names) * len(seed_list)
    con = console()
    if quiet:
        doc = run_evaluate(meshes, config)
    else:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        with Progress(
            TextColumn("[bold]evaluate"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[last]}"),
            TimeElapsedColumn(), TimeRemainingColumn(), console=con,
        ) as progress:
            task = progress.add_task("evaluate", total=total, last="")
            finals: dict[str, float] = {}

            def on_run(run):
                cd = run["steps"][-1]["chamfer_cm"]
                progress.update(task, advance=1, last=f"{run['name']} {run['policy']}: {cd:.2f} cm")
                finals[run["policy"]] = finals.get(run["policy"], 0.0) + cd / len(seed_list)
                if run["policy"] == names[-1] and run["seed"] == seed_list[-1]:
                    parts = ", ".join(f"{p} {v:.2f}" for p, v in finals.items())
                    progress.console.print(f"{run['name']} ({run['category']}): Chamfer cm after {max_views} views: {parts}")
                    finals.clear()

            def on_skip(skip):
                progress.update(task, advance=len(names) * len(seed_list))
                progress.console.print(f"[yellow]skipped[/] {skip['reason']}")

            doc = run_evaluate(meshes, config, on_run, on_skip)
    write_evaluation(doc, out, force)
    if not quiet:
        _print_summary(doc)
        con.print(f"-> {out / 'evaluate.md'}")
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
    app()


if __name__ == "__main__":
    main()
