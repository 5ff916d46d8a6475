"""Picture of ``nbvplan next`` on a recorded capture: the fused cloud, the cameras, the floor and the suggested views.

Usage:
    python scripts/capture_figure.py FRAMES --out PNG [--poses FILE] [--intrinsics SPEC] [--up auto] [--policy vin]
        [--top 5] [--scene auto] [--clearance M]

It runs the same library call as ``nbvplan next FRAMES --up ...`` and draws, in the level frame
nbvplan planned in (Z up, found by ``--up``), a side view and a top view of the fused cloud (in
its recorded colours), the captured cameras (blue, with their viewing directions), the ground
plane (grey line in the side view), the object of interest's bounding sphere (dashed) and the
``--top`` ranked next views (red, the best one largest) with the legs to them. Inside (``--scene``
interior, or auto deciding so) the top view also shades the space the frames show free with the
clearance at the cameras' height (green), in place of the object's sphere.

It then checks the ranked views against the recorded depth itself, not the map: a point passes
with a margin when it and a sphere of that radius about it (26 directions) lie in front of the
measured surface in at least one frame that sees them. It prints, per ranked view, whether its
position passes with ``--clearance`` and the largest margin (in 5 cm steps) its whole leg passes with.
The README's real-capture picture is:

    python scripts/capture_figure.py ../shared/captures/slambook2-ch5-room --poses pose.txt \\
        --intrinsics 518,519,325.5,253.5 --policy volumetric --clearance 0.3 \\
        --out docs/images/slambook2-room-next.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--poses")
    ap.add_argument("--intrinsics")
    ap.add_argument("--up", default="auto")
    ap.add_argument("--policy", default="vin")
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--points", type=int, default=40_000, help="At most this many cloud points are drawn.")
    ap.add_argument("--scene", default=None)
    ap.add_argument("--clearance", type=float, default=None)
    ap.add_argument("--standoff", type=float, default=None)
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    from nbvplan.budget import Budget
    from nbvplan.candidates import FreeSpaceConfig
    from nbvplan.capture.formats import read_frames
    from nbvplan.capture.frame import ReadOptions
    from nbvplan.occupancy import FREE
    from nbvplan.survey import NextConfig, next_view

    fs = read_frames(args.frames, ReadOptions(poses=args.poses, intrinsics=args.intrinsics))
    free = FreeSpaceConfig() if args.standoff is None else FreeSpaceConfig(standoff_m=args.standoff)
    nv = next_view(fs, NextConfig(policy=args.policy, up=args.up, top=args.top, scene=args.scene, budget=Budget(clearance_m=args.clearance), free_space=free))
    wf = nv.frame
    level = wf.level(fs)
    pts, colors = nv.recon.points, nv.recon.colors
    pick = np.linspace(0, len(pts) - 1, min(len(pts), args.points)).astype(np.int64)
    pts = pts[pick]
    colors = np.full((len(pts), 3), 0.5) if colors is None else colors[pick]
    cams = np.stack([f.pose for f in level.frames])
    cands = nv.scene.candidates
    ground_z = None if wf.ground is None else wf.to_level(wf.ground.normal * wf.ground.offset)[2]

    fig = Figure(figsize=(12, 5.2), dpi=110)
    for n, (ax_i, ax_j, title) in enumerate(((0, 2, "side view (level frame: x, z up)"), (0, 1, "top view (level frame: x, y)"))):
        ax = fig.add_subplot(1, 2, n + 1)
        ax.scatter(pts[:, ax_i], pts[:, ax_j], s=0.3, c=colors, linewidths=0, rasterized=True)
        ax.scatter(cams[:, ax_i, 3], cams[:, ax_j, 3], s=30, c="tab:blue", label="captured cameras", zorder=3)
        span = 0.15 * nv.scene.radius
        for c in cams:
            ax.plot([c[ax_i, 3], c[ax_i, 3] + span * c[ax_i, 2]], [c[ax_j, 3], c[ax_j, 3] + span * c[ax_j, 2]], c="tab:blue", lw=1)
        if nv.scene_kind == "interior" and ax_j == 1 and nv.occupancy is not None:
            occ = nv.occupancy
            zi = int(np.clip(np.floor((np.median(cams[:, 2, 3]) - occ.origin[2]) / occ.voxel), 0, occ.shape[2] - 1))
            xy = np.stack(np.meshgrid(*(occ.origin[a] + (np.arange(occ.shape[a]) + 0.5) * occ.voxel for a in (0, 1)), indexing="ij"), -1)
            centres = np.concatenate([xy.reshape(-1, 2), np.full((xy.shape[0] * xy.shape[1], 1), occ.origin[2] + (zi + 0.5) * occ.voxel)], 1)
            safe = (occ.states()[:, :, zi] == FREE).reshape(-1) & (occ.clearance(centres) >= (args.clearance or 0.0))
            ax.scatter(centres[safe, 0], centres[safe, 1], s=2, c="tab:green", alpha=0.25, marker="s", linewidths=0, label="known free (clearance)")
        for r, i in enumerate(nv.ranking):
            p, d = cands.poses[i, :3, 3], cands.poses[i, :3, 2]
            way = nv.routes.get(i)
            way = np.stack([cams[-1, :3, 3], p]) if way is None else way
            ax.plot(way[:, ax_i], way[:, ax_j], c="tab:red", lw=0.6, ls=":")
            ax.scatter([p[ax_i]], [p[ax_j]], s=80 if r == 0 else 25, c="tab:red", marker="*" if r == 0 else "o", zorder=4,
                       label="next view" if r == 0 else (f"ranked 2-{len(nv.ranking)}" if r == 1 else None))
            ax.plot([p[ax_i], p[ax_i] + span * d[ax_i]], [p[ax_j], p[ax_j] + span * d[ax_j]], c="tab:red", lw=1)
        if nv.scene_kind == "object":
            centre = nv.scene.center
            t = np.linspace(0, 2 * np.pi, 100)
            ax.plot(centre[ax_i] + nv.scene.radius * np.cos(t), centre[ax_j] + nv.scene.radius * np.sin(t), "k--", lw=0.8, label="object of interest")
        if ground_z is not None and ax_j == 2:
            ax.axhline(ground_z, c="0.4", lw=1, label="floor found")
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)" if ax_j == 2 else "y (m)")
    fig.axes[0].legend(loc="lower left", fontsize=7)
    fig.axes[1].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"nbvplan next {args.frames.name} --policy {args.policy}: {len(fs)} frames, {len(nv.recon)} points; up from {wf.method}; "
                 f"scene {nv.scene_kind}, flying {nv.fly}", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    margin = args.clearance or 0.0
    start = cams[-1, :3, 3]
    if nv.ranking:
        print(f"the camera the legs start from: free in the recorded depth with {margin:g} m margin: {seen_free(level, start[None], margin)}")
    for r, i in enumerate(nv.ranking, start=1):
        leg = _leg_points(nv, i, start)
        steps = [m for m in np.arange(margin, -1e-9, -0.05) if seen_free(level, leg, m)]
        print(f"view {r} (candidate {i}): free with {margin:g} m margin: {seen_free(level, nv.scene.candidates.positions[i][None], margin)}; "
              f"its leg ({'routed' if nv.routes.get(i) is not None else 'straight'}) is free with a margin of {steps[0] if steps else 0:.2f} m")


def _leg_points(nv, i, start) -> np.ndarray:
    """Points every 5 cm along the leg to ranked candidate ``i`` (level frame)."""
    way = nv.routes.get(i)
    way = np.stack([start, nv.scene.candidates.positions[i]]) if way is None else way
    out = [a + np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / 0.05) + 1))[:, None] * (b - a) for a, b in zip(way[:-1], way[1:])]
    return np.concatenate(out)


def _nearest_measured(depth: np.ndarray) -> np.ndarray:
    """``(H, W)``: each pixel's depth, or where it has none the least depth measured next to it (0: none)."""
    from scipy.ndimage import minimum_filter

    measured = np.where(depth > 0, depth, np.inf)
    near = minimum_filter(measured, size=3, mode="nearest")
    out = np.where(depth > 0, depth, near)
    return np.where(np.isfinite(out), out, 0.0)


def seen_free(fs, points: np.ndarray, margin: float) -> bool:
    """Every point ``(N, 3)`` and a sphere of ``margin`` about it (26 directions) lies in front of the
    measured surface in at least one frame that sees it (level frame): the depth at its pixel, or,
    at a pixel without a return, the least depth measured next to it."""
    from nbvplan.camera import project

    dirs = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], dtype=np.float64)
    norm = np.linalg.norm(dirs, axis=1)
    dirs[norm > 0] /= norm[norm > 0, None]
    samples = (points[:, None, :] + margin * dirs[None]).reshape(-1, 3)
    free = np.zeros(len(samples), dtype=bool)
    for f in fs.frames:
        uv, z = project(samples, f.pose, f.intrinsics)
        k = f.intrinsics
        ahead = z > 0
        ui = np.where(ahead, np.rint(np.nan_to_num(uv[:, 0])), -1).astype(np.int64)
        vi = np.where(ahead, np.rint(np.nan_to_num(uv[:, 1])), -1).astype(np.int64)
        inside = ahead & (ui >= 0) & (vi >= 0) & (ui < k.width) & (vi < k.height)
        d = np.zeros(len(samples))
        d[inside] = near[vi[inside], ui[inside]] if (near := _nearest_measured(f.depth)) is not None else 0.0
        free |= inside & (d > 0) & (z < d)
    return bool(free.all())


if __name__ == "__main__":
    main()
