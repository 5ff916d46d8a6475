"""Cost of VIN's input features by raster size, side by side in one process.

    python benchmarks/bench_features.py [--rasters 128,256] [--grid 32] [--views 5] [--repeats 5] [--free-space [--cells 128]]

On the example house after ``--views`` captured views (the paper's two base views from seed 0,
then evenly spread candidates), it times the features of all 120 candidates
(:func:`nbvplan.training.candidate_features`: the z-buffer, the pooling, F_v, the hull counts) at
each raster, interleaved round by round so that a slow moment of the machine hits every size
alike, and prints the median time per size and its ratio to the first size. The network's input
(the ``--grid``) is the same for every raster. ``--free-space`` also times, in the same rounds,
the space-carving maps of ``benchmarks/free_space.py`` for the same candidates (one ray per grid
cell), an input that is not part of the product: exact (every ray sample against every captured
view, so its cost grows with the views) and from a grid of ``--cells`` per side carved once per
view (what one step pays: carving the view it captured, then the lookups), with how far the
grid's unknown shares are from the exact ones.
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
    ap.add_argument("--free-space", action="store_true", help="also time free_space.py's maps, exact and from a carved grid")
    ap.add_argument("--cells", type=int, default=128, help="side of the carved grid (with --free-space)")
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
        from free_space import CarvedSpace, FreeSpaceConfig, free_space_maps

        cs, fs_cfg = scene.candidates, FreeSpaceConfig(rays=a.grid)
        args = (state.score_recon.points, scene.score_voxel_size, cs.poses[state.order], cs.poses, cs.intrinsics, scene.center, scene.radius)
        jobs[f"free-space maps, {a.grid} x {a.grid} rays"] = lambda: free_space_maps(*args, fs_cfg)
        grid_cfg = FreeSpaceConfig(rays=a.grid, carve="grid", cells=a.cells)
        carved = CarvedSpace(scene.center, scene.radius, a.cells)
        carved.update(*args[:3], cs.intrinsics, grid_cfg.depth_raster)

        def carve_last() -> None:  # what a plan step pays to carve the view it just captured
            carved.carved -= 1
            carved.update(*args[:3], cs.intrinsics, grid_cfg.depth_raster)

        jobs[f"carving one view into the {a.cells}^3 grid"] = carve_last
        jobs[f"free-space maps from the grid, {a.grid} x {a.grid} rays"] = lambda: free_space_maps(*args, grid_cfg, carved=carved)
        exact, grid = free_space_maps(*args, fs_cfg), free_space_maps(*args, grid_cfg, carved=carved)
        print(f"# unknown share per ray, grid against exact: mean |difference| {np.abs(exact[:, 0] - grid[:, 0]).mean():.4f}, "
              f"correlation {np.corrcoef(exact[:, 0].ravel(), grid[:, 0].ravel())[0, 1]:.4f}; visible share equal: {np.array_equal(exact[:, 1], grid[:, 1])}")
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
