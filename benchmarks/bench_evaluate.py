"""Evaluation at scale: one evaluation run serially, in 2 worker processes and on a local Ray.

Usage: python benchmarks/bench_evaluate.py [MESH_ROOT] [--count 16] [--policies coverage,random] [--max-views 10]

Evaluates ``--count`` category-balanced meshes of MESH_ROOT (default ``../shared/meshes``; see
``scripts/sample_meshes.py``) three times in this one run, with the same settings:

1. ``workers=1`` (the baseline, in this process);
2. ``workers=2`` (two spawned processes, one torch thread each);
3. Ray, ``ray.init(num_cpus=2)`` (a local instance with 2 CPUs), when Ray is installed.

First it times the first ``--thread-check`` meshes in this process (after one untimed warm-up
mesh) with torch's default threads and with 1, a rough estimate of what two 1-thread workers can
gain over one process. Then it prints each
wall time, the speed-ups over the baseline, and whether every result (all runs, every step's
metrics, the summaries) is identical to the baseline's, timings aside. Target on
the 2-core CI machine: 2 workers at least 1.7x faster than 1, and identical results everywhere.
Start-up costs (spawning workers, starting Ray) are inside the measured times.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", type=Path, default=ROOT.parent / "shared" / "meshes")
    ap.add_argument("--count", type=int, default=16)
    ap.add_argument("--policies", default="coverage,random")
    ap.add_argument("--max-views", type=int, default=10)
    ap.add_argument("--thread-check", type=int, default=3, help="meshes timed in-process with 2 and 1 torch threads")
    a = ap.parse_args()

    from nbvplan.evaluation import EvaluateConfig, evaluate, parse_policies, without_timings
    from nbvplan.mesh_files import sample_meshes

    meshes = sample_meshes(a.root, a.count)
    cfg = EvaluateConfig(policies=parse_policies(a.policies), max_views=a.max_views)
    print(f"{len(meshes)} meshes from {a.root}, policies {a.policies}, {a.max_views} views, default scene (512x512, 120 candidates)")
    backends = [("workers=1", {"workers": 1}), ("workers=2", {"workers": 2})]
    import importlib.util

    if importlib.util.find_spec("ray") is not None:
        backends.append(("ray num_cpus=2", {"workers": 2, "ray_address": "local"}))
    else:
        print("Ray is not installed (pip install 'nbvplan[ray]'): no Ray run")
    # How much one process already uses both cores: the first meshes with torch's default threads, then 1.
    import torch

    from nbvplan.evaluation import evaluate_mesh

    few = meshes[: a.thread_check]
    default_threads = torch.get_num_threads()
    evaluate_mesh((str(meshes[-1]), "x", cfg))  # warm-up (imports, first torch kernels), not timed
    times = {}
    for n in (default_threads, 1):
        torch.set_num_threads(n)
        t = time.perf_counter()
        for m in few:
            evaluate_mesh((str(m), "x", cfg))
        times[n] = time.perf_counter() - t
    torch.set_num_threads(default_threads)
    print(
        f"one process, first {len(few)} meshes: {times[default_threads]:.1f} s with {default_threads} torch threads, "
        f"{times[1]:.1f} s with 1 -> two 1-thread workers: about {2 * times[default_threads] / times[1]:.2f}x (an estimate from these meshes)"
    )
    base = None
    base_s = None
    for name, kw in backends:
        t = time.perf_counter()
        doc = evaluate(meshes, cfg, **kw)
        sec = time.perf_counter() - t
        same = "baseline" if base is None else ("identical" if without_timings(doc) == base else "DIFFERENT")
        if base is None:
            base, base_s = without_timings(doc), sec
        print(f"{name:>15}: {sec:7.1f} s   speed-up {base_s / sec:4.2f}x   results {same}   ({doc['meshes']} meshes, {len(doc['runs'])} runs)")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
