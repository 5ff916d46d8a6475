"""Why does VIN's third view lose to farthest-point? The decision after the two base views, measured.

Usage: python experiments/third_view.py runs/real_buildings [--out runs/third_view.json] [--limit N] [--weights W]

VIN scores with ``--weights``, else the weights the run names (a finished run's ``settings``), else the shipped ones.

Resumes: the meshes already in ``--out`` are kept, so it can run beside an evaluation still going.

For each mesh of an ``nbvplan evaluate`` run (default settings, so the scene is rebuilt as the
run built it), the state after the run's two base views is rebuilt, and every unvisited
candidate gets: the oracle's gain (its true Relative Reconstruction Improvement), VIN's score,
coverage's and farthest-point's (``uniform``), its shell, and its azimuth away from the base views
about the object's centre (0: beside them, 180: the opposite side). Printed, over the meshes:

1. the share of the step's best gain that each policy's pick gets (mean, and how often it is
   the best pick of the four);
2. Spearman's rho, per mesh then averaged, of the oracle's gain with VIN's score, with the
   azimuth, with the shell, and of VIN's score with the azimuth and the shell;
3. the picks' mean azimuth and how often each takes each shell.

What each outcome says, fixed before the run:

- (a) VIN's share of the best gain clearly below farthest-point's (by 0.1 or more), the gain
  strongly tied to the azimuth (rho >= 0.5) and VIN's score weakly (rho < 0.2): VIN does not read
  "the opposite side" from its inputs. Its features describe what a candidate would see of the
  points captured so far, and at step 3 the unseen back holds no points; the cause is the input,
  and the fix to try is a learned term on the candidate's pose relative to the captures.
- (b) VIN's score tied to the azimuth (rho >= 0.4) but its picks on the inner shell where the
  oracle's are not: VIN knows where the back is but weighs distance wrongly; the fix to try is
  in the labels or the features' scale, not a new input.
- (c) VIN's share at least farthest-point's: the third view is not what loses on this set.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from nbvplan.mesh import load_mesh
from nbvplan.scene import Scene, SceneConfig
from nbvplan.scoring import make_scorer
from nbvplan.state import PlanState

POLICIES = ("vin", "coverage", "uniform", "oracle")


def azimuth_away(scene: Scene, base: tuple[int, int]) -> np.ndarray:
    """``(C,)`` degrees between each candidate's azimuth about the object's centre and the base views' mean azimuth."""
    rel = scene.candidates.positions[:, :2] - scene.center[:2]
    az = np.arctan2(rel[:, 1], rel[:, 0])
    b = np.angle(np.exp(1j * az[list(base)]).mean())
    return np.degrees(np.abs(np.angle(np.exp(1j * (az - b)))))


def rho(a: np.ndarray, b: np.ndarray) -> float:
    r = spearmanr(a, b).statistic
    return float(r) if np.isfinite(r) else 0.0


def one_mesh(path: str, base: tuple[int, int], weights: str | None = None) -> dict:
    scene = Scene(load_mesh(path), SceneConfig())
    state = PlanState.start(scene, base)
    free = np.flatnonzero(~state.visited)
    scores = {}
    for name in POLICIES:
        scorer = make_scorer(name, weights=weights) if name == "vin" and weights else make_scorer(name)
        scorer.reset(scene, 0)
        scores[name] = np.asarray(scorer.score(state), dtype=np.float64)[free]
    gain = scores["oracle"]
    az = azimuth_away(scene, base)[free]
    shell = np.asarray(scene.candidates.shell)[free]
    best = float(gain.max())
    picks = {n: int(np.argmax(s)) for n, s in scores.items()}
    return {
        "mesh": path,
        "share": {n: float(gain[i] / best) if best > 0 else 1.0 for n, i in picks.items()},
        "azimuth": {n: float(az[i]) for n, i in picks.items()},
        "shell": {n: int(shell[i]) for n, i in picks.items()},
        "rho": {
            "gain~vin": rho(gain, scores["vin"]), "gain~azimuth": rho(gain, az), "gain~shell": rho(gain, shell),
            "vin~azimuth": rho(scores["vin"], az), "vin~shell": rho(scores["vin"], shell),
            "gain~coverage": rho(gain, scores["coverage"]),
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--out", type=Path, default=Path("runs/third_view.json"))
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--summary", action="store_true", help="only print the summary of the meshes already in --out")
    ap.add_argument("--weights", help="VIN's weights (default: the run's, else the shipped ones)")
    a = ap.parse_args()
    if a.summary:
        summarise(json.loads(a.out.read_text()))
        return
    done = a.run / "evaluate.json"
    if done.is_file():
        doc = json.loads(done.read_text())
        runs = doc["runs"]
        a.weights = a.weights or doc["settings"].get("weights")
    else:  # a run still going: the meshes it has finished
        runs = [r for p in sorted((a.run / "meshes").glob("*.json")) for r in json.loads(p.read_text())["result"]["runs"]]
    bases = {}
    for r in runs:
        if r["policy"] == "vin" and r["seed"] == 0:
            bases[r["mesh"]] = (r["steps"][0]["candidate"], r["steps"][1]["candidate"])
    rows = json.loads(a.out.read_text()) if a.out.is_file() else []  # resumes: meshes already in --out are kept
    done = {r["mesh"] for r in rows}
    for i, (mesh, base) in enumerate(sorted(bases.items())):
        if a.limit and i >= a.limit:
            break
        if mesh in done:
            continue
        rows.append(one_mesh(mesh, base, a.weights))
        a.out.write_text(json.dumps(rows, indent=1))
        print(f"{Path(mesh).stem}: share of the best gain " + ", ".join(f"{n} {rows[-1]['share'][n]:.2f}" for n in POLICIES[:3]), flush=True)
    summarise(rows)


def summarise(rows: list[dict]) -> None:
    n = len(rows)
    print(f"\n{n} meshes, the third view (after the two base views)")
    for name in POLICIES[:3]:
        share = np.array([r["share"][name] for r in rows])
        best = np.mean([r["share"][name] >= max(r["share"][m] for m in POLICIES[:3]) - 1e-12 for r in rows])
        az = np.mean([r["azimuth"][name] for r in rows])
        shells = np.bincount([r["shell"][name] for r in rows], minlength=3)
        print(f"  {name:9s} share of the best gain {share.mean():.3f} (median {np.median(share):.3f}); best of the three in {best:.0%}; "
              f"azimuth away {az:.0f} deg; shells {shells.tolist()}")
    shells = np.bincount([r["shell"]["oracle"] for r in rows], minlength=3)
    print(f"  oracle    azimuth away {np.mean([r['azimuth']['oracle'] for r in rows]):.0f} deg; shells {shells.tolist()}")
    for key in rows[0]["rho"]:
        print(f"  rho {key:15s} {np.mean([r['rho'][key] for r in rows]):+.3f}")


if __name__ == "__main__":
    main()
