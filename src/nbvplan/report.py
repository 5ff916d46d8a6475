"""Rendering for people: the markdown of a plan and of an evaluation, and the tables they share.

The HTML pages (:mod:`nbvplan.html_report`) and the figures (:mod:`nbvplan.plots`) build on this.
"""

from __future__ import annotations

import math


def fmt_number(x: float | None, digits: int = 2) -> str:
    """``x`` with ``digits`` decimals, ``-`` for None or a non-finite value."""
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def _clearance_line(totals: dict) -> str:
    """What the legs kept from the true mesh: against the clearance when one was set."""
    least = totals.get("least_clearance_mesh_m")
    if totals.get("clearance_m") is None:
        return f"least distance of a leg to the true mesh {fmt_number(least)} m (no --clearance set)"
    return f"legs closer than the {totals['clearance_m']:g} m clearance to the true mesh: {totals['legs_closer_than_clearance_to_mesh']}"


def _tour_lines(report: dict) -> list[str]:
    tour = report.get("tour")
    if not tour:
        return []
    ratio = "" if tour["ratio"] is None else f", {tour['ratio']:.2f}x"
    notes = "".join(f"; {n}" for n in tour.get("notes") or [])
    return [
        f"- flown as a tour: {fmt_number(tour['length_m'], 1)} m, {fmt_number(tour['flight_s'], 1)} s (greedy order {fmt_number(tour['greedy_length_m'], 1)} m, "
        f"{fmt_number(tour['greedy_flight_s'], 1)} s{ratio}); order by greedy step: {', '.join(map(str, tour['order']))}{notes}"
    ]


def report_markdown(report: dict) -> str:
    """A person's version of ``report.json``."""
    sc = report["scene"]
    lines = [
        f"# nbvplan plan: {report['mesh']}",
        "",
        f"- policy: `{report['policy']}`, seed {report['seed']}, views: {len(report['steps'])} ({report['stop_reason']})",
        f"- candidates: {sc['candidates']}, voxel {sc['voxel_m'] * 100:.1f} cm (planning cloud {sc['score_voxel_m'] * 100:.1f} cm), tau {sc['tau_m'] * 100:.1f} cm, "
        f"ground truth: {sc['gt_mode']} ({sc['gt_points']} points), accuracy to the {sc.get('accuracy', 'samples')}",
        f"- travel {report['totals']['travel_m']:.1f} m, flight {report['totals']['flight_s']:.1f} s; " + _clearance_line(report['totals']),
        *_tour_lines(report),
        f"- nbvplan {report['nbvplan_version']}; total {report['timings'].get('total_s', 0):.1f} s",
        "",
        "| views | candidate | Chamfer (cm) | accuracy (cm) | completeness (cm) | coverage % | F1 | travel (m) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in report["steps"]:
        cm = lambda v: None if v is None else 100 * v  # noqa: E731
        lines.append(
            f"| {s['step']} | {s['candidate']} | {fmt_number(cm(s['chamfer']))} | {fmt_number(cm(s['accuracy']))} | "
            f"{fmt_number(cm(s['completeness']))} | {fmt_number(s['coverage'], 1)} | {fmt_number(s['f1'], 3)} | {fmt_number(s['travel_m'], 1)} |"
        )
    return "\n".join(lines) + "\n"


TABLE_METRICS = (("chamfer_cm", "Chamfer distance (cm)", 2), ("chamfer_rel", "Chamfer distance / bbox diagonal (per mille)", 2), ("coverage", "coverage %", 1), ("f1", "F1", 3))
"""``(key, title, digits)`` of the evaluation tables, in the order they are shown."""


def sweep_markdown(sweep: list[dict]) -> str:
    """Rows: time budgets; columns: policy (with clearance and selection rule); cells: mean final
    Chamfer distance in cm with the mean number of views in brackets."""
    cols = sorted({(e["policy"], e["clearance_m"], e["select"], e.get("mode", "leg")) for e in sweep}, key=lambda c: (c[0], c[1], c[2], c[3]))
    budgets = sorted({e["time_s"] for e in sweep})
    cell = {(e["policy"], e["clearance_m"], e["select"], e.get("mode", "leg"), e["time_s"]): e for e in sweep}
    name = lambda c: c[0] + (f", {c[1]:g} m clearance" if c[1] else "") + (", gain/s" if c[2] == "gain-per-second" else "") + (", tour budget" if c[3] == "tour" else "")  # noqa: E731
    lines = ["| time budget (s) | " + " | ".join(name(c) for c in cols) + " |", "|---:|" + "---:|" * len(cols)]
    for tb in budgets:
        lines.append(f"| {tb:g} | " + " | ".join(
            f"{cell[c + (tb,)]['chamfer_cm']:.2f} [{cell[c + (tb,)]['views']:.1f}]" if c + (tb,) in cell else "-" for c in cols
        ) + " |")
    unsafe = [f"{name(c)}: {sum(cell[c + (tb,)]['unsafe_legs'] for tb in budgets if c + (tb,) in cell)}" for c in cols]
    lines += ["", "Legs that came closer than the clearance to the true mesh (all budgets): " + "; ".join(unsafe)]
    return "\n".join(lines)


def markdown_table(summary: dict, key: str, digits: int) -> str:
    """Rows: views; columns: policies; cells: the mean of ``key`` with ``digits`` decimals."""
    policies = list(summary)
    views = summary[policies[0]]["views"]
    lines = ["| views | " + " | ".join(policies) + " |", "|---:|" + "---:|" * len(policies)]
    for i, v in enumerate(views):
        lines.append(f"| {v} | " + " | ".join(f"{summary[p][key][i]:.{digits}f}" for p in policies) + " |")
    return "\n".join(lines)


def evaluate_markdown(doc: dict) -> str:
    """A person's version of ``evaluate.json``."""
    s = doc["settings"]
    views = f"time budgets {s['time_budgets']} s at {s['speed_mps']:.3f} m/s, no view cap" if s.get("time_budgets") else f"{s['max_views']} views"
    lines = [
        "# nbvplan evaluate",
        "",
        f"- {doc['meshes']} meshes, policies {', '.join(s['policies'])}, seeds {s['seeds']}, "
        f"{views}; mean over meshes and seeds; nbvplan {doc['nbvplan_version']}, {doc['seconds']:.0f} s",
    ]
    if doc["skipped"]:
        lines.append(f"- skipped {len(doc['skipped'])} unreadable meshes (see evaluate.json)")
    if doc.get("sweep"):
        lines += ["", "## Time-budget sweep: mean final Chamfer distance (cm) [mean views]", "", sweep_markdown(doc["sweep"])]
    for key, title, digits in TABLE_METRICS if doc["summary"] else ():
        lines += ["", f"## {title}", "", markdown_table(doc["summary"], key, digits)]
    for cat, summary in doc["by_category"].items():
        lines += ["", f"## {cat}: Chamfer distance (cm)", "", markdown_table(summary, "chamfer_cm", 2)]
    return "\n".join(lines) + "\n"
