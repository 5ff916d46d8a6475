"""Print a deterministic, category-balanced sample of mesh paths from a mesh folder.

Usage: python benchmarks/sample_meshes.py ../shared/meshes --count 10 [--offset 0]

Meshes are taken round-robin over the sub-folders, evenly spaced through each sub-folder's sorted
file list (``--offset`` shifts the picks, for a second disjoint sample). Used by the README's
evaluation commands so that anyone can rerun them on the same meshes.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def sample(root: Path, count: int, offset: int = 0) -> list[Path]:
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    files = {f: sorted(f.glob("*.ply")) for f in folders}
    per = [count // len(folders) + (1 if i < count % len(folders) else 0) for i in range(len(folders))]
    out: list[Path] = []
    for f, n in zip(folders, per):
        fs = files[f]
        if n == 0 or not fs:
            continue
        step = len(fs) / n
        out.extend(fs[(int(i * step) + offset) % len(fs)] for i in range(n))
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--offset", type=int, default=0)
    a = ap.parse_args()
    print(" ".join(str(p) for p in sample(a.root, a.count, a.offset)))
