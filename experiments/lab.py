"""Helpers the experiment scripts share and own: code the product no longer carries.

Import it from a script in this folder as ``from lab import ...`` (the scripts run from the
repository root as ``python experiments/NAME.py``, which puts this folder on ``sys.path``).
"""

from __future__ import annotations

import argparse
import sys
import zlib
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from nbvplan.dataset import load_split, read_manifest, stored_configs
from nbvplan.mesh import load_mesh
from nbvplan.policy import base_views
from nbvplan.scene import Scene
from nbvplan.state import PlanState


def mesh_seed(name: str, seed: int) -> int:
    """The per-mesh trajectory seed of ``nbvplan.dataset.rollout_mesh``."""
    return zlib.crc32(f"{name}:{seed}".encode()) & 0x7FFFFFFF


def replay_trajectory(path: str | Path, stored: dict, settings: dict):
    """Walk one mesh's stored trajectory again, without the oracle.

    ``path`` the mesh, ``stored`` its shard's arrays (``group`` and ``candidate`` (N,) at least),
    ``settings`` its dataset's (the manifest's ``settings``). Yields ``(state, rows, keep)`` at each
    stored stage in order: the :class:`nbvplan.state.PlanState` of that stage (base views from the
    mesh's seed as the rollout draws them, no ground-truth metrics), ``rows`` (N,) bool, the shard's
    rows of that stage, and ``keep`` (K,) int64, their candidate indices. Once the caller has used
    the state, the one candidate that leaves the stored unvisited set is captured. Raises
    RuntimeError where the replay departs from the stored trajectory."""
    data_cfg, scene_cfg = stored_configs({"settings": settings})
    mesh = load_mesh(path)
    scene = Scene(mesh, scene_cfg)
    rng = np.random.default_rng(mesh_seed(mesh.name, data_cfg.seed))
    state = PlanState.start(scene, base_views(scene, int(rng.integers(1 << 30))), track_metrics=False)
    groups = np.unique(stored["group"])
    for i, g in enumerate(groups):
        rows = stored["group"] == g
        keep = stored["candidate"][rows].astype(np.int64)
        if not np.array_equal(keep, np.flatnonzero(~state.visited)):
            raise RuntimeError(f"{path}: stage {i} of the replay does not match the stored trajectory")
        yield state, rows, keep
        if i + 1 < len(groups):
            nxt = set(stored["candidate"][stored["group"] == groups[i + 1]].tolist())
            chosen = [int(c) for c in keep if int(c) not in nxt]
            if len(chosen) != 1:
                raise RuntimeError(f"{path}: stage {i + 1} does not drop exactly one candidate")
            state.add_view(chosen[0])


def dataset_groups(datasets: list[Path], split: str) -> list[dict]:
    """The (mesh, stage) groups of ``split`` of each dataset in turn (each group's ``mesh`` key)."""
    return [g for d in datasets for g in load_split(d, read_manifest(d), split)]


def dataset_categories(datasets: list[Path]) -> dict[str, str]:
    """Mesh key -> category over the datasets (the first dataset naming a mesh wins)."""
    out: dict[str, str] = {}
    for d in datasets:
        for key, entry in read_manifest(d)["meshes"].items():
            out.setdefault(key, entry["category"])
    return out


def load_any_weights(path: str | Path, device=None):
    """:func:`nbvplan.model.load_weights` for a VIN of any input channel count (e.g. the 13-channel
    VINs of ``free_space.py``), with every other check the product's loader makes."""
    import json
    from unittest import mock

    from nbvplan import model

    meta_path = Path(path).with_suffix(".json")
    try:
        channels = int(json.loads(meta_path.read_text())["model"]["in_channels"])
    except (OSError, ValueError, KeyError, TypeError):
        return model.load_weights(path, device)  # its own message for a missing or broken file
    with mock.patch.object(model, "CHANNELS", channels):
        return model.load_weights(path, device)


def cell_depth(state, config, device=None) -> np.ndarray:
    """``(C, G, G) float32`` camera-z depth (metres) of the nearest surface pixel in each cell of
    VIN's ``config.raster`` z-buffer of every candidate at ``state``, +inf for a cell with no
    covered pixel: the first surface along each cell's rays."""
    import torch

    from nbvplan.features import raster_intrinsics
    from nbvplan.model import default_device
    from nbvplan.raster import nearest_point_index

    scene, recon = state.scene, state.score_recon
    cs = scene.candidates
    c, r, g = len(cs.poses), config.raster, config.grid
    if len(recon.points) == 0:
        return np.full((c, g, g), np.inf, dtype=np.float32)
    device = device or default_device()
    idx = torch.as_tensor(nearest_point_index(recon.points, scene.score_voxel_size, cs.poses, raster_intrinsics(cs.intrinsics, r)), device=device)
    pts = torch.as_tensor(np.asarray(recon.points, dtype=np.float32), device=device)
    poses = torch.as_tensor(np.asarray(cs.poses, dtype=np.float32), device=device)
    flat = idx.clamp_min(0).view(c, -1)
    zc = torch.einsum("cnk,ck->cn", pts[flat] - poses[:, None, :3, 3], poses[:, :3, 2])
    z_img = torch.where((idx >= 0).view(c, -1), zc, torch.full_like(zc, float("inf"))).view(c, 1, r, r)
    return (-torch.nn.functional.max_pool2d(-z_img, r // g)).view(c, g, g).cpu().numpy().astype(np.float32)


def weights_sha256(path: str | Path) -> str:
    """Hex SHA-256 over the SHA-256 digests of a weights file and the JSON beside it: what scores
    with them (the tensors, and the model and feature config). OSError if either cannot be read."""
    import hashlib

    from nbvplan.io import file_digest

    path = Path(path)
    return hashlib.sha256(file_digest(path) + file_digest(path.with_suffix(".json"))).hexdigest()


def dataset_writer_main(argv: list[str] | None, doc: str, write: Callable[[list[Path], Path], dict], several: bool = False) -> int:
    """The command line of a script that writes a dataset folder ``--out`` made from one dataset
    (``several``: one or more): refuses an existing ``--out`` without ``--force``, prints one
    ``error:`` line and returns 2 for an :class:`nbvplan.errors.InputError` of ``write(sources,
    out)``, else the written manifest's meshes per split and category and returns 0."""
    from nbvplan.errors import InputError

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("datasets" if several else "dataset", type=Path, nargs="+" if several else None)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--force", action="store_true", help="replace an existing --out")
    args = ap.parse_args(argv)
    sources = args.datasets if several else [args.dataset]
    if (args.out / "manifest.json").exists() and not args.force:
        print(f"error: '{args.out}' already holds a dataset; pass --force to replace it or give another --out", file=sys.stderr)
        return 2
    try:
        written = write(sources, args.out)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_dataset_counts(written, args.out)
    return 0


def print_dataset_counts(manifest: dict, out: Path) -> None:
    """Print the meshes of a written dataset's ``manifest`` per split and category, then their total and ``out``."""
    counts = Counter((entry["split"], entry["category"]) for entry in manifest["meshes"].values())
    for (split, category), n in sorted(counts.items()):
        print(f"{split:5s} {category}: {n}")
    print(f"{len(manifest['meshes'])} meshes -> {out}")
