"""Point cloud and mesh files of partial scans: their points and normals, and frames that hold only cameras."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import Intrinsics
from ..errors import InputError
from ..open3d_loader import import_open3d
from .frame import Frame, ScanCloud

CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".pts", ".obj", ".stl", ".off")
"""Point cloud and mesh files a partial scan may come as."""
_MESH_ONLY = (".obj", ".stl", ".off")
NORMAL_NEIGHBOURS = 30
"""Neighbours a point's normal is estimated from when the file has none."""


def load_cloud(path: Path, cameras: np.ndarray) -> ScanCloud:
    """The points of a cloud or mesh file, with normals (read, else estimated and turned towards ``cameras`` ``(F, 3)``)."""
    o3d = import_open3d()
    suffix = path.suffix.lower()
    if suffix in _MESH_ONLY:
        mesh = o3d.io.read_triangle_mesh(str(path))
        pcd = o3d.geometry.PointCloud(mesh.vertices)
        if mesh.has_vertex_normals():
            pcd.normals = mesh.vertex_normals
        if mesh.has_vertex_colors():
            pcd.colors = mesh.vertex_colors
    else:
        pcd = o3d.io.read_point_cloud(str(path))
    points = np.asarray(pcd.points, dtype=np.float64)
    if len(points) == 0:
        raise InputError(f"'{path}' holds no points; give a point cloud or mesh file (PLY, PCD, XYZ, OBJ) of the scan")
    if not np.all(np.isfinite(points)):
        raise InputError(f"'{path}' holds non-finite points; remove them (Open3D's remove_non_finite_points)")
    normals = np.asarray(pcd.normals, dtype=np.float64) if pcd.has_normals() else np.zeros_like(points)
    if not np.any(np.linalg.norm(normals, axis=1) > 0.5):
        lo, hi = points.min(axis=0), points.max(axis=0)
        radius = max(float(np.linalg.norm(hi - lo)) / 50.0, 1e-6)
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=NORMAL_NEIGHBOURS))
        normals = np.asarray(pcd.normals, dtype=np.float64)
    from scipy.spatial import cKDTree  # deferred: SciPy's import is slow

    nearest = cameras[cKDTree(cameras).query(points)[1]]
    flip = np.einsum("ij,ij->i", normals, nearest - points) < 0
    normals[flip] *= -1.0
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)
    colors = (np.asarray(pcd.colors) * 255.0).round().astype(np.uint8) if pcd.has_colors() else None
    return ScanCloud(points, normals, colors)


def cloud_frames(poses: np.ndarray, k: Intrinsics) -> list[Frame]:
    """Frames without depth (all-zero read-only arrays) at ``poses`` ``(F, 4, 4)``."""
    depth = np.broadcast_to(np.float32(0.0), (k.height, k.width))
    normals = np.broadcast_to(np.float32(0.0), (k.height, k.width, 3))
    return [Frame(depth, normals, p, k) for p in poses]
