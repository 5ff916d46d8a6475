"""Simulated RGB-D capture: depth and surface normals ray-cast from a mesh with Open3D (Embree)."""

from __future__ import annotations

import numpy as np

from ..camera import Intrinsics, pixel_directions
from ..mesh import Mesh
from ..open3d_loader import import_open3d
from .frame import Frame
from .noise import apply_noise, noise_model


def _rays(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """``(N, 6) float32`` rays for Open3D from ``origins`` and ``directions`` ``(N, 3)`` (any
    float dtype, broadcast views allowed), written column by column with no float64 temporary
    (a column at a time casts 2 to 3 times faster than the (N, 3) blocks; the same values)."""
    origins = np.broadcast_to(origins, np.shape(directions))
    rays = np.empty((len(directions), 6), dtype=np.float32)
    for axis in range(3):
        rays[:, axis] = origins[:, axis]
        rays[:, 3 + axis] = directions[:, axis]
    return rays


class SimulatedSensor:
    """A depth camera that ray-casts a mesh, noise-free or with a sensor's noise model.

    Parameters
    ----------
    mesh : Mesh
        The scene. The Embree BVH is built once here.
    noise : str
        ``none``, ``kinect`` or ``realsense`` (see :mod:`nbvplan.capture.noise`).
    noise_seed : int
        Seeds the noise; each view's noise is fixed by this seed and its pose.
    """

    def __init__(self, mesh: Mesh, noise: str = "none", noise_seed: int = 0) -> None:
        self.noise = noise_model(noise)
        self.noise_seed = noise_seed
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
        out = self.scene.cast_rays(self._o3d.core.Tensor(_rays(origins, directions)))
        return {"t_hit": out["t_hit"].numpy(), "normals": out["primitive_normals"].numpy()}

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: float = 1.0) -> np.ndarray:
        """Whether each ray meets the mesh for ``t`` in ``(0, tfar)``; ``(N,) bool``."""
        rays = self._o3d.core.Tensor(_rays(origins, directions))
        return self.scene.test_occlusions(rays, tnear=0.0, tfar=tfar).numpy().astype(bool)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` unsigned distance from each of ``points`` ``(N, 3)`` to the mesh, metres."""
        pts = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self.scene.compute_distance(pts).numpy().astype(np.float64)

    def render(self, pose: np.ndarray, intrinsics: Intrinsics) -> Frame:
        """Capture one frame from ``pose`` ``(4, 4) float`` (camera-to-world, OpenCV axes), with the sensor's noise.

        The frame's depth is ``(H, W) float32`` metres (0: no hit) and its normals ``(H, W, 3)
        float32`` world-frame unit vectors, with ``H, W`` the ``intrinsics``' height and width."""
        frame = self.render_clean(pose, intrinsics)
        if self.noise is None:
            return frame
        return apply_noise(self.noise, frame, self.noise_seed)

    def render_clean(self, pose: np.ndarray, intrinsics: Intrinsics) -> Frame:
        """Ray-cast one noise-free depth image and the mesh's normal map from ``pose``."""
        pose = np.asarray(pose, dtype=np.float64)
        cam_dirs = self._camera_dirs(intrinsics)  # (H*W, 3), camera z = 1
        world_dirs = cam_dirs @ pose[:3, :3].T
        origins = np.broadcast_to(pose[:3, 3], world_dirs.shape)
        hit = self.cast(origins, world_dirs)
        # Directions have camera z = 1, so the ray parameter is the depth. Both arrays are this
        # call's own (fresh from Open3D), so they are edited in place.
        depth = np.asarray(hit["t_hit"], dtype=np.float32)
        miss = ~np.isfinite(depth)
        depth[miss] = 0.0
        normals = np.asarray(hit["normals"], dtype=np.float32)
        flip = np.einsum("ij,ij->i", normals, world_dirs) > 0
        np.negative(normals, out=normals, where=flip[:, None])
        normals[miss] = 0.0
        h, w = intrinsics.height, intrinsics.width
        return Frame(depth.reshape(h, w), normals.reshape(h, w, 3), pose, intrinsics)
