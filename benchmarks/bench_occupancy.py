"""What the occupancy map and the volumetric scorer cost, beside a coverage step, in one run.

Usage: python benchmarks/bench_occupancy.py [--views 10] [--room ../shared/captures/slambook2-ch5-room]

Three scenes: the example house (``examples/house.obj``, the plan defaults: 512 x 512 images,
120 candidates on shells), a generated interior (``generate_room(2000)``, ``--scene interior``:
112 candidates in its free space) and, when the folder is there, the real room capture (640 x 480
PGM depth, 5 frames). For the simulated scenes the views are those of a coverage plan of
``--views`` views; at each step the script times

- ``map``: integrating the new view into the occupancy map (projection carving and hits);
- ``volumetric``: one volumetric-scorer step over all candidates;
- ``coverage``: one coverage step over the same candidates, same state;
- ``clearance``: the known-free checks of one step with a 1 m clearance (every candidate's
  clearance, its straight leg, and the route search's lengths where a straight leg is blocked).

It prints the median of each and the volumetric/coverage ratio. For the real room it prints the
time to build the map from the frames, per frame.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path


def _time(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def simulated(name: str, mesh, config, views: int) -> dict:
    from nbvplan.budget import Budget
    from nbvplan.policy import eligible, plan
    from nbvplan.scene import Scene
    from nbvplan.scoring import make_scorer
    from nbvplan.state import PlanState

    scene = Scene(mesh, config)
    order = [s.candidate for s in plan(scene, make_scorer("coverage"), views, seed=0, track_metrics=False).steps]
    state = PlanState.start(scene, track_metrics=False)
    state.occupancy = occ = scene.new_map(2.0)  # each camera frees a ball of twice the 1 m clearance
    vol, cov = make_scorer("volumetric"), make_scorer("coverage")
    cov.reset(scene, 0)
    rows = {"map": [], "volumetric": [], "coverage": [], "clearance": []}
    for i in order:
        state.add_view(i)  # fuses the view, and integrates it: timed again on its own below
        depth, k = scene.map_depth(i)
        hits = scene.observation(i).centers
        spare = scene.new_map(0.0)
        t = time.perf_counter()
        spare.integrate(depth, scene.candidates.poses[i], k, hits)
        rows["map"].append(time.perf_counter() - t)
        if len(state.order) < 2:
            continue
        for name_, scorer in (("volumetric", vol), ("coverage", cov)):
            t = time.perf_counter()
            scorer.score(state)
            rows[name_].append(time.perf_counter() - t)
        t = time.perf_counter()
        eligible(state, Budget(clearance_m=1.0, fly="known-free"), {"s": 0.0, "m": 0.0}, None, "known-free")
        rows["clearance"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"{name}: {len(scene.candidates)} candidates, map {occ.shape[0]}x{occ.shape[1]}x{occ.shape[2]} voxels of {occ.voxel:.3f} m, "
          f"{len(order)} views")
    print(f"  map update per view   {med['map']:.3f} s")
    print(f"  volumetric step       {med['volumetric']:.3f} s")
    print(f"  coverage step         {med['coverage']:.3f} s   (volumetric / coverage {med['volumetric'] / med['coverage']:.2f}x)")
    print(f"  known-free checks     {med['clearance']:.3f} s")
    return med


def recorded(folder: Path) -> None:
    from nbvplan.capture.formats import read_frames
    from nbvplan.capture.frame import ReadOptions
    from nbvplan.occupancy import OccupancyMap, map_voxel_size
    from nbvplan.world_frame import surface_samples, world_frame

    fs = read_frames(folder, ReadOptions(poses=Path("pose.txt"), intrinsics="518,519,325.5,253.5"))
    fs = world_frame(fs, "auto").level(fs)
    pts, _ = surface_samples(fs)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    voxel = map_voxel_size(lo, hi, float(((hi - lo) ** 2).sum() ** 0.5) / 150.0)
    t, occ = _time(lambda: OccupancyMap.from_frames(fs.frames, lo, hi, voxel))
    k = fs.frames[0].intrinsics
    print(f"{folder.name}: {len(fs)} frames of {k.width}x{k.height}, map {occ.shape} voxels of {voxel:.3f} m: "
          f"{t / len(fs):.3f} s per frame ({occ.counts()})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, default=10)
    ap.add_argument("--room", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/captures/slambook2-ch5-room")
    args = ap.parse_args()
    from nbvplan.mesh import load_mesh
    from nbvplan.rooms import generate_room
    from nbvplan.scene import SceneConfig

    root = Path(__file__).resolve().parents[1]
    simulated("examples/house.obj", load_mesh(root / "examples/house.obj"), SceneConfig(), args.views)
    simulated("generate_room(2000), --scene interior", generate_room(2000), SceneConfig(scene="interior"), args.views)
    if args.room.is_dir():
        recorded(args.room)


if __name__ == "__main__":
    main()
