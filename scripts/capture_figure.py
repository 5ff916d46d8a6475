"""Picture of ``nbvplan next`` on a recorded capture: the fused cloud, the cameras, the floor and the suggested views.

Usage:
    python scripts/capture_figure.py FRAMES --out PNG [--poses FILE] [--intrinsics SPEC] [--up auto] [--policy vin] [--top 5]

It runs the same library call as ``nbvplan next FRAMES --up ...`` and draws, in the level frame
nbvplan planned in (Z up, found by ``--up``), a side view and a top view of the fused cloud (in
its recorded colours), the captured cameras (blue, with their viewing directions), the ground
plane (grey line in the side view), the object of interest's bounding sphere (dashed) and the
``--top`` ranked next views (red, the best one largest). The README's real-capture picture is:

    python scripts/capture_figure.py ../shared/captures/slambook2-ch5-room --poses pose.txt \\
        --intrinsics 518,519,325.5,253.5 --up auto --out docs/images/slambook2-room-next.png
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
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    from nbvplan.capture.formats import read_frames
    from nbvplan.capture.frame import ReadOptions
    from nbvplan.survey import NextConfig, next_view

    fs = read_frames(args.frames, ReadOptions(poses=args.poses, intrinsics=args.intrinsics))
    nv = next_view(fs, NextConfig(policy=args.policy, up=args.up, top=args.top))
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
        for r, i in enumerate(nv.ranking):
            p, d = cands.poses[i, :3, 3], cands.poses[i, :3, 2]
            ax.scatter([p[ax_i]], [p[ax_j]], s=80 if r == 0 else 25, c="tab:red", marker="*" if r == 0 else "o", zorder=4,
                       label="next view" if r == 0 else (f"ranked 2-{len(nv.ranking)}" if r == 1 else None))
            ax.plot([p[ax_i], p[ax_i] + span * d[ax_i]], [p[ax_j], p[ax_j] + span * d[ax_j]], c="tab:red", lw=1)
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
    fig.suptitle(f"nbvplan next {args.frames.name} --up {args.up}: {len(fs)} frames, {len(nv.recon)} points; up from {wf.method}", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
