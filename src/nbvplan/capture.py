"""Simulated RGB-D capture: depth and surface normals ray-cast from a mesh with Open3D (Embree)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._open3d import import_open3d
from .camera import Intrinsics, pixel_directions
from .mesh import Mesh


@dataclass
class Frame:
    """One depth capture."""

    depth: np.ndarray
    """(H, W) float32 depth (camera z) in metres; 0 where the ray hit nothing."""
    normals: np.ndarray
    """(H, W, 3) float32 unit surface normals in the world frame, turned towards the camera;
    0 where the ray hit nothing."""
    pose: np.ndarray
    """(4, 4) float64 camera-to-world matrix (OpenCV axes)."""
    intrinsics: Intrinsics
    """The camera's intrinsics."""


class SimulatedSensor:
    """A noise-free depth camera that ray-casts a mesh.

    Parameters
    ----------
    mesh : Mesh
        The scene. The Embree BVH is built once here.
    """

    def __init__(self, mesh: Mesh) -> None:
        o3d = import_open3d()
        self._o3d = o3d
        self.mesh = mesh
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32))
        )
        self._dirs_cache: dict[Intrinsics, np.ndarray] = {}

    def _camera_dirs(self, intrinsics: Intrinsics) -> np.ndarray:
        dirs = self._dirs_cache.get(intrinsics)
        if dirs is None:
            dirs = pixel_directions(intrinsics).reshape(-1, 3)
            self._dirs_cache[intrinsics] = dirs
        return dirs

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> dict[str, np.ndarray]:
        """Cast rays; returns ``t_hit`` ``(N,) float32`` (inf on a miss) and ``normals`` ``(N, 3)``."""
        rays = np.concatenate([origins, directions], axis=1).astype(np.float32)
        out = self.scene.cast_rays(self._o3d.core.Tensor(rays))
        return {"t_hit": out["t_hit"].numpy(), "normals": out["primitive_normals"].numpy()}

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: float = 1.0) -> np.ndarray:
        """Whether each ray meets the mesh for ``t`` in ``(0, tfar)``; ``(N,) bool``."""
        rays = np.concatenate([origins, directions], axis=1).astype(np.float32)
        return self.scene.test_occlusions(self._o3d.core.Tensor(rays), tnear=0.0, tfar=tfar).numpy().astype(bool)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` unsigned distance from each of ``points`` ``(N, 3)`` to the mesh, metres."""
        pts = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self.scene.compute_distance(pts).numpy().astype(np.float64)

    def render(self, pose: np.ndarray, intrinsics: Intrinsics) -> Frame:
        """Ray-cast one depth image and normal map from ``pose`` (camera-to-world, OpenCV axes)."""
        pose = np.asarray(pose, dtype=np.float64)
        cam_dirs = self._camera_dirs(intrinsics)  # (H*W, 3), camera z = 1
        world_dirs = cam_dirs @ pose[:3, :3].T
        origins = np.broadcast_to(pose[:3, 3], world_dirs.shape)
        hit = self.cast(origins, world_dirs)
        t = hit["t_hit"]
        valid = np.isfinite(t)
        # Directions have camera z = 1, so the ray parameter is the depth.
        depth = np.where(valid, t, 0.0).astype(np.float32)
        normals = hit["normals"]
        flip = np.einsum("ij,ij->i", normals, world_dirs) > 0
        normals = np.where(flip[:, None], -normals, normals)
        normals[~valid] = 0.0
        h, w = intrinsics.height, intrinsics.width
        return Frame(depth.reshape(h, w), normals.reshape(h, w, 3).astype(np.float32), pose, intrinsics)
