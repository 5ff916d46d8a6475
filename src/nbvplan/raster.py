"""Point splatting into many cameras at once: coverage counts and z-buffers (compiled, CPU).

Each reconstruction point is a voxel of edge ``voxel_size``; it covers the square of pixels its
voxel spans in the image (half-width ``0.5 * voxel_size * f / z`` pixels, at least half a pixel),
so a surface that was seen densely projects without false holes. A pixel ``(i, j)`` (centre at
``u = i, v = j``, OpenCV) is covered by a point at ``(u, v)`` with half-width ``s`` when
``|i - u| <= s`` and ``|j - v| <= s``. Points nearer than 1 mm in camera depth are not drawn.

The kernels (:mod:`nbvplan.raster_kernels`) run one camera per thread; the projection is float32.
"""

from __future__ import annotations

import numpy as np

from .camera import Intrinsics

# Numba (raster_kernels) is imported inside the functions that use it: importing this module (as the CLI does) stays fast.


def kernel_args(points: np.ndarray, voxel_size: float, poses: np.ndarray, intrinsics: Intrinsics) -> tuple:
    """The float32 arguments every splatting kernel takes: points, poses, half-width numerator, fx, fy, cx, cy."""
    k = intrinsics
    f32 = np.float32
    return (
        np.ascontiguousarray(points, dtype=f32).reshape(-1, 3),
        np.ascontiguousarray(poses, dtype=f32).reshape(-1, 4, 4),
        f32(0.5 * voxel_size * k.fx), f32(k.fx), f32(k.fy), f32(k.cx), f32(k.cy),
    )


def index_bits(count: int) -> int:
    """Bits that hold a point index below ``count`` in a z-buffer key (at least 1)."""
    return max(1, int(count).bit_length())


def coverage_counts(points: np.ndarray, voxel_size: float, poses: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Pixels of each camera that the splatted points cover.

    Parameters
    ----------
    points : (M, 3) float
        World points (voxel centres), metres.
    voxel_size : float
        Voxel edge, metres (sets each point's footprint).
    poses : (C, 4, 4) float
        Camera-to-world matrices (OpenCV axes).
    intrinsics : Intrinsics
        The image the points are splatted into.

    Returns
    -------
    counts : (C,) int64
    """
    from . import raster_kernels

    if len(poses) == 0:
        return np.zeros(0, dtype=np.int64)
    return raster_kernels.covered_pixels(*kernel_args(points, voxel_size, poses, intrinsics), intrinsics.width, intrinsics.height)


def nearest_point_index(points: np.ndarray, voxel_size: float, poses: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Z-buffer: the index of the nearest covering point per pixel, -1 where none.

    Depth (micrometres) and point index are packed into one int64 key and the least key of each
    pixel wins, so of two points at the same depth the lower index does.

    Parameters are those of :func:`coverage_counts`.

    Returns
    -------
    index : (C, H, W) int64
    """
    from . import raster_kernels

    w, h = intrinsics.width, intrinsics.height
    if len(points) == 0 or len(poses) == 0:
        return np.full((len(poses), h, w), -1, dtype=np.int64)
    out = raster_kernels.nearest_points(*kernel_args(points, voxel_size, poses, intrinsics), w, h, index_bits(len(points)))
    return out.reshape(len(poses), h, w)
