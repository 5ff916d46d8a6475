"""What planning from a partial scan's point cloud (no depth per view) costs VIN's choices.

Usage: python benchmarks/bench_partial_scan.py [--houses 4] [--views 10] [--policy vin]

For each generated house (seeds 100, 101, ...; the example scene settings at 256 x 256), a greedy
plan starts from the paper's two base views and runs to ``--views`` views, choosing each view with
``next_view`` from the depth frames captured so far ("frames"). At every step the same state is
also given as a partial scan, the fused cloud (points and normals at the reconstruction voxel,
what ``nbvplan next --cloud`` writes) plus the camera poses, and the view chosen from it is
compared ("same view"). A second plan chooses every view from the cloud ("cloud"). Both plans'
reconstructions are scored against the mesh after the last view (Chamfer distance, cm).

Fixed before running: if the cloud's choice matches the frames' in at least 70 % of the steps and
its plan's final Chamfer distance is within 10 % of the frames' plan, a cloud with poses is a fair
substitute for depth frames; otherwise the README says how much is lost.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np


def run(seed: int, views: int, policy: str) -> dict:
    from nbvplan.budget import Budget
    from nbvplan.capture.frame import FrameSet, ScanCloud
    from nbvplan.capture.point_files import cloud_frames
    from nbvplan.houses import generate_house
    from nbvplan.metrics import cloud_metrics
    from nbvplan.policy import base_views
    from nbvplan.scene import Scene, SceneConfig
    from nbvplan.survey import NextConfig, next_view

    scene = Scene(generate_house(seed), SceneConfig(width=256, height=256))
    cfg = NextConfig(  # legs through the reconstruction, as a plan flies: the comparison is of the views chosen
        policy=policy, up="z", candidates=scene.candidates, center=tuple(scene.center), radius=scene.radius,
        voxel=scene.voxel_size, score_voxel=scene.score_voxel_size, budget=Budget(fly="recon"),
    )
    k = scene.candidates.intrinsics

    def frames_of(order):
        return FrameSet([scene.render(i) for i in order], Path(f"house{seed}"))

    def as_cloud(fs, recon):
        poses = np.stack([f.pose for f in fs.frames])
        return FrameSet(cloud_frames(poses, k), fs.source, cloud=ScanCloud(recon.points, recon.normals))

    out = {"seed": seed, "same": 0, "steps": 0}
    for mode in ("frames", "cloud"):
        order = list(base_views(scene, 0))
        t = time.perf_counter()
        while len(order) < views:
            fs = frames_of(order)
            nv = next_view(fs, cfg)
            if mode == "frames":
                nc = next_view(as_cloud(fs, nv.recon), cfg)
                out["same"] += int(nc.choice == nv.choice)
                out["steps"] += 1
                order.append(int(nv.choice))
            else:
                order.append(int(next_view(as_cloud(fs, nv.recon), cfg).choice))
        final = next_view(frames_of(order), replace(cfg, max_views=1))
        out[f"chamfer_{mode}_cm"] = 100.0 * cloud_metrics(final.recon.points, scene.gt, scene.tau).chamfer
        out[f"seconds_{mode}"] = time.perf_counter() - t
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=4)
    ap.add_argument("--views", type=int, default=10)
    ap.add_argument("--policy", default="vin")
    args = ap.parse_args()
    rows = [run(100 + i, args.views, args.policy) for i in range(args.houses)]
    print(f"{'house':>6} {'same view':>10} {'Chamfer frames (cm)':>20} {'Chamfer cloud (cm)':>19} {'ratio':>6}")
    for r in rows:
        print(f"{r['seed']:>6} {r['same']:>4}/{r['steps']:<5} {r['chamfer_frames_cm']:>20.2f} {r['chamfer_cloud_cm']:>19.2f} {r['chamfer_cloud_cm'] / r['chamfer_frames_cm']:>6.3f}")
    same = sum(r["same"] for r in rows) / max(sum(r["steps"] for r in rows), 1)
    cf = float(np.mean([r["chamfer_frames_cm"] for r in rows]))
    cc = float(np.mean([r["chamfer_cloud_cm"] for r in rows]))
    print(f"policy {args.policy}, {args.views} views: same view in {100 * same:.0f} % of steps; "
          f"mean Chamfer after {args.views} views {cf:.2f} cm from frames, {cc:.2f} cm from the cloud ({cc / cf:.3f}x)")


if __name__ == "__main__":
    main()
