"""Print one markdown table of mean Chamfer distance from several ``evaluate`` folders side by side.

Usage: python experiments/noise_table.py runs/noise/none runs/noise/kinect runs/noise/realsense [--views 3,4,5,6,10,20]

Columns: each folder's name x each policy; cells: mean Chamfer distance in mm; last rows: the
VIN/coverage ratio per folder when both policies ran. The README's depth-noise table is this
script's output over the three evaluations its commands write.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--views", default="3,4,5,6,10,20")
    a = ap.parse_args()
    views = [int(v) for v in a.views.split(",")]
    docs = {f.name: json.loads((f / "evaluate.json").read_text()) for f in a.folders}
    cols = [(n, p) for n, d in docs.items() for p in d["summary"]]
    print("| views | " + " | ".join(f"{p}, {n}" for n, p in cols) + " |")
    print("|---:|" + "---:|" * len(cols))
    for v in views:
        cells = []
        for n, p in cols:
            s = docs[n]["summary"][p]
            cells.append(f"{10 * s['chamfer_cm'][s['views'].index(v)]:.2f}")
        print(f"| {v} | " + " | ".join(cells) + " |")
    ratio = []
    for n, d in docs.items():
        s = d["summary"]
        if "vin" in s and "coverage" in s:
            r = [s["vin"]["chamfer_cm"][s["vin"]["views"].index(v)] / s["coverage"]["chamfer_cm"][s["coverage"]["views"].index(v)] for v in views]
            ratio.append(f"VIN / coverage, {n}: " + ", ".join(f"{x:.2f}" for x in r))
    meshes = {n: d["meshes"] for n, d in docs.items()}
    print()
    print("; ".join(ratio) + f" (at {', '.join(map(str, views))} views; meshes: {meshes})")
