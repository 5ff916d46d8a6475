"""Depth sensor noise for the simulated camera: axial and lateral noise, and missing returns.

The paper rendered noise-free depth. Real RGB-D sensors are noisier the farther and the more
obliquely they look, and return nothing at grazing angles, on depth edges and out of range. A
:class:`NoiseModel` turns a clean ray-cast frame into what such a sensor would give:

1. lateral noise: each pixel takes the depth of a pixel shifted by a Gaussian offset of
   ``lateral_px`` pixels (the sensor's own pixels, rescaled to ours by focal length);
2. axial noise: Gaussian noise of standard deviation ``sigma_z(z, theta)`` added along the ray;
3. missing returns: depth out of the working range, incidence angle above ``max_incidence_deg``,
   and pixels within ``edge_px`` of a depth edge (a relative jump above ``edge_jump``, or the
   silhouette against the background) read 0;
4. normals are estimated from the noisy depth (a real sensor gives no normals).

Sources of the parameters
-------------------------
- ``kinect``: Kinect v1 (structured light), C. V. Nguyen, S. Izadi, D. Lovell, "Modeling Kinect
  Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012: axial
  ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` m for incidence angles up to 60 deg, plus
  ``0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2`` beyond; lateral
  ``sigma_L = 0.8 + 0.035 theta / (pi/2 - theta)`` pixels of a 585 px focal length. Range
  0.4 to 4.0 m (Microsoft's default and near modes together).
- ``realsense``: Intel RealSense D435 (active stereo), A. Grunnet-Jepsen, J. Sweetser, J. Woodfill,
  "Best-Known-Methods for Tuning Intel RealSense D400 Depth Cameras for Best Performance"
  (Intel white paper, 2018): RMS depth error ``z^2 * subpixel / (focal_px * baseline)`` with a
  50 mm baseline, 0.08 subpixel accuracy and the 446.8 px focal length of the 848x480 mode
  (87 deg field of view); range 0.3 to 10 m (the D435 data sheet).
- Our own choices, not from those papers (stated so they can be replaced): the D435 lateral
  noise of 0.5 px, the grazing cut-offs (75 deg Kinect, 80 deg D435), and the edge band
  (relative jump 5 %, 2 px Kinect for its projector shadow, 1 px D435).

The noise of a view is a fixed function of the noise seed and of the pose (hashed), so a view
captured twice, in a plan or by ``nbvplan capture``, gives the same frame, bit for bit.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace

import numpy as np

from ..camera import Intrinsics, pixel_directions
from ..errors import InputError

# SciPy is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

NOISE_MODELS = ("none", "kinect", "realsense")
"""Names accepted by ``--depth-noise``."""


@dataclass(frozen=True)
class NoiseModel:
    """One sensor's noise and dropout parameters (metres, degrees, pixels)."""

    name: str
    min_depth: float
    """Nearest depth the sensor returns, metres."""
    max_depth: float
    """Farthest depth the sensor returns, metres."""
    max_incidence_deg: float
    """Beyond this angle between the ray and the surface normal there is no return."""
    lateral_px: float
    """Lateral noise at normal incidence, pixels of a camera of ``ref_focal_px``."""
    ref_focal_px: float
    """Focal length (pixels) of the sensor the lateral noise was measured on."""
    edge_jump: float
    """A neighbour's depth differing by more than this share of the depth makes a depth edge."""
    edge_px: int
    """Pixels within this many pixels of a depth edge or of the silhouette return nothing."""

    def sigma_z(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``(N,) float64`` axial standard deviation at depth ``z`` (m) and incidence ``theta`` (rad)."""
        z = np.asarray(z, dtype=np.float64)
        theta = np.asarray(theta, dtype=np.float64)
        if self.name == "kinect":
            s = 0.0012 + 0.0019 * (z - 0.4) ** 2
            steep = theta > math.radians(60.0)
            graze = 0.0001 / np.sqrt(np.maximum(z, 1e-6)) * theta**2 / np.maximum(math.pi / 2 - theta, 1e-3) ** 2
            return np.where(steep, s + graze, s)
        if self.name == "realsense":
            return z**2 * 0.08 / (446.8 * 0.050)
        raise InputError(f"unknown depth noise '{self.name}'; choose one of: {', '.join(NOISE_MODELS)}")

    def sigma_lateral_px(self, theta: np.ndarray, focal_px: float) -> np.ndarray:
        """``(N,) float64`` lateral standard deviation in pixels of a camera with ``focal_px``."""
        theta = np.asarray(theta, dtype=np.float64)
        if self.name == "kinect":
            s = 0.8 + 0.035 * theta / np.maximum(math.pi / 2 - theta, 1e-3)
        else:
            s = np.full_like(theta, self.lateral_px)
        return s * focal_px / self.ref_focal_px


_MODELS = {
    "kinect": NoiseModel("kinect", 0.4, 4.0, 75.0, 0.8, 585.0, 0.05, 2),
    "realsense": NoiseModel("realsense", 0.3, 10.0, 80.0, 0.5, 446.8, 0.05, 1),
}


def noise_model(name: str) -> NoiseModel | None:
    """The model called ``name`` (``none`` gives None)."""
    if name == "none":
        return None
    model = _MODELS.get(name)
    if model is None:
        raise InputError(f"unknown depth noise '{name}'; choose one of: {', '.join(NOISE_MODELS)}")
    return model


def pose_seed(seed: int, pose: np.ndarray) -> list[int]:
    """The random stream of one view: the noise seed and a hash of the pose (rounded to 1 um)."""
    key = np.round(np.asarray(pose, dtype=np.float64), 6) + 0.0  # + 0.0 turns -0.0 into 0.0
    return [int(seed), zlib.crc32(key.tobytes())]


def edge_mask(depth: np.ndarray, jump: float, width: int) -> np.ndarray:
    """``(H, W) bool``: valid pixels within ``width`` pixels of a depth edge or of the background.

    A pixel is on an edge when a 4-neighbour is empty or its depth differs by more than
    ``jump`` times the pixel's depth.
    """
    valid = depth > 0
    edge = np.zeros_like(valid)
    pad = np.pad(depth, 1, mode="edge")  # the image border is not an edge
    for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = pad[1 + dj : 1 + dj + depth.shape[0], 1 + di : 1 + di + depth.shape[1]]
        edge |= valid & ((nb <= 0) | (np.abs(nb - depth) > jump * depth))
    for _ in range(width - 1):  # grown by its 4-neighbours, once per pixel of width beyond the first
        grown = edge.copy()
        grown[1:] |= edge[:-1]
        grown[:-1] |= edge[1:]
        grown[:, 1:] |= edge[:, :-1]
        grown[:, :-1] |= edge[:, 1:]
        edge = grown
    return edge & valid


def normals_from_depth(depth: np.ndarray, pose: np.ndarray, intrinsics: Intrinsics, jump: float = 0.05) -> np.ndarray:
    """Surface normals of a depth image, from the cross product of its image-space tangents.

    Tangents are central differences of the back-projected points, one-sided next to a depth edge
    (relative jump above ``jump``) or an empty pixel. Pixels with no usable neighbour in a
    direction get the normal that faces the camera.

    Parameters
    ----------
    depth : (H, W) float
        Camera depth, metres; 0 means no return.
    pose : (4, 4) float
        Camera-to-world matrix (OpenCV axes).

    Returns
    -------
    normals : (H, W, 3) float32
        Unit world-frame normals turned towards the camera; 0 where depth is 0.
    """
    z = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(z) & (z > 0)
    z = np.where(valid, z, 0.0)
    rays = pixel_directions(intrinsics)
    p = rays * z[..., None]  # (H, W, 3) camera-frame points

    def tangent(axis: int) -> tuple[np.ndarray, np.ndarray]:
        fwd = np.zeros_like(p)
        ok_f = np.zeros_like(valid)
        sl_a = [slice(None)] * 2
        sl_b = [slice(None)] * 2
        sl_a[axis], sl_b[axis] = slice(1, None), slice(None, -1)
        d = p[tuple(sl_a)] - p[tuple(sl_b)]
        ok = valid[tuple(sl_a)] & valid[tuple(sl_b)] & (np.abs(z[tuple(sl_a)] - z[tuple(sl_b)]) <= jump * np.maximum(z[tuple(sl_a)], z[tuple(sl_b)]))
        fwd[tuple(sl_b)] = d  # forward difference at the lower pixel
        ok_f[tuple(sl_b)] = ok
        bwd = np.zeros_like(p)
        ok_b = np.zeros_like(valid)
        bwd[tuple(sl_a)] = d  # backward difference at the upper pixel
        ok_b[tuple(sl_a)] = ok
        t = np.where((ok_f & ok_b)[..., None], 0.5 * (fwd + bwd), np.where(ok_f[..., None], fwd, bwd))
        return t, ok_f | ok_b

    tx, okx = tangent(1)
    ty, oky = tangent(0)
    n = np.cross(tx, ty)
    good = okx & oky & (np.linalg.norm(n, axis=2) > 0)
    n = np.where(good[..., None], n, -rays)  # fall back to facing the camera
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    flip = np.einsum("hwk,hwk->hw", n, rays) > 0
    n[flip] *= -1.0
    world = n @ np.asarray(pose, dtype=np.float64)[:3, :3].T
    world[~valid] = 0.0
    return world.astype(np.float32)


def apply_noise(model: NoiseModel, frame, seed: int):
    """The frame ``frame`` (a :class:`~nbvplan.capture.Frame`) as ``model``'s sensor would see it.

    Returns a new frame: noisy depth (float32, 0 = no return) and normals estimated from it.
    """
    k = frame.intrinsics
    depth = frame.depth.astype(np.float64)
    h, w = depth.shape
    rng = np.random.default_rng(pose_seed(seed, frame.pose))
    rays = pixel_directions(k)
    rays /= np.linalg.norm(rays, axis=2, keepdims=True)
    n_cam = frame.normals.astype(np.float64) @ np.asarray(frame.pose)[:3, :3]
    cos = np.clip(np.abs(np.einsum("hwk,hwk->hw", n_cam, rays)), 0.0, 1.0)
    theta = np.arccos(cos)
    valid = depth > 0
    drop = edge_mask(depth, model.edge_jump, model.edge_px)
    # Lateral: look the depth up at a Gaussian-shifted pixel (nearest neighbour).
    sl = model.sigma_lateral_px(theta, 0.5 * (k.fx + k.fy))
    jj, ii = np.mgrid[0:h, 0:w]
    sj = np.clip(np.rint(jj + rng.standard_normal((h, w)) * sl), 0, h - 1).astype(np.int64)
    si = np.clip(np.rint(ii + rng.standard_normal((h, w)) * sl), 0, w - 1).astype(np.int64)
    src_valid = valid[sj, si] & valid
    z = np.where(src_valid, depth[sj, si], 0.0)
    th = theta[sj, si]
    # Axial, along the ray: scaling the camera-z depth scales the whole ray by the same factor.
    z = z + rng.standard_normal((h, w)) * model.sigma_z(z, th)
    keep = src_valid & ~drop & (th <= math.radians(model.max_incidence_deg)) & (z >= model.min_depth) & (z <= model.max_depth)
    z = np.where(keep, z, 0.0).astype(np.float32)
    return replace(frame, depth=z, normals_source=normals_from_depth(z, frame.pose, k))
