"""nbvplan's occupancy map against OctoMap itself: the same frames, the same voxels, voxel by voxel, and the time.

Usage: python benchmarks/bench_octomap.py [--frames 8] [--width 320] [--room 1]

Needs OctoMap's command-line tools (Debian: ``apt-get install octomap-tools``; ``graph2tree``
and ``log2graph``); nothing of OctoMap is a dependency of nbvplan.

A generated room (``generate_room(SEED, "room")``, closed, so every pixel returns a depth) is
captured by ``--frames`` simulated frames from its middle, looking around. The same depth images
go into

- OctoMap: every pixel's point, with the camera as the sensor origin, written as a scan graph
  (``log2graph``) and inserted by ``graph2tree -g`` (ray casting each point, hit 0.7 / miss 0.4,
  clamping 0.12 / 0.97: log-odds +0.85 / -0.41 in [-2, 3.5]) at the map's voxel size; the
  ``.bt`` it writes is read back here (its maximum-likelihood leaves: free or occupied);
- nbvplan's :class:`~nbvplan.occupancy.OccupancyMap` on the same voxel grid (aligned to OctoMap's
  keys), with OctoMap's rule (simulated plans; no camera ball, so both see only the rays) and with
  the strict rule of recorded frames.

It prints, per map, how many voxels are free, occupied and unknown, the agreement with OctoMap
voxel by voxel, and how each stands against the true room: free voxels the surface passes through
(a voxel whose centre is nearer the mesh than half a voxel; unsafe), and of the voxels truly
clear of the mesh by a voxel and seen by OctoMap as free, the share each map also calls free. And
the wall time of OctoMap's insertion (``graph2tree``, reading its input included) against
nbvplan's update of all frames, in the same run.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TREE_DEPTH = 16
TREE_CENTER = 1 << (TREE_DEPTH - 1)
UNKNOWN, FREE, OCCUPIED = 0, 1, 2


def read_bt(path: Path, origin_key: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """The states ``(X, Y, Z) uint8`` of an OctoMap ``.bt`` file on the dense grid whose voxel
    ``(0, 0, 0)`` has OctoMap key ``origin_key``: UNKNOWN, FREE or OCCUPIED (the file's leaves)."""
    data = path.read_bytes()
    pos = 0
    while True:  # text header, up to the "data" line
        end = data.index(b"\n", pos)
        line = data[pos:end].strip()
        pos = end + 1
        if line == b"data":
            break
    out = np.zeros(shape, dtype=np.uint8)
    hi = origin_key + np.asarray(shape)

    def paint(key: np.ndarray, size: int, state: int) -> None:
        lo_k, hi_k = np.maximum(key, origin_key), np.minimum(key + size, hi)
        if np.all(hi_k > lo_k):
            a, b = lo_k - origin_key, hi_k - origin_key
            out[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = state

    sys.setrecursionlimit(10000)

    def node(key: np.ndarray, size: int) -> None:
        nonlocal pos
        bits = data[pos] | (data[pos + 1] << 8)
        pos += 2
        half = size // 2
        inner = []
        for i in range(8):
            a, b = (bits >> (2 * i)) & 1, (bits >> (2 * i + 1)) & 1
            child = key + half * np.array([i & 1, (i >> 1) & 1, (i >> 2) & 1])
            if a and not b:
                paint(child, half, FREE)
            elif b and not a:
                paint(child, half, OCCUPIED)
            elif a and b:
                inner.append(child)
        for child in inner:
            node(child, half)

    node(np.zeros(3, dtype=np.int64), 1 << TREE_DEPTH)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--room", type=int, default=1, help="seed of the generated room")
    a = ap.parse_args()
    for tool in ("graph2tree", "log2graph"):
        if shutil.which(tool) is None:
            sys.exit(f"error: OctoMap's '{tool}' is not installed; install octomap-tools (Debian: apt-get install octomap-tools)")

    from nbvplan.camera import Intrinsics, backproject, look_at
    from nbvplan.capture.simulated import SimulatedSensor
    from nbvplan.occupancy import OccupancyMap, map_voxel_size
    from nbvplan.rooms import generate_room

    mesh = generate_room(a.room, "room")
    sensor = SimulatedSensor(mesh)
    k = Intrinsics.from_fov(a.width, a.width * 3 // 4, 70.0)
    lo_m, hi_m = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    centre = 0.5 * (lo_m + hi_m)
    frames = []
    for i in range(a.frames):
        yaw = 2 * np.pi * i / a.frames
        pos = np.array([centre[0] + 0.4 * np.cos(yaw), centre[1] + 0.4 * np.sin(yaw), 1.5])
        frames.append(sensor.render(look_at(pos, pos + [np.cos(yaw), np.sin(yaw), -0.15 * (i % 2)]), k))
    voxel = map_voxel_size(lo_m, hi_m, float(np.linalg.norm(hi_m - lo_m)) / 150.0)
    key_lo = np.floor(lo_m / voxel).astype(np.int64) - 2
    key_hi = np.ceil(hi_m / voxel).astype(np.int64) + 2
    lo, hi = key_lo * voxel, key_hi * voxel
    shape = tuple(int(v) for v in key_hi - key_lo)
    print(f"# room {a.room}: {a.frames} frames of {k.width} x {k.height}, voxel {voxel:.4f} m, grid {shape}")

    tmp = Path(tempfile.mkdtemp())
    lines = []
    points = 0
    for f in frames:
        pts = backproject(f.depth, f.pose, f.intrinsics)[0]
        points += len(pts)
        lines.append("NODE " + " ".join(f"{v:.6f}" for v in f.pose[:3, 3]) + " 0 0 0")
        lines.extend(f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in pts)
    (tmp / "scans.log").write_text("\n".join(lines) + "\n")
    subprocess.run(["log2graph", str(tmp / "scans.log"), str(tmp / "scans.graph")], check=True, capture_output=True)
    t = time.perf_counter()
    subprocess.run(["graph2tree", "-i", str(tmp / "scans.graph"), "-o", str(tmp / "tree.bt"), "-res", f"{voxel!r}", "-g"], check=True, capture_output=True)
    octo_s = time.perf_counter() - t
    octo = read_bt(tmp / "tree.bt", key_lo + TREE_CENTER, shape)

    maps = {}
    times = {}
    for name, strict in (("nbvplan, OctoMap's rule", False), ("nbvplan, strict rule", True)):
        t = time.perf_counter()
        if strict:  # as next builds it from recorded frames (no camera ball here)
            occ = OccupancyMap.from_frames(frames, lo, hi, voxel)
        else:  # as a simulated plan updates it (no camera ball here)
            occ = OccupancyMap(lo, hi, voxel)
            for f in frames:
                occ.integrate(f.depth, f.pose, f.intrinsics)
        times[name] = time.perf_counter() - t
        assert occ.shape == shape, (occ.shape, shape)
        maps[name] = occ.states().astype(np.uint8)

    centres = OccupancyMap(lo, hi, voxel).centres().astype(np.float64)
    dist = sensor.distance(centres).reshape(shape)
    through = dist < 0.5 * voxel  # the surface passes through (about) the voxel
    clear = dist > voxel
    print(f"{points} points in all; OctoMap leaves read back from {tmp / 'tree.bt'}")
    print()
    print("| map | free | occupied | unknown | same state as OctoMap | free voxels the surface passes through | of OctoMap's free voxels clear of the mesh, also free | update time (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    ref_free = (octo == FREE) & clear
    for name, s in [("OctoMap (graph2tree)", octo), *maps.items()]:
        same = float((s == octo).mean())
        n_through = int(((s == FREE) & through).sum())
        also = float(((s == FREE) & ref_free).sum() / max(ref_free.sum(), 1))
        secs = octo_s if name.startswith("OctoMap") else times[name]
        print(f"| {name} | {int((s == FREE).sum())} | {int((s == OCCUPIED).sum())} | {int((s == UNKNOWN).sum())} | {same:.1%} | {n_through} | {also:.1%} | {secs:.2f} |")
    print()
    for name, secs in times.items():
        print(f"{name}: {secs:.2f} s for {a.frames} frames against OctoMap's {octo_s:.2f} s ({secs / octo_s:.2f}x)")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
