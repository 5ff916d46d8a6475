"""``nbvplan evaluate``: several policies over many meshes with the same seeds, and the tables."""

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from ..budget import Budget, parse_speed
from ..evaluation import EvaluateConfig, parse_policies
from ..evaluation import evaluate as run_evaluate
from ..io import check_output_dir
from ..mesh import MeshOptions
from ..mesh_files import find_meshes_with_categories
from ..parallel import check_backend
from ..policy import check_max_views
from ..scene import SceneConfig
from ..scoring import SCORERS, make_scorer
from .app import app, console, handle_errors
from .options import (
    CAPTURE_TIME_OPTION,
    SPEED_OPTION,
    FlyChoice,
    ForceOpt,
    JsonOpt,
    QuietOpt,
    RayOpt,
    WeightsOpt,
    WorkersOpt,
    mesh_options,
    parse_numbers,
    scene_options,
)

SweepSpeedOpt, CaptureTimeOpt = SPEED_OPTION[0], CAPTURE_TIME_OPTION[0]


@app.command()
@handle_errors
@mesh_options
@scene_options
def evaluate(
    meshes: Annotated[list[Path], typer.Argument(help="Mesh files or folders (searched recursively).")],
    policies: Annotated[str, typer.Option("--policies", help=f"Comma-separated policies to compare, of: {', '.join(SCORERS)}.")] = ",".join(SCORERS),
    max_views: Annotated[int, typer.Option("--max-views", help="Total views per plan.")] = 20,
    seeds: Annotated[str, typer.Option("--seeds", help="Comma-separated seeds, shared by all policies.")] = "0",
    out: Annotated[Path, typer.Option("--out", help="Output folder for evaluate.json and evaluate.md.")] = Path("runs/evaluate"),
    force: ForceOpt = False,
    json_out: JsonOpt = False,
    quiet: QuietOpt = False,
    weights: WeightsOpt = None,
    time_budgets: Annotated[Optional[str], typer.Option("--time-budgets", help="A time-budget sweep in seconds, e.g. 15,30,45,60 (no view cap).")] = None,
    clearances: Annotated[str, typer.Option("--clearances", help="Clearances compared in the sweep, metres (0: none), e.g. 0,1.")] = "0",
    select: Annotated[str, typer.Option("--select", help="Selection rules compared in the sweep: gain,gain-per-second.")] = "gain",
    budget_modes: Annotated[str, typer.Option("--budget-modes", help="Budget modes compared in the sweep: leg (greedy legs), tour (the tour the plan is flown as), e.g. leg,tour.")] = "leg",
    fly: Annotated[Optional[FlyChoice], typer.Option("--fly", help="Where legs may go: recon (keep the clearance from the reconstruction) or known-free (only through space the depth has shown free; without --time-budgets it keeps the first of --clearances).")] = None,
    speed: SweepSpeedOpt = SPEED_OPTION[1],
    capture_time: CaptureTimeOpt = CAPTURE_TIME_OPTION[1],
    workers: WorkersOpt = 1,
    ray: RayOpt = None,
    html: Annotated[bool, typer.Option("--html/--no-html", help="Also write report.html and plots/ (matplotlib, plotly).")] = True,
    categories: Annotated[Optional[Path], typer.Option("--categories", help="Manifest JSON giving each mesh file's category (default: its sub-folder).")] = None,
    *,
    mesh_options: MeshOptions,
    scene_config: SceneConfig,
) -> None:
    """Run several policies over every mesh with the same seeds; write evaluate.json and evaluate.md.

    Each mesh's result is stored in OUT/meshes/ as it finishes; rerunning an interrupted
    evaluation with the same settings picks up where it stopped.
    """
    from ..outputs import evaluate_outputs, write_evaluation  # deferred: the reports' modules are slow to import

    names = parse_policies(policies)
    seed_list = parse_numbers(seeds, "--seeds", int)
    check_max_views(max_views, scene_config.candidate_count)
    if "vin" in names:
        weights = make_scorer("vin", weights=weights, depth_noise=scene_config.depth_noise).weights  # bad weights fail before any work
    sweep = parse_numbers(time_budgets, "--time-budgets") if time_budgets else ()
    clear = parse_numbers(clearances, "--clearances")
    selects = tuple(x.strip() for x in select.split(",") if x.strip())
    modes = tuple(x.strip() for x in budget_modes.split(",") if x.strip())
    for tb in sweep or (None,):
        for c in clear:
            for sel in selects:
                for mode in modes:
                    Budget(time_s=tb, clearance_m=c or None, select=sel, mode=mode, fly=None if fly is None else fly.value)  # bad values fail before any work
    config = EvaluateConfig(
        names, seed_list, max_views, mesh_options, scene_config, str(weights) if weights else None,
        sweep, clear, selects, modes, parse_speed(speed), capture_time, None if fly is None else fly.value,
    )
    check_backend(workers, ray)
    check_output_dir(out, evaluate_outputs(html), force)
    per_mesh = len(names) * len(seed_list) * max(1, len(sweep) * len(clear) * len(selects) * len(modes))
    total = len(find_meshes_with_categories(meshes, categories)) * per_mesh
    store = out / "meshes"
    con = console()
    if quiet:
        doc = run_evaluate(meshes, config, workers=workers, ray_address=ray, store=store, categories=categories)
    else:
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
    summary = doc["summary"]
    policies = list(summary)
    table = Table(title=f"mean Chamfer distance (cm) over {doc['meshes']} meshes; coverage % in brackets")
    table.add_column("views", justify="right")
    for p in policies:
        table.add_column(p, justify="right")
    for i, v in enumerate(summary[policies[0]]["views"]):
        table.add_row(str(v), *(f"{summary[p]['chamfer_cm'][i]:.2f} ({summary[p]['coverage'][i]:.0f})" for p in policies))
    console().print(table)
