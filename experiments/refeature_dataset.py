"""Recompute a dataset's VIN features at other feature sizes, keeping its states and oracle labels.

    python experiments/refeature_dataset.py runs/train/dataset --out runs/train256 --raster 256 --grid 32

At the stored sizes it brings a dataset made before shards stored F_pose up to date for
``nbvplan train fit --pose``, the same shards as the data step makes now but for the new field.

A feature-size ablation without the oracle: each mesh's trajectory is replayed from its shard (the
base views from the mesh's seed as ``nbvplan train data`` draws them, then at each stage the one
candidate that left the stored unvisited set), the planning cloud is rebuilt view by view and the
features are computed at the new ``--raster`` / ``--grid``, with F_pose; the RRI labels, groups, stages and
candidate indices are copied. The replayed unvisited sets are checked against the stored ones, and
``--check`` recomputes the features at the stored sizes for the first meshes and compares them bit
for bit with the stored ones. The copy's manifest has the new feature sizes (a fit of it writes
them into the weights, and planning with those weights uses them); everything else is the source's.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np


def replay(args):
    """``(mesh path, shard path, dataset settings, raster, grid)`` -> ``(shard arrays, seconds)``:
    the stored shard with ``grid`` (N, 11, grid, grid) float16 and ``empty`` (N, 2) float32
    recomputed at the given sizes along the stored trajectory (one per mesh)."""
    path, shard, settings, raster, grid = args
    import torch

    torch.set_num_threads(1)
    from lab import replay_trajectory

    from nbvplan.features import FeatureConfig, candidate_features

    t = time.perf_counter()
    stored = dict(np.load(shard))
    config = FeatureConfig(raster=raster, grid=grid)
    out = {"grid": [], "empty": []}
    for state, _, keep in replay_trajectory(path, stored, settings):
        feats = candidate_features(state, config)
        out["grid"].append(feats.grid[keep].astype(np.float16))
        out["empty"].append(feats.empty[keep])
    new = dict(stored)
    new["grid"] = np.concatenate(out["grid"])
    new["empty"] = np.concatenate(out["empty"])
    new.pop("pose", None)  # F_pose of shards made before it was dropped: not recomputed
    return new, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--raster", type=int, required=True)
    ap.add_argument("--grid", type=int, required=True)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--check", type=int, default=0, help="meshes to recompute at the stored sizes first and compare")
    a = ap.parse_args()
    from nbvplan.io import write_json_atomic, write_npz_atomic
    from nbvplan.parallel import run_tasks
    from nbvplan.dataset import read_manifest, stored_configs
    from nbvplan.errors import InputError

    if a.raster % a.grid:
        sys.exit(f"--grid {a.grid} must divide --raster {a.raster}")
    manifest = read_manifest(a.dataset)
    settings = manifest["settings"]
    try:
        stored_configs(manifest)  # one trajectory per mesh, as the replay follows; else refused by name
    except InputError as exc:
        sys.exit(f"error: {exc}")
    keys = sorted(manifest["meshes"])
    if a.check:
        f = settings["data"]["features"]
        for key in keys[: a.check]:
            shard = a.dataset / manifest["meshes"][key]["shard"]
            new, _ = replay((key, shard, settings, f["raster"], f["grid"]))
            old = np.load(shard)
            same = all(np.array_equal(new[k], old[k]) for k in ("grid", "empty", "pose") if k in old)
            print(f"check {Path(key).name}: features at the stored sizes {'identical' if same else 'DIFFER'}")
            if not same:
                sys.exit(1)
    (a.out / "shards").mkdir(parents=True, exist_ok=True)
    out_manifest = copy.deepcopy(manifest)
    out_manifest["settings"]["data"]["features"] = {"raster": a.raster, "grid": a.grid}
    out_manifest["refeatured_from"] = str(a.dataset)
    # The sizes are recorded first so that a rerun into the same --out resumes only a copy at the
    # same sizes; manifest.json comes last, so an interrupted copy does not read as a dataset.
    started, job = a.out / "refeature.json", {"source": str(a.dataset), "settings": out_manifest["settings"]}
    if started.exists():
        if json.loads(started.read_text()) != job:
            sys.exit(f"'{a.out}' holds a copy of another dataset or at other sizes; give a new --out")
    else:
        write_json_atomic(started, job)
    todo = [k for k in keys if not (a.out / manifest["meshes"][k]["shard"]).exists()]
    args = [(k, a.dataset / manifest["meshes"][k]["shard"], settings, a.raster, a.grid) for k in todo]
    t0 = time.perf_counter()
    total = 0.0
    for i, (new, sec) in run_tasks(replay, args, a.workers, None, ordered=True):
        dst = a.out / manifest["meshes"][todo[i]]["shard"]
        write_npz_atomic(dst, new)
        total += sec
        print(f"{i + 1}/{len(todo)} {Path(todo[i]).name}: {sec:.1f} s", flush=True)
    write_json_atomic(a.out / "manifest.json", out_manifest)
    print(f"{len(todo)} meshes in {time.perf_counter() - t0:.0f} s wall clock ({total:.0f} s of work)")


if __name__ == "__main__":
    main()
