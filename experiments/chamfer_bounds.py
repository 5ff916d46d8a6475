"""How low a plan's Chamfer distance can go on a candidate set: the best 4-view plan and all views.

Usage: python experiments/chamfer_bounds.py MESH... [--workers 2] [--seed 0] [--out runs/bounds.json]
       [--lookahead K [--views 6] [--no-best4]]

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

With ``--lookahead K``, also the greedy oracle's plan and a two-step lookahead oracle's to
``--views`` views (``greedy`` and ``lookahead``, Chamfer after 3, 4, ... views): at each step but
the last the lookahead takes, of the K candidates with the best one-step RRI, the one whose best
follow-up leaves the lowest Chamfer distance. It answers whether a less myopic teacher than the
greedy oracle would leave VIN more to learn (labels of that kind would cost K more fast-oracle steps
per decision).

Prints per-category and overall means in cm; ``--out`` writes them and the per-mesh figures as
JSON, which ``experiments/vin_target.py --bounds`` sets against the VIN quality target.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _after_best_next(scene, oracle, views) -> float:
    """Chamfer distance (metres) once ``views`` and then the best next candidate are captured."""
    from nbvplan.state import PlanState

    state = PlanState.start(scene, views)
    rri = oracle.rri(state)
    rri[state.visited] = -np.inf
    return state.tracker.metrics().chamfer * (1.0 - float(rri.max()))


def scene_bounds(scene, seed: int) -> dict:
    """``greedy4``, ``best4`` and ``all`` Chamfer distances (metres) and the accuracy and
    completeness with every candidate captured, for one :class:`nbvplan.scene.Scene`."""
    from nbvplan.policy import base_views
    from nbvplan.state import PlanState
    from nbvplan.scoring.oracle import OracleScorer

    base = base_views(scene, seed)
    oracle = OracleScorer()
    oracle.reset(scene, seed)
    start = PlanState.start(scene, base)
    rri3 = oracle.rri(start)
    rri3[start.visited] = -np.inf
    accuracy = float(oracle.acc_u.mean())
    completeness = float(oracle.comp.min(axis=0).mean())
    return {
        "greedy4": _after_best_next(scene, oracle, (*base, int(np.argmax(rri3)))),
        "best4": min(_after_best_next(scene, oracle, (*base, int(i))) for i in np.flatnonzero(~start.visited)),
        "all": 0.5 * (accuracy + completeness), "all_accuracy": accuracy, "all_completeness": completeness,
    }


def lookahead_curves(scene, seed: int, views: int, k: int) -> dict:
    """The greedy oracle's plan and a two-step lookahead oracle's, from the same base views.

    Lookahead: at each step but the last, of the ``k`` candidates with the best one-step RRI it
    takes the one after which the best next view leaves the lowest Chamfer distance; the last step
    is greedy (nothing follows it). So with ``k`` = every candidate and ``views`` = 4 its 4-view
    plan is ``best4``. Returns ``{"greedy": [...], "lookahead": [...]}``: Chamfer distances
    (metres) after 3, 4, ..., ``views`` views, each a list of ``views - 2`` floats.
    """
    from nbvplan.policy import base_views
    from nbvplan.state import PlanState
    from nbvplan.scoring.oracle import OracleScorer

    base = base_views(scene, seed)
    oracle = OracleScorer()
    oracle.reset(scene, seed)
    out = {}
    for name in ("greedy", "lookahead"):
        state = PlanState.start(scene, base)
        curve = []
        while len(state.order) < views:
            rri = oracle.rri(state)
            rri[state.visited] = -np.inf
            pick = int(np.argmax(rri))
            if name == "lookahead" and len(state.order) < views - 1:
                top = np.argsort(-rri, kind="stable")[: min(k, int((~state.visited).sum()))]
                pick = int(min(top, key=lambda c: _after_best_next(scene, oracle, (*state.order, int(c)))))
            state.add_view(pick)
            curve.append(state.tracker.metrics().chamfer)
        out[name] = curve
    return out


def bounds_of(task: tuple[str, int, bool, int, int]) -> dict:
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene, SceneConfig

    path, seed, best4, lookahead, views = task
    scene = Scene(load_mesh(path), SceneConfig())
    row = {"mesh": path, "category": Path(path).parent.name, "candidates": len(scene.candidates)}
    if best4:
        row |= {f"{k}_cm": 100 * v for k, v in scene_bounds(scene, seed).items()}
    if lookahead:
        row |= {f"{k}_cm": [100 * x for x in v] for k, v in lookahead_curves(scene, seed, views, lookahead).items()}
    return row


KEYS = ("greedy4_cm", "best4_cm", "all_cm", "all_accuracy_cm", "all_completeness_cm")
CURVES = ("greedy_cm", "lookahead_cm")


def summarize(rows: list[dict]) -> dict[str, dict]:
    """``{"overall": {...}, category: {...}}``: the mesh count and the mean of each figure of
    :func:`bounds_of`'s rows (cm; the curves element-wise), over all rows and per category."""
    groups: dict[str, list[dict]] = {"overall": rows}
    for r in rows:
        groups.setdefault(r["category"], []).append(r)
    return {
        name: {"meshes": len(rs), **{k: sum(r[k] for r in rs) / len(rs) for k in KEYS if k in rows[0]},
               **{k: np.mean([r[k] for r in rs], axis=0).tolist() for k in CURVES if k in rows[0]}}
        for name, rs in groups.items()
    }


def main() -> None:
    from nbvplan.parallel import run_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lookahead", type=int, default=0, metavar="K", help="also plan with the two-step lookahead oracle over its top K")
    ap.add_argument("--views", type=int, default=6, help="views of the greedy and lookahead plans (with --lookahead)")
    ap.add_argument("--no-best4", action="store_true", help="skip the exhaustive best 4-view plan and the all-views floor")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    if a.no_best4 and not a.lookahead:
        ap.error("--no-best4 leaves nothing to compute; add --lookahead K")
    rows: list[dict] = [{}] * len(a.meshes)
    tasks = [(m, a.seed, not a.no_best4, a.lookahead, a.views) for m in a.meshes]
    for i, r in run_tasks(bounds_of, tasks, a.workers):
        rows[i] = r
        line = f"{Path(r['mesh']).stem} ({r['category']}):"
        if "best4_cm" in r:
            line += (f" 4 views greedy oracle {r['greedy4_cm']:.2f} cm, best {r['best4_cm']:.2f};"
                     f" all {r['candidates']} views {r['all_cm']:.2f};")
        if "lookahead_cm" in r:
            line += " lookahead / greedy oracle at 3.." + f"{a.views} views " + " ".join(
                f"{x / y:.2f}" for x, y in zip(r["lookahead_cm"], r["greedy_cm"]))
        print(line, flush=True)
    summary = summarize(rows)
    keys = [k for k in KEYS if k in rows[0]]
    curves = [k for k in CURVES if k in rows[0]]
    if keys:
        print("\n| group (meshes) | oracle, 4 views | best 4-view plan | all views | accuracy, all | completeness, all |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, s in summary.items():
            print(f"| {name} ({s['meshes']}) | " + " | ".join(f"{s[k]:.2f}" for k in keys) + " |")
    if curves:
        views = range(3, a.views + 1)
        print(f"\nMean Chamfer distance (cm), greedy oracle / two-step lookahead oracle (top {a.lookahead}):\n")
        print("| group (meshes) | " + " | ".join(f"{v} views" for v in views) + " |")
        print("|---|" + "---:|" * len(views))
        for name, s in summary.items():
            print(f"| {name} ({s['meshes']}) | " + " | ".join(f"{g:.2f} / {h:.2f}" for g, h in zip(s["greedy_cm"], s["lookahead_cm"])) + " |")
    if a.out is not None:
        from nbvplan.io import write_json_atomic

        write_json_atomic(a.out, {"seed": a.seed, "lookahead": a.lookahead, "views": a.views, "summary": summary, "meshes": rows})


if __name__ == "__main__":
    main()
