"""VIN's input: the enriched cloud projected into each candidate view (paper section 3.3).

Per candidate, the planning cloud (the coarser copy of the reconstruction, see
:class:`nbvplan.scene.SceneConfig`; voxel-centre points with normal, visibility count and depth)
is z-buffered into a ``raster x raster`` image: each pixel takes the nearest point covering it.
Per-pixel features are the surface normal in the candidate's camera frame (3), the visibility
count as a share of the views captured so far (1) and the depth relative to the distance to the
look-at point (1). The image is pooled to ``grid x grid`` cells: F_p is the mean of each feature
over the covered pixels of a cell plus the covered share of the cell, F_v the per-cell variance of
each feature. F_empty counts empty pixels inside and outside the convex hull of the covered
pixels (holes against unseen space), as shares of the image. F_base is the number
of views captured so far. The paper rasterises at 512 and pools to 256; the sizes are settings
with CPU defaults (128 and 32).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .camera import Intrinsics
from .errors import InputError
from .raster import index_bits, kernel_args

# Numba (raster_kernels) is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

CHANNELS = 11
"""F_p (5 means + covered share) and F_v (5 variances)."""


@dataclass(frozen=True)
class FeatureConfig:
    """Sizes of VIN's input."""

    raster: int = 128
    """Side of the square z-buffer image, pixels (the field of view is the sensor's)."""
    grid: int = 32
    """Side of the pooled feature grid; must divide ``raster``."""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ViewFeatures:
    """VIN inputs for a batch of candidates."""

    grid: np.ndarray
    """(C, 11, G, G) float32: F_p then F_v."""
    empty: np.ndarray
    """(C, 2) float32: F_empty, empty shares inside and outside the hull."""
    base: float
    """F_base: number of views captured so far."""


def raster_intrinsics(intrinsics: Intrinsics, raster: int) -> Intrinsics:
    """The sensor's field of view at ``raster x raster`` pixels."""
    sx, sy = raster / intrinsics.width, raster / intrinsics.height
    return Intrinsics(
        fx=intrinsics.fx * sx, fy=intrinsics.fy * sy,
        cx=(intrinsics.cx + 0.5) * sx - 0.5, cy=(intrinsics.cy + 0.5) * sy - 0.5,
        width=raster, height=raster,
    )


def hull_counts(mask: np.ndarray) -> np.ndarray:
    """Empty pixels inside and outside the convex hull of the covered pixels.

    The hull of the covered pixels is the hull of each row's first and last covered pixel (monotone
    chain on integer pixel coordinates); each row's stretch inside it is read off the hull's edges
    and its empty pixels counted. A hull with no area (a point or a line) holds nothing. (This
    gives the same counts as testing every pixel against Qhull's facets.)

    Parameters
    ----------
    mask : (C, H, W) bool
        Covered pixels of each image.

    Returns
    -------
    counts : (C, 2) int64
        Empty pixels inside the hull (holes) and outside it (unseen space).
    """
    from . import raster_kernels

    c, h, w = mask.shape
    return raster_kernels.hull_counts(np.ascontiguousarray(mask, dtype=np.bool_).reshape(c, h * w), h, w)


def view_features(
    points: np.ndarray,
    normals: np.ndarray,
    visibility: np.ndarray,
    views: int,
    voxel_size: float,
    poses: np.ndarray,
    targets: np.ndarray,
    intrinsics: Intrinsics,
    config: FeatureConfig = FeatureConfig(),
) -> ViewFeatures:
    """Compute VIN's features of every candidate.

    Parameters
    ----------
    points, normals : (M, 3) float
        Reconstruction points and unit normals, world frame.
    visibility : (M,) int
        Views that saw each point.
    views : int
        Views captured so far (F_base).
    voxel_size : float
        Voxel edge, metres (sets each point's footprint).
    poses : (C, 4, 4) float
        Candidate camera-to-world matrices (OpenCV axes).
    targets : (C, 3) float
        Each candidate's look-at point, metres.
    intrinsics : Intrinsics
        The sensor; rasterised at ``config.raster`` with the same field of view.
    config : FeatureConfig
        Raster and grid sizes.

    Returns
    -------
    ViewFeatures
        ``grid`` (C, 11, G, G) float32 and ``empty`` (C, 2) float32 of every candidate.
    """
    from . import raster_kernels

    if config.raster % config.grid:
        raise InputError(f"feature grid {config.grid} does not divide raster {config.raster}; use e.g. 128 and 32")
    c = len(poses)
    r, g = config.raster, config.grid
    if len(points) == 0:
        grid = np.zeros((c, CHANNELS, g, g), dtype=np.float32)
        return ViewFeatures(grid, np.tile(np.array([[0.0, 1.0]], dtype=np.float32), (c, 1)), float(views))
    pts32, poses32, *camera = kernel_args(points, voxel_size, poses, raster_intrinsics(intrinsics, r))
    poses64 = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    dist = np.linalg.norm(np.asarray(targets, dtype=np.float64).reshape(-1, 3) - poses64[:, :3, 3], axis=1)
    grid, empty = raster_kernels.view_cells(
        pts32, np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(normals, dtype=np.float64),
        np.asarray(visibility, dtype=np.float64) / max(views, 1), poses32, poses64, dist, *camera, r, g, index_bits(len(points)),
    )
    return ViewFeatures(grid, empty.astype(np.float32) / np.float32(r * r), float(views))


def candidate_features(state, config: FeatureConfig = FeatureConfig()) -> ViewFeatures:
    """VIN's features of every candidate at a plan state, from its planning cloud (``state.score_recon``).

    ``state`` is a :class:`nbvplan.state.PlanState`; the result holds ``(C, 11, G, G)`` grids for
    all C candidates, visited ones included.
    """
    scene, recon = state.scene, state.score_recon
    cs = scene.candidates
    return view_features(
        recon.points, recon.normals, recon.visibility, state.views, scene.score_voxel_size,
        cs.poses, cs.targets, cs.intrinsics, config,
    )
