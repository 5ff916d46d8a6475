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
        key = (r["mesh"], r["seed"], None if budget is None else (budget["time_s"], budget["clearance_m"], budget["select"]))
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
    sweep = keys[0][2] is not None
    if sweep:
        rows = sorted({k[2] for k in keys})
        label = "budget (s)"
        pick = {row: [k for k in keys if k[2] == row] for row in rows}
        value = {row: (lambda p, k: p[k][-1]) for row in rows}
        names = {row: f"{row[0]:g}" for row in rows}
    else:
        rows = [int(v) for v in args.views.split(",")]
        label = "views"
        pick = dict.fromkeys(rows, keys)
        value = {row: (lambda p, k, v=row: p[k][min(v, len(p[k])) - 1]) for row in rows}
        names = {row: str(row) for row in rows}
    seeds = sorted({k[1] for k in keys})
    print(f"{len({k[0] for k in keys})} meshes, seeds {seeds}: {args.earlier} against {args.later}, Chamfer distance in {unit}")
    print()
    print(f"| {label} | plans | earlier | later | later - earlier [95 % interval] | better / worse | reading |")
    print("|---:|---:|---:|---:|---|---:|---|")
    for row in rows:
        ks = pick[row]
        a = scale * np.array([value[row](pa, k) for k in ks])
        b = scale * np.array([value[row](pb, k) for k in ks])
        mean, lo, hi = compare(a, b)
        reading = "worse" if lo > 0 else "better" if hi < 0 else "no difference shown"
        print(f"| {names[row]} | {len(ks)} | {a.mean():.2f} | {b.mean():.2f} | {mean:+.2f} [{lo:+.2f}, {hi:+.2f}] "
              f"| {int((b < a).sum())} / {int((b > a).sum())} | {reading} |")
    by_seed = {s: [k for k in keys if k[1] == s] for s in seeds}
    last = rows[0]
    parts = []
    for s, ks in by_seed.items():
        ks = [k for k in ks if k in pick[last]]
        parts.append(f"seed {s}: {scale * np.mean([value[last](pa, k) for k in ks]):.2f} / {scale * np.mean([value[last](pb, k) for k in ks]):.2f}")
    print()
    print(f"Per seed at {label} {names[last]}, earlier / later: " + "; ".join(parts))


if __name__ == "__main__":
    main()
