"""Open3D / Redwood frame folders: ``depth/*.png``, optional ``color/`` (or ``image/``, ``rgb/``),
``trajectory.log`` (camera-to-world poses, OpenCV axes, one 5-line block per frame) and an
intrinsics JSON as Open3D writes it (``width``, ``height``, column-major ``intrinsic_matrix``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..camera import Intrinsics, check_pose
from ..errors import InputError
from .depth_files import read_color, read_depth
from .frame import Frame, FrameSet
from .noise import normals_from_depth


def _read_trajectory_log(path: Path) -> list[np.ndarray]:
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
    if len(lines) % 5:
        raise InputError(f"'{path}' has {len(lines)} non-empty lines, not a multiple of 5; each frame is a header line and 4 matrix rows")
    poses = []
    for b in range(0, len(lines), 5):
        try:
            m = np.array([[float(x) for x in row] for row in lines[b + 1 : b + 5]])
        except ValueError:
            raise InputError(f"'{path}' frame {b // 5}: the matrix rows are not numbers") from None
        if m.shape != (4, 4):
            raise InputError(f"'{path}' frame {b // 5}: the matrix is not 4x4")
        poses.append(check_pose(m, f"'{path}' frame {b // 5} pose"))
    return poses


def _read_open3d_intrinsics(folder: Path) -> Intrinsics:
    for name in ("intrinsic.json", "camera_intrinsic.json", "intrinsics.json"):
        p = folder / name
        if p.is_file():
            break
    else:
        raise InputError(f"'{folder}' has no intrinsic.json (or camera_intrinsic.json); write one with Open3D's write_pinhole_camera_intrinsic")
    try:
        d = json.loads(p.read_text())
        km = np.asarray(d["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T  # Open3D stores column-major
        return Intrinsics(km[0, 0], km[1, 1], km[0, 2], km[1, 2], int(d["width"]), int(d["height"]))
    except (ValueError, KeyError, TypeError):
        raise InputError(f"'{p}' is not an Open3D intrinsics JSON; give width, height and a 9-value intrinsic_matrix") from None


def read_redwood(folder: Path, depth_scale: float | None = None) -> FrameSet:
    """Frames of an Open3D/Redwood folder (see the module docstring)."""
    depth_scale = 1000.0 if depth_scale is None else depth_scale
    k = _read_open3d_intrinsics(folder)
    poses = _read_trajectory_log(folder / "trajectory.log")
    depth_dir = folder / "depth"
    depth_files = sorted(p for p in depth_dir.iterdir() if p.suffix.lower() in (".png", ".npy", ".exr")) if depth_dir.is_dir() else []
    if not depth_files:
        raise InputError(f"'{depth_dir}' holds no depth images; at least 1 frame is needed")
    if len(depth_files) != len(poses):
        raise InputError(f"'{folder}': {len(depth_files)} depth images but {len(poses)} poses in trajectory.log; give one pose per image")
    colors: list[Path] = []
    for name in ("color", "image", "rgb"):
        d = folder / name
        if d.is_dir():
            colors = sorted(p for p in d.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            break
    frames = []
    for i, (dp, pose) in enumerate(zip(depth_files, poses)):
        depth = read_depth(dp, depth_scale, f"'{folder}' frame {i}")
        if depth.shape != (k.height, k.width):
            raise InputError(f"'{dp}' is {depth.shape[1]}x{depth.shape[0]} but the intrinsics say {k.width}x{k.height}; give depth at the image size")
        color = read_color(colors[i], depth.shape) if len(colors) == len(depth_files) else None
        frames.append(Frame(depth, normals_from_depth(depth, pose, k), pose, k, color))
    return FrameSet(frames, folder, [str(p) for p in depth_files], {})
