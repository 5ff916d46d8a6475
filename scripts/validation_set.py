"""Print a validation set that VIN's training never saw: held-out houses and unseen real meshes.

Usage: python scripts/validation_set.py --houses-out runs/val_houses [--houses 15]
           [--real ../shared/meshes --real-count 15] [--weights weights/vin.safetensors]

Writes ``--houses`` procedural houses with seeds 1000, 1001, ... (training uses seeds from 0) into
``--houses-out`` (kept if already there), and picks ``--real-count`` category-balanced real meshes
that are not among the meshes listed in the weights' JSON (training and its validation split; a
seen mesh is replaced by another of the same folder), then prints all paths on one line for
``nbvplan evaluate``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from nbvplan.dataset import mesh_path
from nbvplan.houses import generate_house, write_mesh
from nbvplan.mesh_files import sample_meshes


def unseen_real(root: Path, count: int, seen: set[str]) -> list[Path]:
    """``count`` category-balanced meshes of ``root`` (``sample_meshes`` at offset 1) whose resolved
    paths are not in ``seen``; a seen mesh is replaced by one of the same sub-folder (from offsets
    8, 15, ...), so every folder keeps its share. Sorted by folder, then path."""
    first = sample_meshes(root, count, offset=1)
    quota = Counter(p.parent for p in first)
    real: list[Path] = []
    offset = 1
    while len(real) < count and offset < 50:
        for p in first if offset == 1 else sample_meshes(root, count, offset=offset):
            if str(p.resolve()) not in seen and p not in real and quota[p.parent] > 0:
                real.append(p)
                quota[p.parent] -= 1
        offset += 7
    return sorted(real, key=lambda p: (p.parent.name, str(p)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses-out", type=Path, required=True)
    ap.add_argument("--houses", type=int, default=15)
    ap.add_argument("--real", type=Path, default=None)
    ap.add_argument("--real-count", type=int, default=15)
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    a = ap.parse_args()
    seen = set()
    meta = a.weights.with_suffix(".json")
    if meta.is_file():
        seen = {str(Path(mesh_path(k)).resolve()) for k in json.loads(meta.read_text())["data"].get("meshes", {})}
    a.houses_out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(a.houses):
        p = a.houses_out / f"house_{1000 + i:04d}.obj"
        if not p.exists():
            write_mesh(generate_house(1000 + i), p)
        paths.append(p)
    if a.real is not None:
        paths += unseen_real(a.real, a.real_count, seen)
    print(" ".join(str(p) for p in paths))


if __name__ == "__main__":
    main()
