"""TUM RGB-D sequences as published: ``rgb.txt``, ``depth.txt``, ``groundtruth.txt`` and their images.

Each list file has lines ``timestamp path`` (``groundtruth.txt``: ``timestamp tx ty tz qx qy qz
qw``, camera-to-world, OpenCV camera axes); ``#`` starts a comment. Every depth image is paired
with the pose and the colour image nearest in time within ``max_dt`` (0.02 s, as TUM's own
``associate.py``); depth images with no pose that near are left out, and the count is reported.
Depth is 16-bit PNG at 5000 units per metre. Intrinsics: ``--intrinsics`` (e.g. ``freiburg1``), else
the calibration named by the sequence folder (``rgbd_dataset_freiburg1_xyz``), else asked for.
``--poses`` replaces ``groundtruth.txt`` (e.g. a SLAM trajectory in TUM format).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .depth_frames import depth_frames
from .frame import FrameSet, ReadOptions
from .intrinsics import resolve
from .normal_cache import NormalCache
from .poses import associate, check_distinct, read_pose_file

TUM_DEPTH_SCALE = 5000.0
"""Depth units per metre of TUM RGB-D's depth PNGs."""


def find_tum(path: Path) -> Path | None:
    """``path`` if it is a folder with a ``depth.txt``."""
    return path if path.is_dir() and (path / "depth.txt").is_file() else None


def _list(path: Path) -> tuple[np.ndarray, list[str]]:
    stamps, names = [], []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            stamps.append(float(parts[0]))
            names.append(parts[1])
        except (ValueError, IndexError):
            raise InputError(f"'{path}' line {n}: '{line[:60]}' is not 'timestamp filename'") from None
    if not names:
        raise InputError(f"'{path}' lists no images")
    return np.array(stamps), names


def read_tum(folder: Path, opts: ReadOptions) -> FrameSet:
    """Frames of a TUM RGB-D sequence folder (module docstring)."""
    d_t, d_names = _list(folder / "depth.txt")
    pose_path = resolve(opts.poses, folder, "pose file", "--poses") if opts.poses is not None else folder / "groundtruth.txt"
    if not pose_path.is_file():
        raise InputError(f"'{folder}' has no groundtruth.txt; give the camera poses with --poses (TUM format: t tx ty tz qx qy qz qw)")
    pf = read_pose_file(pose_path, opts.poses_invert, opts.camera_axes, layout="tum")
    if pf.timestamps is None:
        raise InputError(f"'{pose_path}' has no timestamps; a TUM trajectory is 't tx ty tz qx qy qz qw' per line")
    idx = associate(d_t, pf.timestamps, opts.max_dt)
    keep = np.flatnonzero(idx >= 0)
    if not len(keep):
        raise InputError(f"'{folder}': no depth image lies within {opts.max_dt:g} s of a pose in '{pose_path.name}'; check that the poses belong to this sequence")
    notes = []
    if len(keep) < len(d_t):
        notes.append(f"{len(d_t) - len(keep)} of {len(d_t)} depth images have no pose within {opts.max_dt:g} s in '{pose_path.name}' and are left out")
    colors: list[Path | None] = [None] * len(keep)
    if (folder / "rgb.txt").is_file():
        c_t, c_names = _list(folder / "rgb.txt")
        ci = associate(d_t[keep], c_t, opts.max_dt)
        colors = [folder / c_names[i] if i >= 0 else None for i in ci]
    spec = opts.intrinsics
    if spec is None:
        m = re.search(r"freiburg([123])", folder.resolve().name)
        if m is None:
            raise InputError(f"'{folder}': the TUM calibration is not named by the folder; give --intrinsics freiburg1|freiburg2|freiburg3 or fx,fy,cx,cy")
        spec = f"freiburg{m.group(1)}"
    depth_scale = TUM_DEPTH_SCALE if opts.depth_scale is None else opts.depth_scale
    poses = pf.poses[idx[keep]]
    names = [d_names[i] for i in keep]
    check_distinct(poses, names, f"'{folder}'")
    wheres = [f"'{folder / 'depth.txt'}' {n}" for n in names]
    cache = NormalCache(folder if opts.cache else None)
    frames = depth_frames([folder / n for n in names], poses, colors, spec, depth_scale, folder, wheres, cache)
    return FrameSet(frames, folder, [str(folder / n) for n in names], {}, notes=notes, depth_scale=depth_scale, normal_cache=cache)
