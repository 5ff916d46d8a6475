"""The data step's cost: one mesh's oracle rollout (``nbvplan train data``), this code against a baseline.

Usage: python benchmarks/bench_rollout.py [MESH ...] [--baseline REV] [--repeats 2] [--stages 9]

For each mesh (default: the shipped example, examples/house.obj) it times ``rollout_mesh`` at the
dataset defaults (9 stages, seed 0), what each of ``train data``'s workers does per mesh: load
the mesh, ray-cast the 120 candidates, sample the ground truth, the oracle's per-candidate arrays,
then each stage's exact RRI and features. Every rollout runs in its own process at one thread and
with :func:`nbvplan.parallel.keep_freed_memory`, as the workers do, after a rollout of a small box
that loads the imports and the compiled kernels (as a worker has them after its first mesh); only
the mesh's rollout is timed. With ``--baseline REV`` (a git revision) the same rollout is also run
with that revision's code, checked out in a temporary worktree and put first on ``PYTHONPATH``;
the two alternate ``--repeats`` times, the best time of each is printed with their ratio, and the
SHA-256 of each rollout's arrays tells whether the two made the same data, bit for bit.
``--stages 1`` times the rollout of the first decision alone (what a dataset read only for the
third view's members needs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
import torch
torch.set_num_threads(1)
from nbvplan.parallel import keep_freed_memory
keep_freed_memory()  # as every worker of the data step does first
import tempfile, trimesh
from nbvplan.dataset import DataConfig, rollout_mesh
from nbvplan.scene import SceneConfig
from nbvplan.candidates import ShellConfig
with tempfile.TemporaryDirectory() as tmp:  # imports and compiled kernels loaded first, as in a worker after its first mesh
    trimesh.creation.box(extents=(2.0, 1.5, 1.0)).export(tmp + "/box.obj")
    rollout_mesh(tmp + "/box.obj", DataConfig(stages=2), SceneConfig(width=64, height=64, shells=ShellConfig(count=40)))
t = time.perf_counter()
data = rollout_mesh(sys.argv[1], DataConfig(stages=int(sys.argv[2])))
seconds = time.perf_counter() - t
h = hashlib.sha256()
for k in sorted(data):
    h.update(k.encode()); h.update(np.ascontiguousarray(data[k]).tobytes())
print(json.dumps({"seconds": seconds, "sha256": h.hexdigest(), "samples": int(len(data["rri"]))}))
"""


def run(env: dict, mesh: Path, stages: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(mesh), str(stages)], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", type=Path, default=[ROOT / "examples" / "house.obj"])
    ap.add_argument("--baseline", help="a git revision whose code is timed beside this one, in the same run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--stages", type=int, default=9)
    a = ap.parse_args()
    plain = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT / "src")}
    envs = {"this": plain}
    with tempfile.TemporaryDirectory() as tmp:
        if a.baseline:
            tree = Path(tmp) / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), a.baseline], check=True, capture_output=True)
            envs["baseline"] = {**plain, "PYTHONPATH": str(tree / "src")}
        try:
            head = "| mesh | samples | this (s) |" + (f" baseline {a.baseline} (s) | this / baseline | same data |" if a.baseline else "")
            print(head)
            print("|---|---:|---:|" + ("---:|---:|---|" if a.baseline else ""))
            totals = dict.fromkeys(envs, 0.0)
            for mesh in a.meshes:
                best, sha, samples = dict.fromkeys(envs, float("inf")), {}, 0
                for _ in range(a.repeats):
                    for name, env in envs.items():
                        r = run(env, mesh, a.stages)
                        best[name] = min(best[name], r["seconds"])
                        sha.setdefault(name, set()).add(r["sha256"])
                        samples = r["samples"]
                for k in envs:
                    totals[k] += best[k]
                line = f"| {mesh.name} | {samples} | {best['this']:.1f} |"
                if a.baseline:
                    same = len(sha["this"] | sha["baseline"]) == 1
                    line += f" {best['baseline']:.1f} | {best['this'] / best['baseline']:.2f} | {'yes' if same else 'NO'} |"
                print(line, flush=True)
            if a.baseline:
                print(f"\nall meshes: this {totals['this']:.1f} s, baseline {totals['baseline']:.1f} s, ratio {totals['this'] / totals['baseline']:.2f}")
        finally:
            if a.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(Path(tmp) / "baseline")], check=False, capture_output=True)


if __name__ == "__main__":
    main()
