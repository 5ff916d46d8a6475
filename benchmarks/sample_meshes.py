"""Print a deterministic, category-balanced sample of mesh paths from a mesh folder.

Usage: python benchmarks/sample_meshes.py ../shared/meshes --count 10 [--offset 0]

The picks come from :func:`nbvplan.evaluation.sample_meshes` (round-robin over the sub-folders,
evenly spaced through each sorted file list; ``--offset`` shifts them for a disjoint sample). The
README's evaluation commands use it so anyone can rerun them on the same meshes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nbvplan.evaluation import sample_meshes

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--offset", type=int, default=0)
    a = ap.parse_args()
    print(" ".join(str(p) for p in sample_meshes(a.root, a.count, a.offset)))
