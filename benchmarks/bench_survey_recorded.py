"""A survey loop on recorded frames, as a real drone's pipeline runs it, measured mesh by mesh.

Usage: python benchmarks/bench_survey_recorded.py [--houses 6] [--buildings 6] [--views 10]
       [--seed 1] [--clearance 1] [--policy vin] [--ground] [--meshes DIR] [--out table.md] [--keep DIR]

For each mesh (``--houses`` generated houses, seeds 8000 on, which no test or tuning uses, and the
first ``--buildings`` real buildings of ``../shared/meshes/buildings-flightgear`` listed below, at
their real size), through the installed CLI as a pipeline calls it:

1. ``nbvplan capture MESH --base-views --seed S`` (the paper's two base views, pitched down at
   the building; with ``--ground``, over a ground plane under it, as a drone sees it: the meshes
   alone leave sky all round, which frees nothing), then the ``nbvplan`` block is removed from
   ``transforms.json``, as a real drone's frames carry none;
2. ``nbvplan next FRAMES --json --clearance C --max-views V --policy P`` with every other option
   at its default (``--up auto``, ``--fly known-free``, ``--scene auto``); exit 0: capture the
   view (``nbvplan capture --pose``), remove the block again, repeat; exit 3: done; exit 4: stuck;
3. ``nbvplan plan MESH --fly recon --order greedy --max-views V --seed S --clearance C``: the plan
   with the mesh's shells and the paper's flight rule, for comparison.

Per mesh it prints: the views reached, whether the survey stalled (exit 4 before ``--max-views``),
the largest error of ``--up auto`` over the calls (degrees), the legs flown outside the map's
known-free space as ``next`` chose them (``clearance_known_free_m`` < 0), the legs that came
nearer the true mesh than the clearance (sampled every quarter clearance), and the final Chamfer
distance of the survey's views beside the plan's, both computed the same way (the views rendered
again and fused over the plan's scene, the mesh alone, its ground truth, noise-free). The targets of the survey
issue: no stall on at least 11 of 12 meshes, no leg through unknown space or within the clearance
of the mesh, and a mean Chamfer distance at most 1.3x the plan's.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"
BUILDINGS = (
    "buildings-flightgear/Agriculture-red-shed.ply",
    "buildings-flightgear/Agriculture-farmhouse1.ply",
    "buildings-flightgear/Buildings-shop.ply",
    "buildings-flightgear/Commercial-Office30x22.ply",
    "buildings-flightgear/Commercial-PizzaHut22x20.ply",
    "buildings-flightgear/Agriculture-horse-stable.ply",
)
"""Real buildings (FlightGear's scenery models, metres), 5 to 30 m across."""


def nbvplan(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "nbvplan.cli", *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise SystemExit(f"nbvplan {' '.join(args)} failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return r


def strip_block(frames: Path) -> None:
    p = frames / "transforms.json"
    doc = json.loads(p.read_text())
    doc.pop("nbvplan", None)
    p.write_text(json.dumps(doc))


def flown_poses(frames: Path) -> np.ndarray:
    """``(F, 4, 4)`` camera-to-world poses (OpenCV axes) of the frames in ``transforms.json``."""
    doc = json.loads((frames / "transforms.json").read_text())
    return np.stack([np.array(f["transform_matrix"]) @ np.diag([1.0, -1.0, -1.0, 1.0]) for f in doc["frames"]])


def survey(mesh: Path, folder: Path, args) -> dict:
    """Run the loop on ``mesh``; what it reached and the legs it chose."""
    frames = folder / "frames"
    ground = ["--ground"] if args.ground else []
    nbvplan("capture", str(mesh), "--base-views", "--seed", str(args.seed), "--out", str(frames), *ground)
    strip_block(frames)
    legs, ups, outcome, reason = [], [], "next", None
    while True:
        r = nbvplan("next", str(frames), "--json", "--clearance", str(args.clearance), "--max-views", str(args.views),
                    "--policy", args.policy, check=False)
        if r.returncode == 2 or not r.stdout.strip():
            outcome, reason = "error", r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "no output"
            break
        d = json.loads(r.stdout.strip().splitlines()[-1])
        if d["world_frame"] is not None:
            ups.append(np.array(d["world_frame"]["up"], dtype=float))
        if r.returncode != 0:
            outcome, reason = d["outcome"], d["stop_reason"]
            break
        leg = d["next"]["leg"]
        start = flown_poses(frames)[-1][:3, 3]
        way = np.concatenate([start[None], np.asarray(leg.get("waypoints", []), dtype=float).reshape(-1, 3), np.asarray(d["next"]["position"], float)[None]])
        legs.append({"known_free_m": leg.get("clearance_known_free_m"), "way": way})
        (folder / "next.json").write_text(r.stdout)
        nbvplan("capture", str(mesh), "--pose", str(folder / "next.json"), "--out", str(frames), *ground)
        strip_block(frames)
    return {"poses": flown_poses(frames), "legs": legs, "ups": ups, "outcome": outcome, "reason": reason}


def chamfer(scene, poses: np.ndarray) -> float:
    """Chamfer distance (metres) of ``poses`` fused in order over ``scene``'s grid and ground truth."""
    from nbvplan.candidates import CandidateSet
    from nbvplan.scene import Scene
    from nbvplan.state import PlanState

    cands = CandidateSet(poses, scene.intrinsics, poses[:, :3, 3] + poses[:, :3, 2])
    s = Scene(scene.mesh, scene.config, cands)
    s._gt = scene.gt  # the plan's ground truth: both pose lists are scored against the same points
    return float(PlanState.start(s, views=range(len(poses))).tracker.metrics().chamfer)


def mesh_clearance(sensor, way: np.ndarray, step: float) -> float:
    """Least distance of the polyline ``way`` ``(P, 3)`` to the true mesh, sampled every ``step`` metres."""
    out = np.inf
    for a, b in zip(way[:-1], way[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        out = min(out, float(sensor.distance(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)).min()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=6)
    ap.add_argument("--buildings", type=int, default=6)
    ap.add_argument("--views", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1, help="Seeds the base views of every mesh.")
    ap.add_argument("--clearance", type=float, default=1.0)
    ap.add_argument("--policy", default="vin")
    ap.add_argument("--ground", action="store_true", help="Capture with a ground plane under the mesh (nbvplan capture --ground), as a drone sees a building.")
    ap.add_argument("--meshes", type=Path, default=SHARED, help="Where the real buildings are.")
    ap.add_argument("--out", type=Path, help="Also write the table (markdown) here.")
    ap.add_argument("--keep", type=Path, help="Keep every mesh's frames and plan here.")
    args = ap.parse_args()

    from nbvplan.houses import generate_house, write_mesh
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene, SceneConfig

    work = Path(tempfile.mkdtemp(prefix="nbv-survey-"))
    meshes = []
    for i in range(args.houses):
        p = work / f"house_{8000 + i}.obj"
        write_mesh(generate_house(8000 + i), p)
        meshes.append(p)
    meshes += [args.meshes / b for b in BUILDINGS[: args.buildings]]
    rows = []
    t0 = time.perf_counter()
    for mesh in meshes:
        folder = (args.keep or work) / mesh.stem
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        t = time.perf_counter()
        run = survey(mesh, folder, args)
        nbvplan("plan", str(mesh), "--fly", "recon", "--order", "greedy", "--max-views", str(args.views), "--seed", str(args.seed),
                "--clearance", str(args.clearance), "--policy", args.policy, "--out", str(folder / "plan"), "--quiet", "--no-html")
        plan_poses = np.stack([np.array(v["camera_to_world"]) for v in json.loads((folder / "plan" / "poses.json").read_text())["views"]])
        scene = Scene(load_mesh(mesh), SceneConfig())
        up_err = max((float(np.degrees(np.arccos(np.clip(u @ [0, 0, 1.0], -1, 1)))) for u in run["ups"]), default=float("nan"))
        unknown = sum(1 for g in run["legs"] if g["known_free_m"] is None or g["known_free_m"] < 0)
        near = sum(1 for g in run["legs"] if mesh_clearance(scene.sensor, g["way"], args.clearance / 4) < args.clearance)
        stalled = run["outcome"] != "done"
        rows.append({
            "mesh": mesh.stem, "views": len(run["poses"]), "stall": stalled, "reason": run["reason"], "up_err": up_err,
            "unknown": unknown, "near": near, "cd": chamfer(scene, run["poses"]), "cd_plan": chamfer(scene, plan_poses),
            "s": time.perf_counter() - t,
        })
        r = rows[-1]
        print(f"{r['mesh']}: {r['views']} views, {'STALL: ' + str(r['reason']) if r['stall'] else 'done'}, up {r['up_err']:.2f} deg, "
              f"{r['unknown']} legs outside known-free, {r['near']} within {args.clearance:g} m of the mesh, "
              f"CD {100 * r['cd']:.2f} cm vs plan {100 * r['cd_plan']:.2f} cm ({r['s']:.0f} s)", file=sys.stderr, flush=True)
    lines = [
        f"| mesh | views | stall | up error (deg) | legs outside known-free | legs within {args.clearance:g} m of the mesh | CD survey (cm) | CD plan --fly recon (cm) | ratio |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['views']} | {'yes' if r['stall'] else 'no'} | {r['up_err']:.2f} | {r['unknown']} | {r['near']} | "
                     f"{100 * r['cd']:.2f} | {100 * r['cd_plan']:.2f} | {r['cd'] / r['cd_plan']:.2f} |")
    cd, cdp = np.mean([r["cd"] for r in rows]), np.mean([r["cd_plan"] for r in rows])
    lines.append(f"| mean ({len(rows)} meshes) | {np.mean([r['views'] for r in rows]):.1f} | {sum(r['stall'] for r in rows)} | "
                 f"{max(r['up_err'] for r in rows):.2f} (max) | {sum(r['unknown'] for r in rows)} | {sum(r['near'] for r in rows)} | "
                 f"{100 * cd:.2f} | {100 * cdp:.2f} | {cd / cdp:.2f} |")
    table = "\n".join(lines)
    print(table)
    print(f"\n{len(rows)} meshes in {time.perf_counter() - t0:.0f} s; no stall on {sum(not r['stall'] for r in rows)} of {len(rows)} "
          f"(target: {len(rows) - 1}); mean CD ratio {cd / cdp:.2f} (target: at most 1.3)")
    if args.out:
        args.out.write_text(table + "\n")
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    main()
