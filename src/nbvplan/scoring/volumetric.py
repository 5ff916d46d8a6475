"""Volumetric information gain: the unknown voxels a view would observe (Isler et al., ICRA 2016).

The scorer reads the occupancy map of the captures (:mod:`nbvplan.occupancy`). From each
candidate a grid of rays spans its image; each ray steps through the map one voxel at a time from
the camera until it meets an occupied voxel or leaves the mapped box, and every unknown voxel it
crosses before that counts one. A view's score is the sum over its rays: Isler et al.'s
"unobserved voxel" gain, the volume the view would bring out of the unknown. All candidates are
marched together (numpy, in chunks), so a step costs one pass, not a loop per candidate.
"""

from __future__ import annotations

import numpy as np

from ..camera import Intrinsics
from ..errors import PlanningError
from ..occupancy import OCCUPIED, UNKNOWN
from .base import Scorer


def ray_grid(intrinsics: Intrinsics, n: int) -> np.ndarray:
    """``(n*n, 3) float64`` camera-frame directions (z = 1) through an ``n x n`` grid of pixel
    centres spread evenly over the image."""
    u = (np.arange(n) + 0.5) / n * intrinsics.width - 0.5
    v = (np.arange(n) + 0.5) / n * intrinsics.height - 0.5
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu.ravel() - intrinsics.cx) / intrinsics.fx, (vv.ravel() - intrinsics.cy) / intrinsics.fy, np.ones(n * n)], axis=1)


def unknown_gain(states: np.ndarray, origin: np.ndarray, voxel: float, poses: np.ndarray, dirs: np.ndarray,
                 max_range: float, chunk: int = 8) -> np.ndarray:
    """The unobserved-voxel gain of each pose.

    Parameters
    ----------
    states : (X, Y, Z) uint8
        Occupancy states (:data:`~nbvplan.occupancy.UNKNOWN` / FREE / OCCUPIED).
    origin : (3,) float
        World position of the grid's corner, metres; ``voxel`` its edge.
    poses : (C, 4, 4) float
        Camera-to-world matrices (OpenCV axes).
    dirs : (R, 3) float
        Camera-frame ray directions.
    max_range : float
        Longest ray, metres.

    Returns
    -------
    gain : (C,) float64
        Unknown voxel crossings summed over the rays, before each ray's first occupied voxel.
    """
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    steps = (np.arange(1, int(np.ceil(max_range / voxel)) + 1, dtype=np.float32) * voxel)  # (S,)
    shape = np.asarray(states.shape)
    flat = states.reshape(-1)
    strides = np.array([states.shape[1] * states.shape[2], states.shape[2], 1], dtype=np.int64)
    out = np.zeros(len(poses), dtype=np.float64)
    for c0 in range(0, len(poses), chunk):
        p = np.asarray(poses[c0:c0 + chunk], dtype=np.float64)
        world = np.einsum("cij,rj->cri", p[:, :3, :3], unit).astype(np.float32)  # (c, R, 3)
        pts = p[:, None, None, :3, 3].astype(np.float32) + world[:, :, None, :] * steps[None, None, :, None]  # (c, R, S, 3)
        idx = np.floor((pts - np.asarray(origin, dtype=np.float32)) / np.float32(voxel)).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < shape), axis=-1)
        s = np.where(inside, flat[np.where(inside, idx @ strides, 0)], OCCUPIED)  # leaving the box ends a ray
        blocked = np.cumsum(s == OCCUPIED, axis=-1) > 0
        out[c0:c0 + chunk] = ((s == UNKNOWN) & ~blocked).sum(axis=(1, 2))
    return out


class VolumetricScorer(Scorer):
    """Score = unknown voxels the candidate's rays would cross before an occupied one (Isler et al.).

    Reads ``state.occupancy`` (plans keep the map when this scorer is used). ``rays`` x ``rays``
    rays per view; they reach as far as the mapped box's diagonal.
    """

    name = "volumetric"
    needs_occupancy = True

    def __init__(self, rays: int = 24) -> None:
        self.rays = rays

    def score(self, state) -> np.ndarray:
        occ = state.occupancy
        if occ is None:
            raise PlanningError("the volumetric scorer needs the occupancy map of the captures; none was kept")
        cands = state.scene.candidates
        dirs = ray_grid(cands.intrinsics, self.rays)
        max_range = float(np.linalg.norm(np.asarray(occ.shape) * occ.voxel))
        return unknown_gain(occ.states(), occ.origin, occ.voxel, cands.poses, dirs, max_range)
