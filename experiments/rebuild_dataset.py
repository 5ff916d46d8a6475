"""Roll out some of a dataset's meshes again into a fresh folder: the time it takes, and whether the
shards come out bit-identical.

Usage: python experiments/rebuild_dataset.py DATASET --out FRESH [--workers 2] [MESH ...]

Uses the settings stored in ``DATASET/manifest.json`` (so the shards must match) and the meshes
given (keys as listed in the manifest; default: all of them). Prints the wall time, the sum of
the per-mesh times, the same sum from the stored manifest, and how many shards are identical
(in every array the rebuilt shard has: a stored shard that still holds F_pose, which the data
step no longer stores, is compared without it; the count of such shards is printed).
For example, to time the first 30 houses and 18 real meshes of ``nbvplan train all``'s dataset again:

    python experiments/rebuild_dataset.py runs/train/dataset --out runs/retime runs/train/houses/house_00[0-2]?.obj $(python scripts/sample_meshes.py ../shared/meshes --count 18)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main() -> None:
    from nbvplan.dataset import build_dataset, read_manifest, stored_configs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("meshes", nargs="*")
    a = ap.parse_intermixed_args()
    if a.out.exists():
        raise SystemExit(f"error: '{a.out}' exists; give a fresh folder")
    manifest = read_manifest(a.dataset)
    stored = manifest["meshes"]
    keys = a.meshes or list(stored)
    missing = [k for k in keys if k not in stored]
    if missing:
        raise SystemExit(f"error: '{missing[0]}' is not in {a.dataset}/manifest.json; give meshes as the manifest lists them")
    data, scene = stored_configs(manifest)
    t = time.perf_counter()
    fresh = build_dataset([(k, stored[k]["category"], stored[k]["split"]) for k in keys], a.out, data, a.workers, scene_config=scene)
    wall = time.perf_counter() - t
    same = older = 0
    for k in keys:
        x, y = np.load(a.dataset / stored[k]["shard"]), np.load(a.out / fresh["meshes"][k]["shard"])
        older += "pose" in x.files and "pose" not in y.files
        same += set(y.files) <= set(x.files) and set(x.files) - set(y.files) <= {"pose"} and all(np.array_equal(x[n], y[n]) for n in y.files)
    print(f"{len(keys)} meshes, {a.workers} workers: wall {wall:.0f} s; sum of per-mesh times {sum(fresh['meshes'][k]['seconds'] for k in keys):.0f} s "
          f"(stored manifest {sum(stored[k]['seconds'] for k in keys):.0f} s); identical shards {same}/{len(keys)}"
          + (f" ({older} stored with F_pose, compared without it)" if older else ""))


if __name__ == "__main__":
    main()
