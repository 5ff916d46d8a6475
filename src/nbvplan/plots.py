"""Plots of plans and evaluations with matplotlib (Agg, no screen): PNG bytes to embed or write.

Evaluation curves follow the paper's Figs. 4 and 7: one line per policy, the mean over meshes
and seeds after each number of views, with a band from the 25th to the 75th percentile across
them. Plans that stopped early keep their last value.
"""

from __future__ import annotations

import io

import numpy as np

from .evaluation import metric_series

# matplotlib is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

CURVE_METRICS = (("chamfer_cm", "Chamfer distance (cm)"), ("coverage", "coverage (%)"), ("f1", "F1"))
_COLORS = {"vin": "#d62728", "coverage": "#1f77b4", "random": "#7f7f7f", "uniform": "#2ca02c", "oracle": "#ff7f0e"}


def _figure(width: float = 6.4, height: float = 4.0):
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100, layout="constrained")


def png_bytes(fig) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def curve_stats(runs: list[dict], key: str, max_views: int) -> dict:
    """``{views, mean, q25, q75}`` of metric ``key`` after 2..max_views views over ``runs``."""
    arr = np.stack([metric_series(r, key, max_views) for r in runs])[:, 1:]
    return {
        "views": np.arange(2, max_views + 1),
        "mean": arr.mean(axis=0),
        "q25": np.percentile(arr, 25, axis=0),
        "q75": np.percentile(arr, 75, axis=0),
    }


def _curves(ax, runs: list[dict], policies, key: str, label: str, max_views: int) -> None:
    for p in policies:
        rs = [r for r in runs if r["policy"] == p]
        if not rs:
            continue
        st = curve_stats(rs, key, max_views)
        color = _COLORS.get(p)
        ax.plot(st["views"], st["mean"], label=p, color=color, lw=1.8)
        ax.fill_between(st["views"], st["q25"], st["q75"], color=color, alpha=0.15, lw=0)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("views")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    if key == "chamfer_cm":
        ax.set_yscale("log")


def evaluation_plots(doc: dict) -> dict[str, bytes]:
    """PNG plots of an ``evaluate`` document: ``name -> bytes`` (``chamfer_cm``, ``coverage``,
    ``f1``, ``by_category`` when there are several categories, ``sweep`` for a budget sweep)."""
    s = doc["settings"]
    runs, policies = doc["runs"], s["policies"]
    n = doc["meshes"]
    out: dict[str, bytes] = {}
    if doc.get("sweep"):
        fig = _figure()
        ax = fig.add_subplot()
        cols = sorted({(e["policy"], e["clearance_m"], e["select"]) for e in doc["sweep"]})
        for c in cols:
            pts = sorted((e["time_s"], e["chamfer_cm"]) for e in doc["sweep"] if (e["policy"], e["clearance_m"], e["select"]) == c)
            name = c[0] + (f", {c[1]:g} m clearance" if c[1] else "") + (", gain/s" if c[2] == "gain-per-second" else "")
            ax.plot(*zip(*pts), marker="o", label=name, color=_COLORS.get(c[0]), ls="-" if not c[1] else "--")
        ax.set_xlabel("time budget (s)")
        ax.set_ylabel("final Chamfer distance (cm)")
        ax.set_title(f"time-budget sweep, mean over {n} meshes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        out["sweep"] = png_bytes(fig)
        return out
    mv = s["max_views"]
    for key, label in CURVE_METRICS:
        fig = _figure()
        ax = fig.add_subplot()
        _curves(ax, runs, policies, key, label, mv)
        ax.set_title(f"{label}: mean over {n} meshes, band 25-75 %")
        ax.legend(fontsize=8)
        out[key] = png_bytes(fig)
    cats = sorted({r["category"] for r in runs})
    if len(cats) > 1:
        cols = min(3, len(cats))
        rows = -(-len(cats) // cols)
        fig = _figure(4.2 * cols, 3.3 * rows)
        for i, c in enumerate(cats):
            ax = fig.add_subplot(rows, cols, i + 1)
            rs = [r for r in runs if r["category"] == c]
            _curves(ax, rs, policies, "chamfer_cm", "Chamfer (cm)", mv)
            ax.set_title(f"{c} ({len({r['mesh'] for r in rs})} meshes)", fontsize=10)
            if i == 0:
                ax.legend(fontsize=7)
        out["by_category"] = png_bytes(fig)
    return out


def plan_plots(report: dict) -> dict[str, bytes]:
    """PNG plots of one plan's report: metrics against the number of views."""
    steps = report["steps"]
    x = [s["step"] for s in steps]
    fig = _figure(9.0, 3.0)
    for i, (key, label) in enumerate(CURVE_METRICS):
        ax = fig.add_subplot(1, 3, i + 1)
        ax.plot(x, [s[key] if s.get(key) is not None else np.nan for s in steps], marker="o", ms=3, color=_COLORS.get(report["settings"]["policy"]))
        ax.set_xlabel("views")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
        if key == "chamfer_cm":
            ax.set_yscale("log")
    return {"metrics": png_bytes(fig)}
