"""Two weights' plans compared plan by plan: is one worse, or is it the draw of seeds and meshes?

Usage: python experiments/paired_weights.py EARLIER_RUN LATER_RUN [--views 3,4,5,6] [--policy vin] [--mm]

Both folders are ``nbvplan evaluate`` runs of the same meshes and seeds (``--policies vin
--weights W``). A plan is one (mesh, seed) pair, or (mesh, seed, budget) in a time-budget sweep.
Per step (a number of views; in a sweep, each budget's final reconstruction), in cm (``--mm``: in
mm, for small objects): the mean
Chamfer distance of each run, the mean paired difference LATER - EARLIER with a 95 % bootstrap
interval over the plans (10,000 resamples drawn with seed 0), and how many plans the later run
made better and how many worse. The reading of ``vin-experiments.md``: *worse* where the interval
lies above 0, *better* where it lies below, *no difference shown* where it holds 0.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def plans(run: Path, policy: str) -> dict[tuple, list[float]]:
    """Each plan's Chamfer distance in cm after each view, keyed by (mesh, seed, budget or None)."""
    doc = json.loads((run / "evaluate.json").read_text())
    out = {}
    for r in doc["runs"]:
        if r["policy"] != policy:
            continue
        budget = r.get("budget")
        key = (r["mesh"], r["seed"], None if budget is None else (budget["time_s"], budget["clearance_m"], budget["select"], budget.get("mode", "leg")))
        out[key] = [float(s["chamfer_cm"]) for s in r["steps"]]
    return out


def compare(a: np.ndarray, b: np.ndarray, resamples: int = 10_000) -> tuple[float, float, float]:
    """The mean of ``b - a`` and its 95 % percentile-bootstrap interval, both ``(N,)`` float64."""
    d = b - a
    rng = np.random.default_rng(0)
    means = d[rng.integers(0, len(d), size=(resamples, len(d)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(d.mean()), float(lo), float(hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("earlier", type=Path)
    ap.add_argument("later", type=Path)
    ap.add_argument("--views", default="3,4,5,6")
    ap.add_argument("--policy", default="vin")
    ap.add_argument("--mm", action="store_true", help="print millimetres instead of centimetres")
    args = ap.parse_args()
    unit, scale = ("mm", 10.0) if args.mm else ("cm", 1.0)
    pa, pb = plans(args.earlier, args.policy), plans(args.later, args.policy)
    keys = sorted(set(pa) & set(pb), key=str)
    if not keys or set(pa) != set(pb):
        raise SystemExit(f"error: the runs hold {len(pa)} and {len(pb)} plans, {len(keys)} in common; run the same meshes and seeds")
    if keys[0][2] is not None:
        label = "budget (s)"
        modes = {k[2][3] for k in keys}
        rows = [(f"{budget[0]:g}" + (f" ({budget[3]})" if len(modes) > 1 else ""), [k for k in keys if k[2] == budget], -1)
                for budget in sorted({k[2] for k in keys}, key=lambda b: (b[3], b[:3]))]
    else:
        label = "views"
        rows = [(str(v), keys, v - 1) for v in (int(v) for v in args.views.split(","))]

    def chamfer(p: dict, ks: list, step: int) -> np.ndarray:
        """``(len(ks),)`` float64: each plan's Chamfer distance after ``step + 1`` views (-1: its last
        step; a plan that stopped earlier counts with its last), in the printed unit."""
        return scale * np.array([p[k][min(step, len(p[k]) - 1)] for k in ks])

    seeds = sorted({k[1] for k in keys})
    print(f"{len({k[0] for k in keys})} meshes, seeds {seeds}: {args.earlier} against {args.later}, Chamfer distance in {unit}")
    print()
    print(f"| {label} | plans | earlier | later | later - earlier [95 % interval] | better / worse | reading |")
    print("|---:|---:|---:|---:|---|---:|---|")
    for name, ks, step in rows:
        a, b = chamfer(pa, ks, step), chamfer(pb, ks, step)
        mean, lo, hi = compare(a, b)
        reading = "worse" if lo > 0 else "better" if hi < 0 else "no difference shown"
        print(f"| {name} | {len(ks)} | {a.mean():.2f} | {b.mean():.2f} | {mean:+.2f} [{lo:+.2f}, {hi:+.2f}] "
              f"| {int((b < a).sum())} / {int((b > a).sum())} | {reading} |")
    name, ks, step = rows[0]
    parts = []
    for s in seeds:
        of_seed = [k for k in ks if k[1] == s]
        parts.append(f"seed {s}: {chamfer(pa, of_seed, step).mean():.2f} / {chamfer(pb, of_seed, step).mean():.2f}")
    print()
    print(f"Per seed at {label} {name}, earlier / later: " + "; ".join(parts))

if __name__ == "__main__":
    main()
