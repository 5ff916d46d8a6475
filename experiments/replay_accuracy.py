"""Re-score the plans of an ``evaluate`` run with the other accuracy: to the mesh surface or to the
ground-truth samples.

Usage: python experiments/replay_accuracy.py runs/validation [--views 3,4,5,6,10,20]

A run made with ``--accuracy surface`` (the default) is replayed with accuracy to the nearest of the
sampled ground-truth points (at most ``gt_max_points``; the paper's point-cloud Chamfer distance),
and a run made with ``--accuracy samples`` with the exact point-to-triangle distance to the mesh
(Open3D's ``RaycastingScene.compute_distance``). On a large mesh the samples lie further apart
than the voxels, so accuracy to them is several times the distance to the surface itself. The
script replays every recorded plan (the same candidates in the same order, on a scene with the
run's settings and the same ground-truth samples), keeps the recorded completeness (ground-truth
points to the reconstruction, which does not depend on the accuracy), and prints the mean Chamfer
distance (cm) per policy both ways and each policy over coverage, overall and per category. It
does not re-plan: the oracle's choices are those it made under the run's accuracy.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from nbvplan.mesh import load_mesh
from nbvplan.reconstruction import Reconstruction
from nbvplan.scene import Scene, SceneConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--views", default="3,4,5,6,10,20")
    a = ap.parse_args()
    doc = json.loads((a.run / "evaluate.json").read_text())
    settings = doc["settings"]
    cfg = SceneConfig.from_dict(settings["scene"])
    other = "samples" if cfg.accuracy == "surface" else "surface"
    cfg = dataclasses.replace(cfg, accuracy=other)
    views = [int(v) for v in a.views.split(",")]
    by_mesh = defaultdict(list)
    for r in doc["runs"]:
        by_mesh[r["mesh"]].append(r)
    # (category, policy, views) -> [(recorded chamfer, replayed chamfer, recorded accuracy, replayed accuracy)] in metres
    rows: dict[tuple[str, str, int], list[tuple[float, float, float, float]]] = defaultdict(list)
    for path, runs in by_mesh.items():
        mesh = load_mesh(path, settings["mesh"]["up"], settings["mesh"]["scale_to"])
        scene = Scene(mesh, cfg)
        for r in runs:
            recon = Reconstruction(scene.grid)
            for i, step in enumerate(r["steps"], start=1):
                recon.fuse(scene.observation(step["candidate"]))
                if i in views:
                    acc = float(scene.gt.accuracy_distances(recon.points).mean())
                    cd = 0.5 * (acc + step["completeness"])
                    for cat in (r["category"], "overall"):
                        rows[(cat, r["policy"], i)].append((step["chamfer"], cd, step["accuracy"], acc))
        print(f"{Path(path).stem}: replayed {len(runs)} plans", flush=True)
    policies = list(dict.fromkeys(r["policy"] for r in doc["runs"]))
    cats = ["overall"] + sorted({r["category"] for r in doc["runs"]})
    was = "surface" if other == "samples" else "samples"
    print(f"\n# {a.run}: mean Chamfer distance (cm), accuracy to the {was} (recorded) / to the {other} (replayed)\n")
    print("| views | " + " | ".join(f"{p} {was} | {p} {other}" for p in policies) + " |")
    print("|---:|" + "---:|" * (2 * len(policies)))
    for v in views:
        cells = []
        for p in policies:
            x = np.array(rows[("overall", p, v)])
            cells += [f"{100 * x[:, 0].mean():.2f}", f"{100 * x[:, 1].mean():.2f}"]
        print(f"| {v} | " + " | ".join(cells) + " |")
    acc = np.array(rows[("overall", policies[0], views[0])])
    print(f"\nMean accuracy at {views[0]} views ({policies[0]}): {100 * acc[:, 2].mean():.2f} cm to the {was}, {100 * acc[:, 3].mean():.2f} cm to the {other}")
    if "coverage" not in policies:
        return
    print(f"\nEach policy / coverage, accuracy to the {was} -> to the {other}:\n")
    others = [p for p in policies if p != "coverage"]
    print("| category | views | " + " | ".join(others) + " |")
    print("|---|---:|" + "---:|" * len(others))
    for cat in cats:
        for v in views:
            cov = np.array(rows[(cat, "coverage", v)]).mean(axis=0)
            cells = []
            for p in others:
                x = np.array(rows[(cat, p, v)]).mean(axis=0)
                cells.append(f"{x[0] / cov[0]:.2f} -> {x[1] / cov[1]:.2f}")
            print(f"| {cat} | {v} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
