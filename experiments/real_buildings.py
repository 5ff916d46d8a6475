"""The real-building validation set: real building models that VIN's training never saw.

Usage: python experiments/real_buildings.py [--root ../shared/meshes] [--count 48]
           [--weights weights/vin.safetensors] > runs/real_buildings.txt

Fixed in advance, by rule, before any result on it was looked at: the FlightGear buildings of
``--root`` (real models of houses, farms, shops, factories, churches; none from our generator)
that are not among the meshes the weights' JSON lists (training and its validation split), in
sorted order, every k-th one so that ``--count`` of them are spread over the whole sorted list.
The 0 A.D. assets and CGAL's samples are reserved for independent evaluation and are not used.

Prints one path per line for ``nbvplan evaluate $(cat runs/real_buildings.txt) ...``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def real_buildings(root: Path, count: int, seen: set[str]) -> list[Path]:
    """``count`` unseen FlightGear buildings of ``root``, evenly spaced in sorted order."""
    pool = [p for p in sorted((root / "buildings-flightgear").glob("*.ply"))
            if str(p.resolve()) not in seen]
    if len(pool) < count:
        raise SystemExit(f"error: only {len(pool)} unseen buildings under {root}")
    step = len(pool) / count
    return [pool[int(i * step)] for i in range(count)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("../shared/meshes"))
    ap.add_argument("--count", type=int, default=48)
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    a = ap.parse_args()
    meta = json.loads(a.weights.with_suffix(".json").read_text())
    seen = {str(Path(k).resolve()) for k in meta["data"].get("meshes", {})}
    for p in real_buildings(a.root, a.count, seen):
        print(p)


if __name__ == "__main__":
    main()
