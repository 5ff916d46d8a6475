"""How low a plan's Chamfer distance can go on a candidate set: the best 4-view plan and all views.

Usage: python benchmarks/chamfer_bounds.py MESH... [--workers 2] [--seed 0] [--out runs/bounds.json]

With the settings ``nbvplan evaluate`` uses by default (120 candidates on 3 shells, 512 x 512,
reconstruction voxel = diagonal / 500, the same ground truth and the same two seeded base views), per mesh:

- ``greedy4``: the oracle's own 4-view plan (its best third view, then its best fourth), which
  must equal ``evaluate --policies oracle`` at 4 views (a check of this script);
- ``best4``: the best 4-view plan of all, by exhaustive search over every pair of further views
  (for each third view, the exact RRI of every fourth from the fast oracle): no policy that keeps
  the paper's base views gets below it at 4 views;
- ``all``: every candidate captured. Completeness can only fall as views are added while accuracy
  is a mean over the fused voxels and can move either way, so this is the floor in practice for
  any number of views, not a bound.

Prints per-category and overall means in cm; ``--out`` writes them and the per-mesh figures as
JSON, which ``benchmarks/vin_target.py --bounds`` sets against the VIN quality target.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def scene_bounds(scene, seed: int) -> dict:
    """``greedy4``, ``best4`` and ``all`` Chamfer distances (metres) and the accuracy and
    completeness with every candidate captured, for one :class:`nbvplan.scene.Scene`."""
    from nbvplan.policy import PlanState, base_views
    from nbvplan.scoring.oracle import OracleScorer

    base = base_views(scene, seed)
    oracle = OracleScorer()
    oracle.reset(scene, seed)

    def best_fourth(third: int) -> float:
        state = PlanState.start(scene, (*base, third))
        rri = oracle.rri(state)
        rri[state.visited] = -np.inf
        return state.tracker.metrics().chamfer * (1.0 - float(rri.max()))

    start = PlanState.start(scene, base)
    rri3 = oracle.rri(start)
    rri3[start.visited] = -np.inf
    accuracy = float(oracle.acc_u.mean())
    completeness = float(oracle.comp.min(axis=0).mean())
    return {
        "greedy4": best_fourth(int(np.argmax(rri3))),
        "best4": min(best_fourth(i) for i in np.flatnonzero(~start.visited)),
        "all": 0.5 * (accuracy + completeness), "all_accuracy": accuracy, "all_completeness": completeness,
    }


def bounds_of(task: tuple[str, int]) -> dict:
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene, SceneConfig

    path, seed = task
    scene = Scene(load_mesh(path), SceneConfig())
    b = scene_bounds(scene, seed)
    return {"mesh": path, "category": Path(path).parent.name, "candidates": len(scene.candidates),
            **{f"{k}_cm": 100 * v for k, v in b.items()}}


def main() -> None:
    from nbvplan.parallel import run_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    rows: list[dict] = [{}] * len(a.meshes)
    for i, r in run_tasks(bounds_of, [(m, a.seed) for m in a.meshes], a.workers):
        rows[i] = r
        print(f"{Path(r['mesh']).stem} ({r['category']}): 4 views greedy oracle {r['greedy4_cm']:.2f} cm, best {r['best4_cm']:.2f}; "
              f"all {r['candidates']} views {r['all_cm']:.2f}", flush=True)
    groups: dict[str, list[dict]] = {"overall": rows}
    for r in rows:
        groups.setdefault(r["category"], []).append(r)
    keys = ("greedy4_cm", "best4_cm", "all_cm", "all_accuracy_cm", "all_completeness_cm")
    summary = {name: {"meshes": len(rs), **{k: sum(r[k] for r in rs) / len(rs) for k in keys}} for name, rs in groups.items()}
    print("\n| group (meshes) | oracle, 4 views | best 4-view plan | all views | accuracy, all | completeness, all |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, s in summary.items():
        print(f"| {name} ({s['meshes']}) | " + " | ".join(f"{s[k]:.2f}" for k in keys) + " |")
    if a.out is not None:
        from nbvplan.io import write_json_atomic

        write_json_atomic(a.out, {"seed": a.seed, "summary": summary, "meshes": rows})


if __name__ == "__main__":
    main()
