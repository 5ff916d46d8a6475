"""The real-building validation set: real building models that VIN's training never saw.

Usage: python experiments/real_buildings.py [--root ../shared/meshes] > runs/real_buildings.txt

The set is ``experiments/real_buildings.txt`` (paths under ``--root``), printed one per line for
``nbvplan evaluate $(cat runs/real_buildings.txt) ...``. It was fixed in advance, by rule, before
any result on it was looked at: the FlightGear buildings of ``--root`` (real models of houses,
farms, shops, factories, churches; none from our generator) that are not among the meshes the
JSON of the weights of the time lists (training and its validation split), in sorted order, every
k-th one so that 48 of them are spread over the whole sorted list. ``--derive --weights W
[--count N]`` applies that rule again to the weights ``W`` (the list is what it gives for the
weights with SHA-256 45870b6b..., the first two members of today's; today's JSON also lists the
extra buildings of their last two members, chosen outside this set). The 0 A.D. assets and
CGAL's samples are reserved for independent evaluation and are not used.

``--table RUN [RUN ...] [--vin-from RUN2 ...]`` instead prints the table of evaluate runs (finished,
or the meshes they have finished; several runs are pooled, e.g. the seeds of separate runs; VIN's
plans taken from RUN2, e.g. ``--policies vin`` with other weights): per step, each policy's mean
over the plans (one per mesh and seed) of the Chamfer distance as % of each mesh's bounding-box
diagonal (so a 30 m farm and a 3 m shed weigh alike), VIN / coverage, VIN / the best baseline
(the lowest of every policy but VIN and the oracle) and the share of the coverage-to-oracle gap
VIN closes, ``(coverage - VIN) / (coverage - oracle)``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

LIST = Path(__file__).with_name("real_buildings.txt")
"""The set: 48 paths relative to the meshes' root."""


def real_buildings(root: Path, count: int, seen: set[str]) -> list[Path]:
    """``count`` unseen FlightGear buildings of ``root``, evenly spaced in sorted order."""
    pool = [p for p in sorted((root / "buildings-flightgear").glob("*.ply"))
            if str(p.resolve()) not in seen]
    if len(pool) < count:
        raise SystemExit(f"error: only {len(pool)} unseen buildings under {root}")
    step = len(pool) / count
    return [pool[int(i * step)] for i in range(count)]


def _runs(run: Path) -> list[dict]:
    """The plans of an evaluate run (finished, or the meshes it has finished)."""
    done = run / "evaluate.json"
    if done.is_file():
        return json.loads(done.read_text())["runs"]
    return [r for p in sorted((run / "meshes").glob("*.json")) for r in json.loads(p.read_text())["result"]["runs"]]


def table(runs_in: list[Path], steps=(3, 4, 5, 6, 8, 10, 15, 20), vin_from: list[Path] | None = None, seed: int | None = None) -> str:
    """The markdown table of the runs ``runs_in`` pooled (module docstring); ``vin_from``: take
    VIN's plans from these runs instead (other weights, the baselines of ``runs_in``), on the plans
    both have; ``seed``: only the plans of that seed of the base views."""
    import numpy as np

    runs = [r for run in runs_in for r in _runs(run)]
    if vin_from:
        runs = [r for r in runs if r["policy"] != "vin"] + [r for run in vin_from for r in _runs(run) if r["policy"] == "vin"]
    if seed is not None:
        runs = [r for r in runs if r["seed"] == seed]
    if len({(r["policy"], r["mesh"], r["seed"]) for r in runs}) < len(runs):
        raise SystemExit("error: two runs hold the same plan (policy, mesh and seed); give each plan once")
    rel: dict[str, dict[tuple[str, int], list[float]]] = {}
    for r in runs:
        rel.setdefault(r["policy"], {})[(r["mesh"], r["seed"])] = [100.0 * s["chamfer"] / r["diagonal_m"] for s in r["steps"]]
    plans = sorted(set.intersection(*(set(v) for v in rel.values())))
    policies = [p for p in ("coverage", "volumetric", "uniform", "random", "oracle", "vin") if p in rel]
    baselines = [p for p in policies if p not in ("vin", "oracle")]

    def mean(p: str, step: int) -> float:
        return float(np.mean([rel[p][m][min(step, len(rel[p][m])) - 1] for m in plans]))

    head = ["views", *policies, "VIN / coverage", "VIN / best baseline", "gap closed"]
    seeds = sorted({k[1] for k in plans})
    lines = [f"{len({k[0] for k in plans})} meshes, seeds {seeds}, {len(plans)} plans per policy: mean Chamfer distance as % of the diagonal", "",
             "| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for k in steps:
        m = {p: mean(p, k) for p in policies}
        best = min(m[p] for p in baselines)
        gap = (m["coverage"] - m["vin"]) / (m["coverage"] - m["oracle"]) if m["coverage"] > m["oracle"] else float("nan")
        lines.append("| " + " | ".join([str(k), *(f"{m[p]:.3f}" for p in policies), f"{m['vin'] / m['coverage']:.2f}",
                                        f"{m['vin'] / best:.2f}", f"{100 * gap:.0f} %"]) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("../shared/meshes"))
    ap.add_argument("--derive", action="store_true", help="apply the set's rule to --weights instead of printing the set")
    ap.add_argument("--count", type=int, default=48)
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    ap.add_argument("--table", type=Path, nargs="+", help="print the table of these evaluate runs, pooled, instead")
    ap.add_argument("--vin-from", type=Path, nargs="+", help="with --table: VIN's plans from these runs (e.g. other weights)")
    ap.add_argument("--seed", type=int, help="with --table: only the plans of this seed")
    ap.add_argument("--steps", default="3,4,5,6,8,10,15,20", help="with --table: the numbers of views to list (no more than every run planned)")
    a = ap.parse_args()
    if a.table is not None:
        print(table(a.table, steps=tuple(int(k) for k in a.steps.split(",")), vin_from=a.vin_from, seed=a.seed))
        return
    if not a.derive:
        for line in LIST.read_text().split():
            print(a.root / line)
        return
    meta = json.loads(a.weights.with_suffix(".json").read_text())
    from nbvplan.dataset import mesh_path

    seen = {str(Path(mesh_path(k)).resolve()) for k in meta["data"].get("meshes", {})}
    for p in real_buildings(a.root, a.count, seen):
        print(p)


if __name__ == "__main__":
    main()
