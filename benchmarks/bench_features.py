"""Cost of VIN's input features by raster size, side by side in one process.

    python benchmarks/bench_features.py [--rasters 128,256] [--grid 32] [--views 5] [--repeats 5]
        [--free-space [--cells 128] [--maps-weights W [--samples 16]]]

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
grid's unknown shares are from the exact ones. It also times the grid maps with the rays stopped
at the nearest surface of each cell of the image features' own z-buffer (``--surface features``
of ``free_space.py plan``: no second z-buffer; with 32 and with 16 samples per ray; the features
with that cell depth are a row of their own), and, at the same state, a coverage step and a
shipped VIN step, so that a VIN step with the maps can be put against the step bound (at most 3x
a coverage step) from figures of one run. ``--maps-weights`` (a 13-channel VIN, e.g. one fitted by
``free_space.py``) also times that step itself: ``free_space.MapsVINScorer`` with those weights,
the grid maps (``--cells``) at ``--samples`` (16) per ray stopped at the features' surface, carving
the view it captured.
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
    ap.add_argument("--maps-weights", type=Path, help="with --free-space: also time a whole VIN step with the maps, with these 13-channel weights")
    ap.add_argument("--samples", type=int, default=16, help="samples per ray of that step's maps (with --maps-weights)")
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
        cfg0 = FeatureConfig(raster=rasters[0], grid=a.grid)
        jobs[f"{rasters[0]}, with the cells' surface depth"] = lambda: candidate_features(state, cfg0, cell_depth=True)
        hit = candidate_features(state, cfg0, cell_depth=True).cell_depth
        fast = {n: FreeSpaceConfig(rays=a.grid, carve="grid", cells=a.cells, samples=n, surface="features") for n in (32, 16)}
        for n, cfg in fast.items():
            jobs[f"grid maps stopped at the features' surface, {n} samples"] = lambda cfg=cfg: free_space_maps(*args, cfg, carved=carved, hit=hit)
        from nbvplan.scoring import make_scorer

        steps = {"coverage": make_scorer("coverage"), "vin": make_scorer("vin")}
        for name, scorer in steps.items():
            scorer.reset(scene, 0)
            jobs[f"{name} step (the product's scorer)"] = lambda scorer=scorer: scorer.score(state)
        if a.maps_weights:
            from free_space import MapsVINScorer

            from nbvplan.model import load_weights

            maps_vin = MapsVINScorer(load_weights(a.maps_weights, channels=None), "grid", samples=a.samples, surface="features", cells=a.cells)
            maps_vin.reset(scene, 0)
            maps_vin.score(state)

            def maps_step():  # the step as a plan pays it: carve the view just captured, then score
                maps_vin.carved.carved -= 1
                return maps_vin.score(state)

            jobs[f"VIN step with the maps ({a.samples} samples, the features' surface), carving one view"] = maps_step
        exact, grid = free_space_maps(*args, fs_cfg), free_space_maps(*args, grid_cfg, carved=carved)
        print(f"# unknown share per ray, grid against exact: mean |difference| {np.abs(exact[:, 0] - grid[:, 0]).mean():.4f}, "
              f"correlation {np.corrcoef(exact[:, 0].ravel(), grid[:, 0].ravel())[0, 1]:.4f}; visible share equal: {np.array_equal(exact[:, 1], grid[:, 1])}")
        for n, cfg in fast.items():
            f = free_space_maps(*args, cfg, carved=carved, hit=hit)
            print(f"# {n} samples, rays stopped at the features' surface, against exact: unknown share mean |difference| "
                  f"{np.abs(exact[:, 0] - f[:, 0]).mean():.4f} (correlation {np.corrcoef(exact[:, 0].ravel(), f[:, 0].ravel())[0, 1]:.4f}), "
                  f"visible share {np.abs(exact[:, 1] - f[:, 1]).mean():.4f} (correlation {np.corrcoef(exact[:, 1].ravel(), f[:, 1].ravel())[0, 1]:.4f})")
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
    if a.free_space:
        med = {name: float(np.median(t)) for name, t in times.items()}
        cov, vin = med["coverage step (the product's scorer)"], med["vin step (the product's scorer)"]
        extra = med[f"carving one view into the {a.cells}^3 grid"] + med[f"{rasters[0]}, with the cells' surface depth"] - base
        for n in (32, 16):
            step = vin + extra + med[f"grid maps stopped at the features' surface, {n} samples"]
            print(f"# a VIN step with the grid maps ({n} samples, rays stopped at the features' surface), estimated as the "
                  f"VIN step + carving one view + the cells' depth + the maps: {step:.3f} s = {step / cov:.2f}x the coverage step "
                  f"(bound: <= 1.5 s and <= 3x: {'met' if step <= 1.5 and step <= 3 * cov else 'NOT met'})")
        if a.maps_weights:
            step = med[f"VIN step with the maps ({a.samples} samples, the features' surface), carving one view"]
            print(f"# the VIN step with the maps, timed: {step:.3f} s = {step / cov:.2f}x the coverage step "
                  f"(bound: <= 1.5 s and <= 3x: {'met' if step <= 1.5 and step <= 3 * cov else 'NOT met'})")


if __name__ == "__main__":
    main()
