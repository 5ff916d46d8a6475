"""Check an ``evaluate`` run against the VIN quality target: VIN <= 0.8 x Cov-NBV at 4 to 6 views,
and no worse than the better of Cov-NBV and random at 10 and 20 views, overall and per category.

Usage: python benchmarks/vin_target.py runs/validation [--floor runs/floor]

Prints the mean Chamfer distance (cm) per policy, VIN / coverage per category, one line per target
point (met or missed, by how much), and, with ``--floor``, what the same meshes give when every
candidate is captured (an ``evaluate --policies random --max-views <all candidates>`` run): the
Chamfer distance that no choice of views from this candidate set gets much below, set against
0.8 x coverage. The README's VIN tables are this script's output.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NEAR, FAR = (4, 5, 6), (10, 20)


def at(summary: dict, policy: str, views: int, key: str = "chamfer_cm") -> float:
    s = summary[policy]
    return s[key][s["views"].index(views)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--floor", type=Path, default=None)
    ap.add_argument("--views", default="2,3,4,5,6,8,10,15,20")
    a = ap.parse_args()
    doc = json.loads((a.run / "evaluate.json").read_text())
    summary, cats = doc["summary"], doc["by_category"]
    for p in ("vin", "coverage", "random"):
        if p not in summary:
            raise SystemExit(f"error: '{a.run}' has no '{p}' runs; evaluate with --policies vin,coverage,random[,oracle]")
    policies = list(summary)
    views = [int(v) for v in a.views.split(",")]
    print(f"# {a.run}: {doc['meshes']} meshes, {doc['seconds']:.0f} s\n")
    print("| views | " + " | ".join(policies) + " | vin / coverage |")
    print("|---:|" + "---:|" * (len(policies) + 1))
    for v in views:
        cells = [f"{at(summary, p, v):.2f}" for p in policies]
        print(f"| {v} | " + " | ".join(cells) + f" | {at(summary, 'vin', v) / at(summary, 'coverage', v):.2f} |")
    shown = (3, *NEAR, *FAR)
    print("\nVIN / coverage per category:\n")
    print("| category (meshes) | " + " | ".join(map(str, shown)) + " |")
    print("|---|" + "---:|" * len(shown))
    for name, s in cats.items():
        cells = [f"{at(s, 'vin', v) / at(s, 'coverage', v):.2f}" for v in shown]
        print(f"| {name} ({s['vin']['runs']}) | " + " | ".join(cells) + " |")
    print("\nTarget:")
    groups = {"overall": summary, **cats}
    for v in NEAR:
        for name, s in groups.items():
            r = at(s, "vin", v) / at(s, "coverage", v)
            print(f"- {v} views, {name}: vin / coverage {r:.3f} ({'met' if r <= 0.8 else f'missed by {r - 0.8:.3f}'})")
    for v in FAR:
        for name, s in groups.items():
            best = min(at(s, "coverage", v), at(s, "random", v))
            r = at(s, "vin", v) / best
            print(f"- {v} views, {name}: vin / best(coverage, random) {r:.3f} ({'met' if r <= 1.0 else f'missed by {100 * (r - 1):.1f} %'})")
    if a.floor is not None:
        fdoc = json.loads((a.floor / "evaluate.json").read_text())
        fs = next(iter(fdoc["summary"].values()))
        last = fs["views"][-1]
        fl = fs["chamfer_cm"][-1]
        print(f"\nAll {last} candidates captured ({a.floor}, {fdoc['meshes']} meshes): mean Chamfer {fl:.2f} cm "
              f"(accuracy {100 * fs['accuracy'][-1]:.2f} cm, completeness {100 * fs['completeness'][-1]:.2f} cm; "
              f"Chamfer = their mean)")
        for v in NEAR:
            need = 0.8 * at(summary, "coverage", v)
            print(f"- {v} views: the target needs {need:.2f} cm, {100 * (fl - need) / fl:.0f} % below the all-candidates figure"
                  if need < fl else f"- {v} views: the target needs {need:.2f} cm, above the all-candidates figure")


if __name__ == "__main__":
    main()
