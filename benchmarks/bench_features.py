"""Cost of VIN's input features by raster size, side by side in one process.

    python benchmarks/bench_features.py [--rasters 128,256] [--grid 32] [--views 5] [--repeats 5] [--free-space]

On the example house after ``--views`` captured views (the paper's two base views from seed 0,
then evenly spread candidates), it times the features of all 120 candidates
(:func:`nbvplan.training.candidate_features`: the z-buffer, the pooling, F_v, the hull counts) at
each raster, interleaved round by round so that a slow moment of the machine hits every size
alike, and prints the median time per size and its ratio to the first size. The network's input
(the ``--grid``) is the same for every raster. ``--free-space`` also times, in the same rounds,
the space-carving maps of ``benchmarks/free_space.py`` for the same candidates (one ray per grid
cell), an input that is not part of the product.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rasters", default="128,256", help="comma-separated raster sides; the first is the baseline")
    ap.add_argument("--grid", type=int, default=32)
    ap.add_argument("--views", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--free-space", action="store_true", help="also time free_space.py's maps")
    a = ap.parse_args()
    import torch

    from nbvplan.features import FeatureConfig
    from nbvplan.mesh import load_mesh
    from nbvplan.policy import PlanState, base_views
    from nbvplan.scene import Scene
    from nbvplan.training import candidate_features

    rasters = [int(r) for r in a.rasters.split(",")]
    scene = Scene(load_mesh(ROOT / "examples" / "house.obj"))
    first = list(base_views(scene, 0))
    rest = [int(i) for i in np.linspace(0, len(scene.candidates) - 1, a.views + 2).astype(int) if int(i) not in first]
    state = PlanState.start(scene, (first + rest)[: a.views], track_metrics=False)
    jobs = {f"{r}": (lambda c=FeatureConfig(raster=r, grid=a.grid): candidate_features(state, c)) for r in rasters}
    if a.free_space:
        from free_space import FreeSpaceConfig, free_space_maps

        cs, fs_cfg = scene.candidates, FreeSpaceConfig(rays=a.grid)
        jobs[f"free-space maps, {a.grid} x {a.grid} rays"] = lambda: free_space_maps(
            state.score_recon.points, scene.score_voxel_size, cs.poses[state.order], cs.poses, cs.intrinsics, scene.center, scene.radius, fs_cfg
        )
    for job in jobs.values():
        job()  # warm-up
    times: dict[str, list[float]] = {name: [] for name in jobs}
    for _ in range(a.repeats):
        for name, job in jobs.items():
            t = time.perf_counter()
            job()
            times[name].append(time.perf_counter() - t)
    print(f"# VIN features of {len(scene.candidates)} candidates, example house, {a.views} views "
          f"(torch {torch.__version__}, {torch.get_num_threads()} threads, grid {a.grid}, median of {a.repeats})")
    print("| raster | seconds | x first |")
    print("|---:|---:|---:|")
    base = float(np.median(times[str(rasters[0])]))
    for name in jobs:
        m = float(np.median(times[name]))
        print(f"| {name} | {m:.3f} | {m / base:.2f} |")


if __name__ == "__main__":
    main()
