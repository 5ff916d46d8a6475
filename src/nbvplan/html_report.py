"""``report.html``: one self-contained page per plan or evaluation (no network, nothing to install).

Plots are matplotlib PNGs embedded as data URIs. A plan's page also has an interactive 3D view
(plotly, with plotly.js inlined) of the reconstruction, the camera path with its step numbers
and a frustum per view. The page marks itself ready for checks: once loaded it sets
``data-images-ok`` on ``<body>`` (every image decoded) and plotly fills ``#view3d``.
"""

from __future__ import annotations

import base64
import html

import numpy as np

from .plots import plan_plots
from .report import TABLE_METRICS, fmt_number

# plotly is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

_STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}
table{border-collapse:collapse;margin:1em 0;font-size:13px}th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f3f3f3}h2{margin-top:1.6em;border-bottom:1px solid #ddd}img.plot{max-width:100%;display:block;margin:1em 0}
#view3d{width:100%;height:640px;border:1px solid #ddd}.meta{color:#555}
"""

_READY = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.plot'));
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute('data-images-ok', ok ? 'yes' : 'no');
  document.body.setAttribute('data-images', String(imgs.length));
});
</script>
"""


def _img(name: str, png: bytes) -> str:
    return f'<img class="plot" id="plot-{html.escape(name)}" alt="{html.escape(name)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _page(title: str, body: str, plotly_js: bool = False) -> str:
    js = ""
    if plotly_js:
        from plotly.offline import get_plotlyjs

        js = f"<script>{get_plotlyjs()}</script>"
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_STYLE}</style>{js}</head><body><h1>{html.escape(title)}</h1>{body}{_READY}</body></html>\n"
    )


def frustum_lines(poses: np.ndarray, intrinsics, size: float) -> np.ndarray:
    """``(N*16, 3) float64`` line vertices (NaN rows separate the strokes) drawing a pyramid per camera.

    poses (N, 4, 4) float camera-to-world matrices (OpenCV axes); ``intrinsics`` an
    :class:`nbvplan.camera.Intrinsics` whose image corners span each pyramid's base; ``size`` the
    pyramid's depth along the camera z, metres."""
    w, h = intrinsics.width, intrinsics.height
    corners_px = [(0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1)]
    segs = []
    for p in poses:
        c = p[:3, 3]
        pts = [p[:3, :3] @ np.array([(u - intrinsics.cx) / intrinsics.fx * size, (v - intrinsics.cy) / intrinsics.fy * size, size]) + c for u, v in corners_px]
        for q in pts:
            segs += [c, q, [np.nan] * 3]
        segs += [pts[0], pts[1], pts[2], pts[3], pts[0], [np.nan] * 3]
    return np.asarray(segs, dtype=np.float64)


def view3d_figure(points: np.ndarray, colors: np.ndarray | None, poses: np.ndarray, intrinsics, radius: float, max_points: int = 40_000):
    """A plotly figure of the cloud, the camera path (numbered) and the frusta.

    points (M, 3) float world coordinates (metres, Z up), colors (M, 3) float in 0..1 or None (then
    coloured by height), poses (V, 4, 4) float camera-to-world in capture order, ``radius`` the
    scene's bounding radius (frusta are a quarter of it deep); at most ``max_points`` points are
    drawn, an evenly strided subset."""
    import plotly.graph_objects as go

    pts = np.asarray(points)
    if len(pts) > max_points:  # a fixed, evenly strided subset keeps the page small and the file reproducible
        keep = np.linspace(0, len(pts) - 1, max_points).astype(np.int64)
        pts = pts[keep]
        colors = None if colors is None else colors[keep]
    marker = {"size": 1.5}
    if colors is not None:
        marker["color"] = [f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)})" for r, g, b in colors]
    else:
        marker |= {"color": pts[:, 2] if len(pts) else [], "colorscale": "Viridis"}
    pos = poses[:, :3, 3]
    fr = frustum_lines(poses, intrinsics, 0.25 * radius)
    fig = go.Figure(
        [
            go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="markers", marker=marker, name=f"reconstruction ({len(points)} points)"),
            go.Scatter3d(x=pos[:, 0], y=pos[:, 1], z=pos[:, 2], mode="lines+markers+text", text=[str(i) for i in range(1, len(pos) + 1)],
                         line={"color": "#d62728", "width": 4}, marker={"size": 4, "color": "#d62728"}, name="camera path"),
            go.Scatter3d(x=fr[:, 0], y=fr[:, 1], z=fr[:, 2], mode="lines", line={"color": "#444", "width": 2}, name="frusta"),
        ]
    )
    fig.update_layout(scene={"aspectmode": "data", "xaxis_title": "x (m)", "yaxis_title": "y (m)", "zaxis_title": "z (m)"},
                      margin={"l": 0, "r": 0, "t": 0, "b": 0}, legend={"x": 0, "y": 1})
    return fig


def plan_html(report: dict, points: np.ndarray, colors, poses: np.ndarray, intrinsics, radius: float) -> str:
    """The ``report.html`` of one plan: a self-contained page (plotly inlined).

    ``report`` the plan's ``report.json`` document; points (M, 3) float and colors (M, 3) float in
    0..1 or None, the reconstruction; poses (V, 4, 4) float camera-to-world of the captured views in
    flying order; ``intrinsics`` their :class:`nbvplan.camera.Intrinsics`; ``radius`` the scene's bounding
    radius, metres."""
    fig = view3d_figure(points, colors, poses, intrinsics, radius)
    div = fig.to_html(full_html=False, include_plotlyjs=False, div_id="view3d", config={"responsive": True})
    t = report["totals"]
    tour = report.get("tour")
    if tour:
        flight = (f"flown as a tour: {fmt_number(tour['length_m'], 1)} m, {fmt_number(tour['flight_s'], 1)} s "
                  f"(greedy order {fmt_number(tour['greedy_length_m'], 1)} m, {fmt_number(tour['greedy_flight_s'], 1)} s)")
    else:
        flight = f"travel {t['travel_m']:.1f} m, flight {t['flight_s']:.1f} s"
    meta = (
        f"<p class='meta'>policy <b>{html.escape(report['policy'])}</b>, seed {report['seed']}, {t['views']} views "
        f"({html.escape(report['stop_reason'])}); {flight}; "
        f"nbvplan {html.escape(report['nbvplan_version'])}</p>"
    )
    rows = [
        [str(s["step"]), str(s["candidate"]), s["kind"], ("-" if s["score"] is None else f"{s['score']:.5g}"), fmt_number(None if s["chamfer"] is None else 100 * s["chamfer"]),
         fmt_number(s["coverage"], 1), fmt_number(s["f1"], 3), fmt_number(s["travel_m"], 1)]
        for s in report["steps"]
    ]
    table = _table(["views", "candidate", "kind", "score", "Chamfer (cm)", "coverage %", "F1", "travel (m)"], rows)
    plots = "".join(_img(k, v) for k, v in plan_plots(report).items())
    body = f"{meta}<h2>Reconstruction and camera path</h2>{div}<h2>Metrics</h2>{plots}<h2>Steps</h2>{table}"
    return _page(f"nbvplan plan: {report['mesh']}", body, plotly_js=True)


def evaluation_html(doc: dict, plots: dict[str, bytes]) -> str:
    """The ``report.html`` of an evaluation: settings, tables and plots, per policy and category.

    ``doc`` the ``evaluate.json`` document; ``plots`` name -> PNG bytes, as
    :func:`nbvplan.plots.evaluation_plots` makes them."""
    s = doc["settings"]
    meta = (
        f"<p class='meta'>{doc['meshes']} meshes, policies {html.escape(', '.join(s['policies']))}, seeds {s['seeds']}, "
        f"{'time budgets ' + str(s['time_budgets']) if s.get('time_budgets') else str(s['max_views']) + ' views'}; "
        f"nbvplan {html.escape(doc['nbvplan_version'])}; {len(doc['skipped'])} meshes skipped</p>"
    )
    parts = [meta]
    if "sweep" in plots:
        parts.append("<h2>Time-budget sweep</h2>" + _img("sweep", plots["sweep"]))
        rows = [[e["policy"], fmt_number(e["clearance_m"], 1), e["select"], fmt_number(e["time_s"], 0), fmt_number(e["chamfer_cm"]), fmt_number(e["coverage"], 1), fmt_number(e["views"], 1), str(e["unsafe_legs"])]
                for e in doc["sweep"]]
        parts.append(_table(["policy", "clearance (m)", "select", "budget (s)", "Chamfer (cm)", "coverage %", "views", "unsafe legs"], rows))
    for key in ("chamfer_cm", "coverage", "f1"):
        if key in plots:
            parts.append(_img(key, plots[key]))
    summary = doc["summary"]
    if summary:
        policies = list(summary)
        for key, title, digits in TABLE_METRICS:
            rows = [[str(v)] + [fmt_number(summary[p][key][i], digits) for p in policies] for i, v in enumerate(summary[policies[0]]["views"])]
            parts.append(f"<h2>{html.escape(title)}</h2>" + _table(["views", *policies], rows))
    if doc["by_category"]:
        parts.append("<h2>Per category</h2>" + (_img("by_category", plots["by_category"]) if "by_category" in plots else ""))
        for cat, summ in doc["by_category"].items():
            policies = list(summ)
            rows = [[str(v)] + [fmt_number(summ[p]["chamfer_cm"][i]) for p in policies] for i, v in enumerate(summ[policies[0]]["views"])]
            parts.append(f"<h3>{html.escape(cat)}: Chamfer distance (cm)</h3>" + _table(["views", *policies], rows))
    return _page("nbvplan evaluate", "".join(parts))
