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
from .raster import default_device, nearest_point_index

# torch is imported inside view_features: importing this module (as the CLI does) stays fast.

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


def _cross(o, a, b) -> int:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _convex_hull(points: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Convex hull vertices of integer points, counter-clockwise, collinear points dropped (monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower: list[tuple[int, int]] = []
    upper: list[tuple[int, int]] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def hull_counts(mask: np.ndarray) -> np.ndarray:
    """Empty pixels inside and outside the convex hull of the covered pixels.

    The hull of the covered pixels is the hull of each row's first and last covered pixel (monotone
    chain on integer pixel coordinates); each row's stretch inside it is read off the hull's edges
    and its empty pixels counted from a prefix sum. A hull with no area (a point or a line) holds
    nothing. (This gives the same counts as testing every pixel against Qhull's facets, about five
    times faster.)

    Parameters
    ----------
    mask : (C, H, W) bool
        Covered pixels of each image.

    Returns
    -------
    counts : (C, 2) int64
        Empty pixels inside the hull (holes) and outside it (unseen space).
    """
    c, h, w = mask.shape
    out = np.zeros((c, 2), dtype=np.int64)
    empty = ~mask
    cum = np.concatenate([np.zeros((c, h, 1), dtype=np.int64), np.cumsum(empty, axis=2)], axis=2)  # (C, H, W+1)
    total = empty.sum(axis=(1, 2))
    covered_rows = mask.any(axis=2)
    first = mask.argmax(axis=2)
    last = w - 1 - mask[:, :, ::-1].argmax(axis=2)
    for k in range(c):
        rows = np.flatnonzero(covered_rows[k])
        hull = _convex_hull([(int(first[k, r]), int(r)) for r in rows] + [(int(last[k, r]), int(r)) for r in rows])
        if len(hull) < 3:  # nothing covered, or a point or a line: no area, nothing is inside
            out[k] = (0, int(total[k]))
            continue
        lo, hi = np.full(h, np.inf), np.full(h, -np.inf)
        for (x1, y1), (x2, y2) in zip(hull, hull[1:] + hull[:1]):
            if y1 == y2:
                lo[y1], hi[y1] = min(lo[y1], x1, x2), max(hi[y1], x1, x2)
                continue
            ya, yb = min(y1, y2), max(y1, y2)
            x = x1 + (x2 - x1) * (np.arange(ya, yb + 1) - y1) / (y2 - y1)
            lo[ya : yb + 1] = np.minimum(lo[ya : yb + 1], x)
            hi[ya : yb + 1] = np.maximum(hi[ya : yb + 1], x)
        r = np.flatnonzero(np.isfinite(lo))
        i0 = np.clip(np.ceil(lo[r] - 1e-9), 0, w).astype(np.int64)
        i1 = np.clip(np.floor(hi[r] + 1e-9), -1, w - 1).astype(np.int64)
        holes = int(np.where(i1 >= i0, cum[k, r, i1 + 1] - cum[k, r, i0], 0).sum())
        out[k] = (holes, int(total[k]) - holes)
    return out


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
    device=None,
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
    device : torch.device, optional
        Where the z-buffer runs (default: CUDA when torch sees it, else the CPU).
    """
    import torch

    if config.raster % config.grid:
        raise InputError(f"feature grid {config.grid} does not divide raster {config.raster}; use e.g. 128 and 32")
    device = device or default_device()
    c = len(poses)
    r, g = config.raster, config.grid
    k = r // g
    kr = raster_intrinsics(intrinsics, r)
    if len(points) == 0:
        grid = np.zeros((c, CHANNELS, g, g), dtype=np.float32)
        return ViewFeatures(grid, np.tile(np.array([[0.0, 1.0]], dtype=np.float32), (c, 1)), float(views))
    idx = nearest_point_index(points, voxel_size, poses, kr, device)  # CxRxR, -1 empty
    mask = idx >= 0
    safe = idx.clamp_min(0)
    pts = torch.as_tensor(np.asarray(points, dtype=np.float32), device=device)
    nrm = torch.as_tensor(np.asarray(normals, dtype=np.float32), device=device)
    vis = torch.as_tensor(np.asarray(visibility, dtype=np.float32), device=device) / max(views, 1)
    poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=device)
    rot, trans = poses_t[:, :3, :3], poses_t[:, :3, 3]
    dist = torch.linalg.norm(torch.as_tensor(np.asarray(targets, dtype=np.float32), device=device) - trans, dim=1)
    flat = safe.view(c, -1)  # Cx(RR)
    p = pts[flat]  # CxRRx3
    n_cam = torch.einsum("cnk,ckl->cnl", nrm[flat], rot)  # normals in each camera's frame
    zc = torch.einsum("cnk,ck->cn", p - trans[:, None, :], rot[:, :, 2])  # camera-z, metres
    depth = zc / dist[:, None]
    feats = torch.cat([n_cam, vis[flat][..., None], depth[..., None]], dim=2)  # CxRRx5
    m = mask.view(c, -1, 1).float()
    feats = (feats * m).permute(0, 2, 1).reshape(c, 5, r, r)
    m_img = m.permute(0, 2, 1).reshape(c, 1, r, r)
    pool = torch.nn.functional.avg_pool2d
    share = pool(m_img, k)  # covered share of each cell
    cnt = share * (k * k)
    mean = pool(feats, k) * (k * k) / cnt.clamp_min(1.0)
    sq = pool(feats * feats, k) * (k * k) / cnt.clamp_min(1.0)
    var = (sq - mean * mean).clamp_min(0.0)
    grid = torch.cat([mean, share, var], dim=1).cpu().numpy().astype(np.float32)
    empty = hull_counts(mask.cpu().numpy()).astype(np.float32) / float(r * r)
    return ViewFeatures(grid, empty, float(views))


def candidate_features(state, config: FeatureConfig = FeatureConfig(), device=None) -> ViewFeatures:
    """VIN's features of every candidate at a plan state, from its planning cloud (``state.score_recon``).

    ``state`` is a :class:`nbvplan.state.PlanState`; the result holds ``(C, 11, G, G)`` grids for
    all C candidates, visited ones included.
    """
    scene, recon = state.scene, state.score_recon
    cs = scene.candidates
    return view_features(
        recon.points, recon.normals, recon.visibility, state.views, scene.score_voxel_size,
        cs.poses, cs.targets, cs.intrinsics, config, device,
    )
