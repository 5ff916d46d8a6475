"""Cost of VIN's input features by raster size, side by side in one process, beside a coverage and a VIN step.

    python benchmarks/bench_features.py [--rasters 128,256] [--grid 32] [--views 5] [--repeats 5]

On the example house after ``--views`` captured views (the paper's two base views from seed 0,
then evenly spread candidates), it times the features of all 120 candidates
(:func:`nbvplan.features.candidate_features`: the z-buffer, the pooling, F_v, the hull counts) at
each raster, and a whole coverage step and shipped VIN step at the same state, interleaved round by
round so that a slow moment of the machine hits every job alike. It prints the median time of each
job and its ratio to the first raster. The network's input (the ``--grid``) is the same for every
raster.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from nbvplan.features import FeatureConfig, candidate_features
from nbvplan.mesh import load_mesh
from nbvplan.policy import base_views
from nbvplan.scene import Scene
from nbvplan.scoring import make_scorer
from nbvplan.state import PlanState

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rasters", default="128,256", help="comma-separated raster sides; the first is the baseline")
    ap.add_argument("--grid", type=int, default=32)
    ap.add_argument("--views", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()

    rasters = [int(r) for r in a.rasters.split(",")]
    scene = Scene(load_mesh(ROOT / "examples" / "house.obj"))
    first = list(base_views(scene, 0))
    rest = [int(i) for i in np.linspace(0, len(scene.candidates) - 1, a.views + 2).astype(int) if int(i) not in first]
    state = PlanState.start(scene, (first + rest)[: a.views], track_metrics=False)
    jobs = {f"{r}": (lambda c=FeatureConfig(raster=r, grid=a.grid): candidate_features(state, c)) for r in rasters}
    for name in ("coverage", "vin"):
        scorer = make_scorer(name)
        scorer.reset(scene, 0)
        jobs[f"{name} step (the product's scorer)"] = lambda scorer=scorer: scorer.score(state)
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
    print("| job | seconds | x first raster |")
    print("|---:|---:|---:|")
    base = float(np.median(times[str(rasters[0])]))
    for name in jobs:
        m = float(np.median(times[name]))
        print(f"| {name} | {m:.3f} | {m / base:.2f} |")


if __name__ == "__main__":
    main()
