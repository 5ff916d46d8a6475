"""Fuse depth captures into a voxel-downsampled point cloud, one view at a time.

The reconstruction is the set of occupied voxels of a fixed grid; each voxel stands for one point
at its centre, so points are evenly spaced (the paper voxel-downsamples its cloud the same way) and
a voxel's position never moves when more views arrive. Each point also keeps what VIN reads: a
surface normal (the normalised sum of the normals that fell in it), a visibility count (how many
fused views saw it) and a depth (the mean camera depth it was seen at).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arrays import unique_inverse
from .camera import Intrinsics, project
from .capture.frame import Frame, ScanCloud
from .open3d_loader import import_open3d

_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1


@dataclass(frozen=True)
class VoxelGrid:
    """A regular grid: voxel ``(i, j, k)`` spans ``origin + [i, i+1) * size`` (and so on) in metres."""

    origin: np.ndarray
    """(3,) float64 corner of voxel (0, 0, 0)."""
    size: float
    """Voxel edge length, metres."""

    def keys(self, points: np.ndarray) -> np.ndarray:
        """``(N,) int64`` voxel key of each of ``points`` ``(N, 3)``; 21 bits per axis."""
        ijk = np.floor((np.asarray(points, dtype=np.float64) - self.origin) / self.size).astype(np.int64) + _OFFSET
        ijk = np.clip(ijk, 0, _MASK)
        return (ijk[:, 0] << (2 * _BITS)) | (ijk[:, 1] << _BITS) | ijk[:, 2]

    def centers(self, keys: np.ndarray) -> np.ndarray:
        """``(N, 3) float64`` world centre of each voxel key."""
        keys = np.asarray(keys, dtype=np.int64)
        ijk = np.stack([(keys >> (2 * _BITS)) & _MASK, (keys >> _BITS) & _MASK, keys & _MASK], axis=1) - _OFFSET
        return self.origin + (ijk + 0.5) * self.size


@dataclass
class Observation:
    """One view reduced to the voxels it saw (sorted by key)."""

    keys: np.ndarray
    """(K,) int64 sorted unique voxel keys."""
    count: np.ndarray
    """(K,) int64 number of pixels that fell in each voxel."""
    normal_sum: np.ndarray
    """(K, 3) float64 sum of the world normals of those pixels."""
    depth_sum: np.ndarray
    """(K,) float64 sum of their depths, metres."""
    centers: np.ndarray
    """(K, 3) float64 voxel centres, metres."""
    color_sum: np.ndarray | None = None
    """(K, 3) float64 sum of the RGB colours (0..255) of the pixels, when the frame had colour."""

    def __len__(self) -> int:
        return len(self.keys)


def _reduce(keys: np.ndarray, normals: np.ndarray, depths: np.ndarray):
    uniq, inv, count = unique_inverse(keys)
    n = len(uniq)
    normal_sum = np.stack([np.bincount(inv, weights=normals[:, a], minlength=n) for a in range(3)], axis=1)
    depth_sum = np.bincount(inv, weights=depths, minlength=n)
    return uniq, inv, count.astype(np.int64), normal_sum, depth_sum


def _frame_samples(frame: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    points, pix = frame.world_points
    normals = frame.normals[pix[:, 1], pix[:, 0]].astype(np.float64)
    depths = frame.depth[pix[:, 1], pix[:, 0]].astype(np.float64)
    colors = None if frame.color is None else frame.color[pix[:, 1], pix[:, 0]].astype(np.float64)
    return points, normals, depths, colors


def _color_sums(inv: np.ndarray, colors: np.ndarray, n: int) -> np.ndarray:
    return np.stack([np.bincount(inv, weights=colors[:, a], minlength=n) for a in range(3)], axis=1)


def grid_pair(corner: np.ndarray, voxel: float, score_voxel: float) -> tuple[VoxelGrid, VoxelGrid]:
    """The reconstruction grid and the planning grid, each with a voxel centred half a voxel inside
    ``corner`` ``(3,)``. The planning voxel is never finer than ``voxel``; where it is not coarser
    the two grids are one object (one cloud)."""
    corner = np.asarray(corner, dtype=np.float64)
    voxel, score_voxel = float(voxel), max(float(score_voxel), float(voxel))
    grid = VoxelGrid(origin=corner - 0.5 * voxel, size=voxel)
    return grid, grid if score_voxel == voxel else VoxelGrid(origin=corner - 0.5 * score_voxel, size=score_voxel)


def observe(frame: Frame, grid: VoxelGrid) -> Observation:
    """Back-project a frame and reduce its points to voxels of ``grid``."""
    return observe_grids(frame, [grid])[0]


def observe_grids(frame: Frame, grids: list[VoxelGrid]) -> list[Observation]:
    """Back-project a frame once and reduce its points to the voxels of each of ``grids`` (a grid
    listed twice, as the same object, gives the same :class:`Observation` object twice)."""
    points, normals, depths, colors = _frame_samples(frame)
    done: dict[int, Observation] = {}
    for grid in grids:
        if id(grid) not in done:
            uniq, inv, count, normal_sum, depth_sum = _reduce(grid.keys(points), normals, depths)
            color_sum = None if colors is None else _color_sums(inv, colors, len(uniq))
            done[id(grid)] = Observation(uniq, count, normal_sum, depth_sum, grid.centers(uniq), color_sum)
    return [done[id(g)] for g in grids]


class Reconstruction:
    """The fused cloud: occupied voxels of ``grid`` with per-voxel attributes, kept sorted by key."""

    def __init__(self, grid: VoxelGrid) -> None:
        self.grid = grid
        self.keys = np.empty(0, dtype=np.int64)
        self.count = np.empty(0, dtype=np.int64)
        self.normal_sum = np.empty((0, 3), dtype=np.float64)
        self.depth_sum = np.empty(0, dtype=np.float64)
        self.visibility = np.empty(0, dtype=np.int64)
        self.color_sum = np.empty((0, 3), dtype=np.float64)
        self.color_count = np.empty(0, dtype=np.int64)
        self.views = 0

    def __len__(self) -> int:
        return len(self.keys)

    def copy(self) -> "Reconstruction":
        other = Reconstruction(self.grid)
        for name in ("keys", "count", "normal_sum", "depth_sum", "visibility", "color_sum", "color_count"):
            setattr(other, name, getattr(self, name).copy())
        other.views = self.views
        return other

    def fuse(self, obs: Observation) -> np.ndarray:
        """Add one view in place (incremental: cost grows with the view, not the cloud's history).

        Returns
        -------
        new : (K,) bool
            Which of ``obs``'s voxels were not in the reconstruction before.
        """
        pos = np.searchsorted(self.keys, obs.keys)
        present = pos < len(self.keys)
        present[present] = self.keys[pos[present]] == obs.keys[present]
        hit = pos[present]
        self.count[hit] += obs.count[present]
        self.normal_sum[hit] += obs.normal_sum[present]
        self.depth_sum[hit] += obs.depth_sum[present]
        self.visibility[hit] += 1
        colored = obs.color_sum is not None
        if colored:
            self.color_sum[hit] += obs.color_sum[present]
            self.color_count[hit] += obs.count[present]
        new = ~present
        at = pos[new]
        self.keys = np.insert(self.keys, at, obs.keys[new])
        self.count = np.insert(self.count, at, obs.count[new])
        self.normal_sum = np.insert(self.normal_sum, at, obs.normal_sum[new], axis=0)
        self.depth_sum = np.insert(self.depth_sum, at, obs.depth_sum[new])
        self.visibility = np.insert(self.visibility, at, np.ones(int(new.sum()), dtype=np.int64))
        k = int(new.sum())
        self.color_sum = np.insert(self.color_sum, at, obs.color_sum[new] if colored else np.zeros((k, 3)), axis=0)
        self.color_count = np.insert(self.color_count, at, obs.count[new] if colored else np.zeros(k, dtype=np.int64))
        self.views += 1
        return new

    @classmethod
    def rebuild(cls, frames: list[Frame], grid: VoxelGrid) -> "Reconstruction":
        """Fuse all ``frames`` at once, from scratch (the reference the incremental path must equal)."""
        recon = cls(grid)
        if not frames:
            return recon
        samples = [_frame_samples(f) for f in frames]
        keys = np.concatenate([grid.keys(p) for p, _, _, _ in samples])
        view = np.concatenate([np.full(len(p), i, dtype=np.int64) for i, (p, _, _, _) in enumerate(samples)])
        normals = np.concatenate([n for _, n, _, _ in samples])
        depths = np.concatenate([d for _, _, d, _ in samples])
        colors = np.concatenate([np.zeros((len(p), 3)) if c is None else c for p, _, _, c in samples])
        has_color = np.concatenate([np.full(len(p), c is not None) for p, _, _, c in samples])
        uniq, inv, count, normal_sum, depth_sum = _reduce(keys, normals, depths)
        recon.color_sum = _color_sums(inv, colors, len(uniq))
        recon.color_count = np.bincount(inv, weights=has_color, minlength=len(uniq)).astype(np.int64)
        pairs = np.unique(inv * len(frames) + view)
        recon.keys, recon.count, recon.normal_sum, recon.depth_sum = uniq, count, normal_sum, depth_sum
        recon.visibility = np.bincount(pairs // len(frames), minlength=len(uniq)).astype(np.int64)
        recon.views = len(frames)
        return recon

    @classmethod
    def from_cloud(cls, cloud: ScanCloud, poses: np.ndarray, intrinsics: Intrinsics, grid: VoxelGrid, zbuffer_px: int = 4) -> "Reconstruction":
        """The reconstruction of a partial scan given as points, seen from ``poses`` ``(F, 4, 4)``.

        The cloud is voxelised into ``grid``; a camera sees a voxel when one of its points projects
        into the image in front of the camera and is no more than two voxels behind the nearest
        point in its z-buffer cell (``zbuffer_px`` pixels square: coarser than a pixel, so that a
        sparse cloud still hides what lies behind it). Visibility counts those cameras, depth is the
        mean camera depth over them; a voxel no camera passes keeps visibility 1 (some camera saw
        it, or it would not be in the scan) and its nearest camera's distance.
        """
        recon = cls(grid)
        pts = np.asarray(cloud.points, dtype=np.float64)
        keys = grid.keys(pts)
        uniq, inv, count = unique_inverse(keys)
        n = len(uniq)
        normal_sum = np.stack([np.bincount(inv, weights=cloud.normals[:, a], minlength=n) for a in range(3)], axis=1)
        seen = np.zeros(n, dtype=np.int64)
        samples = np.zeros(n, dtype=np.int64)
        depth_sum = np.zeros(n, dtype=np.float64)
        cw, ch = -(-intrinsics.width // zbuffer_px), -(-intrinsics.height // zbuffer_px)
        tol = 2.0 * grid.size
        for pose in np.asarray(poses, dtype=np.float64):
            uv, z = project(pts, pose, intrinsics)
            ok = (z > 1e-6) & (uv[:, 0] >= -0.5) & (uv[:, 0] < intrinsics.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < intrinsics.height - 0.5)
            idx = np.flatnonzero(ok)
            cell = (np.floor((uv[idx, 1] + 0.5) / zbuffer_px).astype(np.int64) * cw
                    + np.floor((uv[idx, 0] + 0.5) / zbuffer_px).astype(np.int64))
            zmin = np.full(cw * ch, np.inf)
            np.minimum.at(zmin, cell, z[idx])
            vis = idx[z[idx] <= zmin[cell] + tol]
            np.add.at(samples, inv[vis], 1)
            np.add.at(depth_sum, inv[vis], z[vis])
            seen[np.unique(inv[vis])] += 1
        lone = samples == 0
        if lone.any():
            from scipy.spatial import cKDTree  # deferred: SciPy's import is slow

            centers = grid.centers(uniq[lone])
            depth_sum[lone] = cKDTree(np.asarray(poses)[:, :3, 3]).query(centers)[0]
        recon.keys, recon.normal_sum, recon.depth_sum = uniq, normal_sum, depth_sum
        recon.count = np.maximum(samples, 1)
        recon.visibility = np.maximum(seen, 1)
        if cloud.colors is not None:
            recon.color_sum = _color_sums(inv, cloud.colors.astype(np.float64), n) * (recon.count / count)[:, None]
            recon.color_count = recon.count.copy()
        else:
            recon.color_sum, recon.color_count = np.zeros((n, 3)), np.zeros(n, dtype=np.int64)
        recon.views = len(poses)
        return recon

    @property
    def points(self) -> np.ndarray:
        """(M, 3) float64 voxel-centre points, metres."""
        return self.grid.centers(self.keys)

    @property
    def normals(self) -> np.ndarray:
        """(M, 3) float64 unit normals (zero where the normals cancelled)."""
        norm = np.linalg.norm(self.normal_sum, axis=1, keepdims=True)
        return np.divide(self.normal_sum, norm, out=np.zeros_like(self.normal_sum), where=norm > 0)

    @property
    def mean_depth(self) -> np.ndarray:
        """(M,) float64 mean depth at which each point was seen, metres."""
        return self.depth_sum / np.maximum(self.count, 1)

    @property
    def colors(self) -> np.ndarray | None:
        """(M, 3) float64 mean RGB in 0..1 (grey where no coloured pixel fell), or None without colour."""
        if not np.any(self.color_count):
            return None
        mean = self.color_sum / np.maximum(self.color_count, 1)[:, None] / 255.0
        mean[self.color_count == 0] = 0.5
        return mean

    def write_ply(self, path: str | Path, rotation: np.ndarray | None = None) -> None:
        """Write the points with their normals (and colours, if any) as binary PLY (Open3D writes it).

        ``rotation``: ``(3, 3)`` applied to points and normals first (e.g. back into a capture's own frame)."""
        o3d = import_open3d()
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(self.points @ rot.T)
        pcd.normals = o3d.utility.Vector3dVector(self.normals @ rot.T)
        if self.colors is not None:
            pcd.colors = o3d.utility.Vector3dVector(self.colors)
        if not o3d.io.write_point_cloud(str(path), pcd, write_ascii=False):
            raise OSError(f"could not write '{path}'")
