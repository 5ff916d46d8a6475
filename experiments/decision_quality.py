"""How good is each greedy step? The oracle RRI of each policy's choice over the best, on plan states.

Usage: python experiments/decision_quality.py MESH... [--policy vin] [--views 8] [--seed 0]
       [--weights W] [--workers 2] [--out runs/decisions.json]

Plans over each mesh with ``--policy`` (default VIN, the shipped weights or ``--weights``) from the
seeded base views to ``--views`` views, with ``nbvplan evaluate``'s default scene settings. At
every decision (stage = views captured so far) it computes the exact oracle RRI of every
unvisited candidate and records, for VIN, coverage and the driving policy, the RRI of the
candidate that scorer would pick over the best RRI there (its share of the greedy step's best
gain; negative RRIs count as 0, and 1 where no candidate improves), and the mean share of a
uniformly random pick. All scorers are judged on the same states, those the driving policy
reaches (for VIN: the states it meets when it plans, which the training data only approximate by
its mix of oracle, coverage and random steps;
``nbvplan train fit`` logs VIN's share on the dataset's own states as ``top1_rri_share``, there
without the clipping at 0 and leaving out the decisions where nothing improves).

Prints the mean share per stage, overall and per category (the mesh's folder), and the count of
decisions. A perfect imitation of the greedy oracle has share 1 everywhere.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

JUDGED = ("vin", "coverage")


def judged(policy: str) -> list[str]:
    """The scorers judged on ``policy``'s plan states: VIN, coverage and the policy itself."""
    return list(dict.fromkeys((*JUDGED, policy)))


def share(rri: np.ndarray, pick: int) -> float:
    """Oracle RRI of candidate ``pick`` over the best of ``rri`` ``(C,)`` (visited candidates at
    ``-inf``); negative RRIs count as 0, and a state where nothing improves gives 1."""
    best = float(np.max(rri))
    return 1.0 if best <= 0 else max(float(rri[pick]), 0.0) / best


def decisions(scene, policy: str, views: int, seed: int, weights: str | None = None) -> list[dict]:
    """One plan's decisions: ``[{"stage", "best_rri", "share": {scorer: float}, "random": float}, ...]``."""
    from nbvplan.policy import base_views
    from nbvplan.state import PlanState
    from nbvplan.scoring import make_scorer

    def scorer(name):
        return make_scorer(name, weights=weights) if name == "vin" else make_scorer(name)

    oracle = make_scorer("oracle")
    scorers = {name: scorer(name) for name in judged(policy) if name != "oracle"}
    for s in (oracle, *scorers.values()):
        s.reset(scene, seed)
    state = PlanState.start(scene, base_views(scene, seed))
    out = []
    while len(state.order) < views:
        rri = np.where(state.visited, -np.inf, oracle.rri(state))
        picks = {name: int(np.argmax(np.where(state.visited, -np.inf, s.score(state)))) for name, s in scorers.items()}
        picks["oracle"] = int(np.argmax(rri))
        best = float(rri.max())
        free = rri[~state.visited]
        out.append({
            "stage": len(state.order),
            "best_rri": best,
            "share": {name: share(rri, p) for name, p in picks.items()},
            "random": 1.0 if best <= 0 else float(np.mean(np.maximum(free, 0.0)) / best),
        })
        state.add_view(picks[policy])
    return out


def decisions_of(task: tuple[str, str, int, int, str | None]) -> dict:
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene, SceneConfig

    path, policy, views, seed, weights = task
    scene = Scene(load_mesh(path), SceneConfig())
    return {"mesh": path, "category": Path(path).parent.name, "decisions": decisions(scene, policy, views, seed, weights)}


def table(rows: list[dict], policy: str) -> dict[str, dict[int, dict[str, float]]]:
    """``{group: {stage: {scorer: mean share, "random": ..., "n": decisions}}}`` over ``rows``."""
    names = judged(policy)
    groups: dict[str, list[dict]] = {"overall": rows}
    for r in rows:
        groups.setdefault(r["category"], []).append(r)
    out: dict[str, dict[int, dict[str, float]]] = {}
    for g, rs in groups.items():
        by_stage: dict[int, list[dict]] = {}
        for r in rs:
            for d in r["decisions"]:
                by_stage.setdefault(d["stage"], []).append(d)
        out[g] = {
            st: {**{n: float(np.mean([d["share"][n] for d in ds])) for n in names}, "random": float(np.mean([d["random"] for d in ds])), "n": len(ds)}
            for st, ds in sorted(by_stage.items())
        }
    return out


def main() -> None:
    from nbvplan.parallel import run_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--policy", default="vin", help="the policy whose plan states are judged")
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    rows: list[dict] = [{}] * len(a.meshes)
    for i, r in run_tasks(decisions_of, [(m, a.policy, a.views, a.seed, a.weights) for m in a.meshes], a.workers):
        rows[i] = r
        print(f"{Path(r['mesh']).stem} ({r['category']}): {a.policy} share " + " ".join(f"{d['share'][a.policy]:.2f}" for d in r["decisions"]), flush=True)
    names = judged(a.policy)
    result = table(rows, a.policy)
    print(f"\nOracle RRI of each scorer's pick over the best, on {a.policy}'s plan states (seed {a.seed}):\n")
    print("| group | stage | decisions | " + " | ".join(names) + " | random |")
    print("|---|---:|---:|" + "---:|" * (len(names) + 1))
    for g, stages in result.items():
        for st, m in stages.items():
            print(f"| {g} | {st} | {m['n']} | " + " | ".join(f"{m[n]:.2f}" for n in names) + f" | {m['random']:.2f} |")
    if a.out is not None:
        from nbvplan.io import write_json_atomic

        write_json_atomic(a.out, {"policy": a.policy, "seed": a.seed, "views": a.views, "table": result, "meshes": rows})


if __name__ == "__main__":
    main()
