"""Writing results to disk: a plan's folder and an evaluation's folder, each atomically and never
over existing results without ``force``."""

from __future__ import annotations

from pathlib import Path

from .export import EXPORT_OUTPUTS, write_exports
from .html_report import evaluation_html, plan_html
from .io import output_dir, write_json_atomic, write_text_atomic
from .pipeline import PlanOutcome
from .plots import evaluation_plots
from .report import evaluate_markdown, report_markdown
from .results import poses_document

PLAN_OUTPUTS = ("poses.json", "cloud.ply", "report.json", "report.md", "report.html")
"""What a plan writes into its ``--out`` folder (before any ``--export``)."""

EVALUATE_OUTPUTS = ("evaluate.json", "evaluate.md")
"""What an evaluation writes into its output folder (before the HTML report)."""


def plan_outputs(exports: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The names a plan writes into its ``--out`` folder with ``exports``."""
    return PLAN_OUTPUTS + tuple(EXPORT_OUTPUTS[e] for e in exports)


def write_plan(outcome: PlanOutcome, out: str | Path, force: bool = False, exports: tuple[str, ...] = (), html: bool = True) -> Path:
    """Write poses.json, cloud.ply, report.json, report.md, report.html (and ``exports``) into ``out``, atomically."""
    with output_dir(out, plan_outputs(exports), force) as tmp:
        write_json_atomic(tmp / "poses.json", poses_document(outcome.result, outcome.scene, outcome.tour))
        outcome.result.recon.write_ply(tmp / "cloud.ply")
        write_json_atomic(tmp / "report.json", outcome.report)
        write_text_atomic(tmp / "report.md", report_markdown(outcome.report))
        cands = outcome.scene.candidates
        steps = outcome.result.steps
        flown = [steps[i] for i in outcome.tour.order] if outcome.tour is not None else steps  # exports follow the flying order
        poses = cands.poses[[s.candidate for s in flown]]
        if html:
            recon = outcome.result.recon
            page = plan_html(outcome.report, recon.points, recon.colors, poses, cands.intrinsics, outcome.scene.radius)
            write_text_atomic(tmp / "report.html", page)
        write_exports(tmp, exports, poses, cands.intrinsics)
    return Path(out)


def evaluate_outputs(html: bool = True) -> tuple[str, ...]:
    """The names an evaluation writes into its output folder."""
    return EVALUATE_OUTPUTS + (("report.html", "plots") if html else ())


def write_evaluation(doc: dict, out: str | Path, force: bool = False, html: bool = True) -> Path:
    """Write evaluate.json and evaluate.md (and with ``html``, report.html and plots/*.png) into ``out``."""
    names = evaluate_outputs(html)
    with output_dir(out, names, force) as tmp:
        write_json_atomic(tmp / "evaluate.json", doc)
        write_text_atomic(tmp / "evaluate.md", evaluate_markdown(doc))
        if html:
            plots = evaluation_plots(doc)
            (tmp / "plots").mkdir()
            for name, png in plots.items():
                (tmp / "plots" / f"{name}.png").write_bytes(png)
            write_text_atomic(tmp / "report.html", evaluation_html(doc, plots))
    return Path(out)
