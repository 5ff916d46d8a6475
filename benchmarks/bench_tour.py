"""Flying a plan as a tour: its length against the greedy order's, and the solver's time.

Usage: python benchmarks/bench_tour.py [--houses 5] [--views 20] [--policy vin] [--clearance 1]

For the shipped example (examples/house.obj) and ``--houses`` generated houses (seeds 1, 2, ...),
plans ``--views`` views with ``--policy`` (default settings otherwise), then prints the length of
the greedy order and of the tour through the same views over the same legs (straight, or with
``--clearance`` kept from the mesh with detours), their ratio and the tour's time (leg tests and
solver). Target: the tour at most 0.45x the greedy order on average.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=5)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--policy", default="vin")
    ap.add_argument("--clearance", type=float, default=None)
    args = ap.parse_args()

    from nbvplan.budget import Budget
    from nbvplan.houses import generate_house
    from nbvplan.mesh import load_mesh
    from nbvplan.pipeline import PlanConfig, flight_tour, run_plan

    meshes = [load_mesh(ROOT / "examples" / "house.obj")] + [generate_house(s) for s in range(1, args.houses + 1)]
    cfg = PlanConfig(policy=args.policy, max_views=args.views, budget=Budget(clearance_m=args.clearance))
    ratios = []
    print(f"{'mesh':>12} {'greedy (m)':>11} {'tour (m)':>9} {'ratio':>6} {'tour s':>7}")
    for m in meshes:
        out = run_plan(m, cfg)
        t = time.perf_counter()
        tour = flight_tour(out.result, out.scene, cfg)
        secs = time.perf_counter() - t
        ratios.append(tour.length_m / tour.greedy_length_m)
        print(f"{m.name:>12} {tour.greedy_length_m:>11.1f} {tour.length_m:>9.1f} {ratios[-1]:>6.3f} {secs:>7.2f}")
    print(f"policy {args.policy}, {args.views} views, clearance {args.clearance}: mean tour / greedy {np.mean(ratios):.3f} (target <= 0.45)")


if __name__ == "__main__":
    main()
