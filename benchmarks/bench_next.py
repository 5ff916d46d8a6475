"""`nbvplan next` in a survey loop: a call after one new frame, with and without the frame cache.

Usage: python benchmarks/bench_next.py [--frames 20] [--policy vin] [--up auto] [--repeat 5] [--keep DIR]

Builds a TUM RGB-D folder (``rgb.txt``, ``depth.txt``, ``groundtruth.txt``, 16-bit PNG depth at
5000 per metre, 640 x 480, the freiburg1 intrinsics) of ``--frames`` simulated frames of a
generated room (seed 1), taken walking a small circle in its middle with the camera 1.4 m above
the floor, turning and tilting, in a world frame that is not Z-up (as a SLAM system's first camera
gives). Then, each through the
installed CLI as a pipeline would call it, start-up included:

1. ``next --json`` on the first ``frames - 1`` frames, which fills the cache (beside the frames);
2. the last frame is added (its lines appended to ``depth.txt`` and ``groundtruth.txt``);
3. ``next --json`` again: the timed call with the cache (``--repeat`` times, each from the cache
   the first call left);
4. ``next --json --no-cache``: the same call without it, timed (``--repeat`` times).

It prints the median and the least wall-clock time of each and the ratio of the medians, and
checks that every answer is equal to the first uncached one byte for byte, and what the cached
call reused. The calls run from bytecode, as an installed
package does (``PYTHONDONTWRITEBYTECODE`` is dropped for them; the first call writes it). The
target on the 2-core machine: the cached call at most 3 s. The cache holds the frames' estimated
normals (:mod:`nbvplan.capture.normal_cache`) and the fused state of the frames of the last call
(:mod:`nbvplan.fusion_cache`).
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
FR1 = (517.3, 516.5, 318.6, 255.3)


def build(folder: Path, frames: int) -> list[tuple[str, str]]:
    """Write the TUM folder; returns the (depth.txt line, groundtruth.txt line) of the last frame, held back."""
    from PIL import Image
    from scipy.spatial.transform import Rotation

    from nbvplan.camera import Intrinsics, look_at
    from nbvplan.capture.simulated import SimulatedSensor
    from nbvplan.rooms import generate_room

    mesh = generate_room(1, kind="room")
    sensor = SimulatedSensor(mesh)
    k = Intrinsics(*FR1, 640, 480)
    # The frame the poses are written in: gravity along neither axis, as a SLAM system's first camera gives.
    world = Rotation.from_euler("xyz", [-97.0, 12.0, 30.0], degrees=True).as_matrix()
    (folder / "depth").mkdir(parents=True)
    (folder / "rgb").mkdir()
    depth_lines, pose_lines, rgb_lines = [], [], []
    for i in range(frames):
        a = 2.0 * np.pi * i / frames * 0.8  # most of a turn, walking a small circle in the middle of the room
        pos = np.array([0.5 * np.cos(a), 0.5 * np.sin(a), 1.4])
        look = np.array([np.cos(a + 0.6), np.sin(a + 0.6), -0.3 + 0.1 * (i % 3)])
        pose = look_at(pos, pos + look)
        frame = sensor.render(pose, k)
        d = np.nan_to_num(frame.depth, nan=0.0, posinf=0.0)
        stamp = f"{1000.0 + i / 30.0:.6f}"
        Image.fromarray(np.clip(np.round(d * 5000.0), 0, 65535).astype(np.uint16)).save(folder / "depth" / f"{stamp}.png")
        Image.fromarray(np.full((480, 640, 3), 128, dtype=np.uint8)).save(folder / "rgb" / f"{stamp}.png")
        t = world @ pose[:3, 3]
        qx, qy, qz, qw = Rotation.from_matrix(world @ pose[:3, :3]).as_quat()
        depth_lines.append(f"{stamp} depth/{stamp}.png")
        rgb_lines.append(f"{stamp} rgb/{stamp}.png")
        pose_lines.append(f"{stamp} {t[0]:.6f} {t[1]:.6f} {t[2]:.6f} {qx:.8f} {qy:.8f} {qz:.8f} {qw:.8f}")
    head = "# timestamp filename\n"
    (folder / "rgb.txt").write_text(head + "\n".join(rgb_lines) + "\n")
    (folder / "depth.txt").write_text(head + "\n".join(depth_lines[:-1]) + "\n")
    (folder / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(pose_lines[:-1]) + "\n")
    return [(depth_lines[-1], pose_lines[-1])]


def call(folder: Path, args: list[str]) -> tuple[float, bytes, str]:
    cmd = [sys.executable, "-m", "nbvplan.cli", "next", str(folder), "--json", *args]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}  # as an installed package runs: from bytecode
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, env=env)
    wall = time.perf_counter() - t
    if res.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr.decode()}")
    said = [ln for ln in res.stderr.decode().splitlines() + res.stdout.decode().splitlines() if ln.startswith("cache:")]
    return wall, res.stdout, said[0] if said else "cache: nothing reused"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--policy", default="vin")
    ap.add_argument("--up", default="auto")
    ap.add_argument("--repeat", type=int, default=5, help="timed calls of each kind (the median is reported)")
    ap.add_argument("--keep", type=Path, help="build the folder here and keep it")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    folder = a.keep or tmp / "tum"
    if folder.exists():
        shutil.rmtree(folder)
    t = time.perf_counter()
    held = build(folder, a.frames)
    print(f"folder: {a.frames} frames of 640 x 480 (TUM RGB-D layout), built in {time.perf_counter() - t:.1f} s")
    opts = ["--intrinsics", "freiburg1", "--policy", a.policy, "--up", a.up]
    first, _, _ = call(folder, opts)
    for (depth_line, pose_line) in held:
        with open(folder / "depth.txt", "a") as f:
            f.write(depth_line + "\n")
        with open(folder / "groundtruth.txt", "a") as f:
            f.write(pose_line + "\n")
    kept = tmp / "kept-cache"
    shutil.copytree(folder / ".nbvplan-cache", kept)
    cached, plain, answers, reused = [], [], [], ""
    for _ in range(max(1, a.repeat)):
        shutil.rmtree(folder / ".nbvplan-cache")
        shutil.copytree(kept, folder / ".nbvplan-cache")  # the cache as the first call left it
        wall, out_cached, reused = call(folder, opts)
        cached.append(wall)
        answers.append(out_cached)
    for _ in range(max(1, a.repeat)):
        wall, out_plain, _ = call(folder, [*opts, "--no-cache"])
        plain.append(wall)
        answers.append(out_plain)
    same = all(x == answers[-1] for x in answers)
    med_c, med_u = float(np.median(cached)), float(np.median(plain))
    print(f"first call ({a.frames - 1} frames, fills the cache): {first:.2f} s")
    print(f"after one new frame, with the cache:    median {med_c:.2f} s, least {min(cached):.2f} s ({len(cached)} calls)")
    print(f"the same call with --no-cache:          median {med_u:.2f} s, least {min(plain):.2f} s ({len(plain)} calls)")
    print(f"ratio cached / uncached (medians):      {med_c / med_u:.2f}x  (target: cached <= 3 s)")
    print(f"answers equal byte for byte: {same}; the cached call's {reused}")
    doc = json.loads(out_cached)
    nxt = doc.get("next") or {}
    print(f"scene {doc['scene']['kind']}, next view: candidate {nxt.get('candidate')}, up ({', '.join(f'{x:.3f}' for x in doc['world_frame']['up'])})")
    shutil.rmtree(tmp, ignore_errors=True)
    if not same:
        sys.exit(1)


if __name__ == "__main__":
    main()
