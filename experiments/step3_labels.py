"""Can VIN's labels tell the best third views apart? The label ceiling of the decision after the base views.

Usage: python experiments/step3_labels.py runs/real_buildings [--meshes 16] [--weights weights/vin.safetensors]

For the first ``--meshes`` meshes (sorted by path) of an ``nbvplan evaluate`` run, the state after
the run's two base views is rebuilt, every unvisited candidate's true RRI is computed (the oracle),
and each RRI gets the ordinal class the weights' label binning gives it at that stage (two views
so far). A VIN that had learned its labels perfectly could still only pick at random among the
candidates of the highest class present; printed: how many share it, and the share of the best
gain such a pick gets on average (the label ceiling), against farthest-point's 0.94 on the same
set (``third_view.py``).

What each outcome says, fixed before the run:

- a ceiling below 0.94: the labels cannot teach VIN to beat farthest-point at the third view; they
  are a cause, and finer top classes (or a term on the gain itself at early stages) come first;
- a ceiling of at least 0.97: the labels are not the limit; the network's ranking is;
- in between: both.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from nbvplan.dataset import LabelBinning
from nbvplan.mesh import load_mesh
from nbvplan.scene import Scene, SceneConfig
from nbvplan.scoring import make_scorer
from nbvplan.state import PlanState


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--meshes", type=int, default=16)
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    a = ap.parse_args()
    binning = LabelBinning.from_dict(json.loads(a.weights.with_suffix(".json").read_text())["labels"])
    runs = json.loads((a.run / "evaluate.json").read_text())["runs"]
    bases = {r["mesh"]: (r["steps"][0]["candidate"], r["steps"][1]["candidate"]) for r in runs if r["policy"] == "vin" and r["seed"] == 0}
    rows = []
    for mesh, base in sorted(bases.items())[: a.meshes]:
        scene = Scene(load_mesh(mesh), SceneConfig())
        state = PlanState.start(scene, base)
        oracle = make_scorer("oracle")
        oracle.reset(scene, 0)
        rri = np.asarray(oracle.score(state), dtype=np.float64)[~state.visited]
        cls = binning.labels(rri, np.full(len(rri), 2))
        top = cls == cls.max()
        best = rri.max()
        rows.append({"mesh": mesh, "top_class": int(cls.max()), "in_top": int(top.sum()), "candidates": len(rri),
                     "ceiling": float(rri[top].mean() / best), "worst_in_top": float(rri[top].min() / best)})
        r = rows[-1]
        print(f"{Path(mesh).stem}: top class {r['top_class']} holds {r['in_top']} of {r['candidates']}; "
              f"a pick among them gets {r['ceiling']:.3f} of the best gain on average, {r['worst_in_top']:.3f} at worst", flush=True)
    ceiling = np.mean([r["ceiling"] for r in rows])
    print(f"\n{len(rows)} meshes: the top class holds {np.mean([r['in_top'] for r in rows]):.1f} candidates on average "
          f"(class {np.mean([r['top_class'] for r in rows]):.1f} of 14); label ceiling {ceiling:.3f} of the best gain "
          f"(median {np.median([r['ceiling'] for r in rows]):.3f}), worst pick in the top class {np.mean([r['worst_in_top'] for r in rows]):.3f}")


if __name__ == "__main__":
    main()
