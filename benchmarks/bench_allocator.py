"""The oracle data step with glibc's default allocator against :func:`nbvplan.parallel.keep_freed_memory`.

Usage: python benchmarks/bench_allocator.py [MESH ...] [--repeats 2]

For each mesh (default: the shipped example, examples/house.obj) it rolls out the oracle data of
``nbvplan train all``'s recipe (:func:`nbvplan.training.rollout_mesh`, the per-mesh work of
``nbvplan train data``) in two fresh processes at one thread, one with the default allocator and
one with ``keep_freed_memory()`` called first, as the data step's worker processes do. Each
process rolls the mesh out ``--repeats`` times and reports its best time (the first includes the
imports and first-use set-up a worker pays once). The two kinds of process alternate, and the
rollouts' arrays are compared bit for bit.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import hashlib, json, sys, time
import torch
torch.set_num_threads(1)
from nbvplan.parallel import keep_freed_memory
from nbvplan.dataset import rollout_mesh
from nbvplan.training import TrainAllConfig
if sys.argv[2] == "1":
    assert keep_freed_memory()
recipe = TrainAllConfig()
times = []
for _ in range(int(sys.argv[3])):
    t = time.perf_counter()
    data = rollout_mesh(sys.argv[1], recipe.data_config(), recipe.scene_config())
    times.append(time.perf_counter() - t)
h = hashlib.sha256()
for k in sorted(data):
    h.update(k.encode()); h.update(data[k].tobytes())
print(json.dumps({"times": times, "sha": h.hexdigest()}))
"""


def _run(mesh: Path, keep: bool, repeats: int) -> dict:
    from nbvplan.parallel import ONE_THREAD_ENV

    env = dict(os.environ, **ONE_THREAD_ENV)  # as the data step's worker processes
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(mesh), "1" if keep else "0", str(repeats)],
        env=env, check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", type=Path, default=[ROOT / "examples" / "house.obj"])
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    print("| mesh | default allocator (s) | keep_freed_memory (s) | speed-up | identical |")
    print("|---|---:|---:|---:|---|")
    for mesh in a.meshes:
        base = _run(mesh, False, a.repeats)
        kept = _run(mesh, True, a.repeats)
        b, k = min(base["times"]), min(kept["times"])
        same = "yes" if base["sha"] == kept["sha"] else "NO"
        print(f"| {mesh.name} | {b:.2f} | {k:.2f} | {b / k:.2f}x | {same} |", flush=True)


if __name__ == "__main__":
    main()
