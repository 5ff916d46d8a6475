"""Completeness distances in Morton order against the same queries in their sampled order.

Usage: python benchmarks/bench_neighbours.py [MESH ...] [--repeats 3]

For each mesh (default: the shipped example, examples/house.obj) it ray-casts the 120 candidate
views of the default scene, then times the oracle's per-mesh set-up step that dominates the
oracle data (``nbvplan train data``): the distance from every ground-truth point to the nearest
voxel of each view, one KD-tree query of all G points per view. Both ways run in this process,
interleaved ``--repeats`` times on the same trees, and the best time of each is printed:

- ``sampled order``: the ground truth as sampled (``PointIndex.distances(points, sort=False)``,
  what nbvplan did before);
- ``Morton order``: through the ground truth's cached :class:`nbvplan.neighbours.QuerySet`, as
  :meth:`nbvplan.scene.Scene.comp_distances` does now.

It checks that the two give the same distances bit for bit and prints the ratio. Run it at one
thread (``OMP_NUM_THREADS=1``) to match the data step's workers.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from nbvplan.mesh import load_mesh
    from nbvplan.neighbours import PointIndex
    from nbvplan.scene import Scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", type=Path, default=[ROOT / "examples" / "house.obj"])
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print("| mesh | GT points | views | sampled order (s) | Morton order (s) | speed-up | identical |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for path in a.meshes:
        scene = Scene(load_mesh(path))
        gt = scene.gt
        trees = [PointIndex(o.centers) for o in scene.observations()]
        best = {"sampled": np.inf, "morton": np.inf}
        out = {}
        for _ in range(a.repeats):
            for way in ("sampled", "morton"):
                t = time.perf_counter()
                out[way] = [tree.distances(gt.points, sort=False) if way == "sampled" else tree.distances(gt.queries) for tree in trees]
                best[way] = min(best[way], time.perf_counter() - t)
        same = all(np.array_equal(x, y) for x, y in zip(out["sampled"], out["morton"]))
        print(
            f"| {path.name} | {len(gt)} | {len(trees)} | {best['sampled']:.2f} | {best['morton']:.2f} | "
            f"{best['sampled'] / best['morton']:.2f}x | {'yes' if same else 'NO'} |"
        )


if __name__ == "__main__":
    main()
