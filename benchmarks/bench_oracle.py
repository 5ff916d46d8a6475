"""The oracle's completeness rows searched below the current distances, against full searches.

Usage: python benchmarks/bench_oracle.py [MESH ...] [--repeats 2] [--rollout]

For each mesh (default: the shipped example, examples/house.obj) it ray-casts the 120 candidate
views of the default scene and captures the two base views of ``nbvplan train data`` (the
dataset's seed 0), then times the step that dominated the oracle data: each candidate's distance
from every ground-truth point, all 120 of them. Both ways run in this process, interleaved
``--repeats`` times on the same views, and the best time of each is printed:

- ``full``: one unbounded KD-tree query of all G points per view (``OracleScorer.bounded =
  False``, what the oracle did before);
- ``bounded``: the queries searched only below each point's distance to the base views'
  reconstruction (:class:`nbvplan.neighbours.BoundedQueries`, what the oracle does now).

Each time is the oracle's first step after the base views: all 120 rows, then the RRI.

It checks that the oracle's RRI of every candidate is the same bit for bit both ways and prints
the ratio. ``--rollout`` also times the mesh's whole ``nbvplan train data`` rollout (9 stages)
with today's code, so the step's share of it can be read. Run it at one thread
(``OMP_NUM_THREADS=1``) to match the data step's workers.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from nbvplan.dataset import DataConfig, base_views, mesh_seed, rollout_mesh
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene
    from nbvplan.scoring import make_scorer
    from nbvplan.state import PlanState

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", type=Path, default=[ROOT / "examples" / "house.obj"])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--rollout", action="store_true", help="also time the whole rollout of each mesh")
    a = ap.parse_args()
    print("| mesh | GT points | views | full (s) | bounded (s) | speed-up | same RRI |" + (" rollout (s) |" if a.rollout else ""))
    print("|---|---:|---:|---:|---:|---:|---|" + ("---:|" if a.rollout else ""))
    for path in a.meshes:
        mesh = load_mesh(path)
        scene = Scene(mesh)
        views = scene.observations()
        rng = np.random.default_rng(mesh_seed(mesh.name, DataConfig().seed))
        state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))))
        best = {"full": np.inf, "bounded": np.inf}
        rri = {}
        for _ in range(a.repeats):
            for way in ("full", "bounded"):
                oracle = make_scorer("oracle")
                oracle.bounded = way == "bounded"
                oracle.reset(scene, 0)
                t = time.perf_counter()
                rri[way] = oracle.score(state)  # the first step: every completeness row, then the RRI
                best[way] = min(best[way], time.perf_counter() - t)
        same = np.array_equal(rri["full"], rri["bounded"])
        line = (
            f"| {path.name} | {len(scene.gt)} | {len(views)} | {best['full']:.2f} | {best['bounded']:.2f} | "
            f"{best['full'] / best['bounded']:.2f}x | {'yes' if same else 'NO'} |"
        )
        if a.rollout:
            t = time.perf_counter()
            rollout_mesh(str(path), DataConfig())
            line += f" {time.perf_counter() - t:.1f} |"
        print(line, flush=True)


if __name__ == "__main__":
    main()
