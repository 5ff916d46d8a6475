"""Exports of a finished plan for other tools: nerfstudio camera files and a waypoint CSV.

- ``nerfstudio``: ``nerfstudio/transforms.json`` lists the planned views (intrinsics and the
  OpenGL-convention ``transform_matrix``; ``file_path`` names where each capture's image goes),
  and ``nerfstudio/camera_path.json`` is the same views as a camera path for ``ns-render
  camera-path`` (one view per frame at 1 fps; vertical ``fov`` in degrees).
- ``csv``: ``waypoints.csv``, one row per view in capture order: ``step, x, y, z`` (metres, world
  frame, Z up), ``yaw`` (degrees, heading of the optical axis counter-clockwise from +X) and
  ``pitch`` (degrees, elevation of the optical axis; negative looks down).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .camera import opengl_to_opencv
from .capture.transforms import nerfstudio_intrinsics
from .errors import InputError
from .io import write_json_atomic, write_text_atomic

EXPORTS = ("nerfstudio", "csv")
EXPORT_OUTPUTS = {"nerfstudio": "nerfstudio", "csv": "waypoints.csv"}


def parse_exports(text: str | None) -> tuple[str, ...]:
    """``nerfstudio,csv`` to a tuple; unknown names are refused."""
    if not text:
        return ()
    names = tuple(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    bad = [n for n in names if n not in EXPORTS]
    if bad:
        raise InputError(f"unknown export '{bad[0]}'; choose from: {', '.join(EXPORTS)} (comma-separated)")
    return names


def yaw_pitch(pose: np.ndarray) -> tuple[float, float]:
    """Heading and elevation (degrees) of a camera's optical axis (OpenCV +z) in the Z-up world."""
    f = np.asarray(pose, dtype=np.float64)[:3, 2]
    return math.degrees(math.atan2(f[1], f[0])), math.degrees(math.asin(float(np.clip(f[2], -1.0, 1.0))))


def waypoints_csv(poses: np.ndarray) -> str:
    """CSV text of ``poses`` ``(N, 4, 4)`` camera-to-world matrices (see the module docstring)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["step", "x", "y", "z", "yaw", "pitch"])
    for i, p in enumerate(poses, start=1):
        yaw, pitch = yaw_pitch(p)
        w.writerow([i, *(f"{v:.6f}" for v in p[:3, 3]), f"{yaw:.4f}", f"{pitch:.4f}"])
    return buf.getvalue()


def nerfstudio_documents(poses: np.ndarray, intrinsics) -> tuple[dict, dict]:
    """The ``transforms.json`` and ``camera_path.json`` of the planned views."""
    gl = [opengl_to_opencv(p) for p in poses]
    transforms = {
        **nerfstudio_intrinsics(intrinsics),
        "frames": [{"file_path": f"images/frame_{i:05d}.png", "transform_matrix": m.tolist()} for i, m in enumerate(gl, start=1)],
    }
    fov = math.degrees(2.0 * math.atan(0.5 * intrinsics.height / intrinsics.fy))
    path = {
        "camera_type": "perspective",
        "render_height": intrinsics.height,
        "render_width": intrinsics.width,
        "camera_path": [
            {"camera_to_world": m.reshape(-1).tolist(), "fov": fov, "aspect": intrinsics.width / intrinsics.height} for m in gl
        ],
        "fps": 1,
        "seconds": len(gl),
        "smoothness_value": 0.0,
        "is_cycle": False,
        "crop": None,
        "keyframes": [],
    }
    return transforms, path


def write_exports(folder: Path, names: tuple[str, ...], poses: np.ndarray, intrinsics) -> None:
    """Write the exports ``names`` of ``poses`` ``(N, 4, 4)`` into ``folder`` (a temporary output folder)."""
    if "csv" in names:
        write_text_atomic(folder / "waypoints.csv", waypoints_csv(poses))
    if "nerfstudio" in names:
        (folder / "nerfstudio").mkdir(exist_ok=True)
        transforms, path = nerfstudio_documents(poses, intrinsics)
        write_json_atomic(folder / "nerfstudio" / "transforms.json", transforms)
        write_json_atomic(folder / "nerfstudio" / "camera_path.json", path)
