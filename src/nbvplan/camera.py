"""Pinhole cameras, poses and the one frame convention nbvplan uses everywhere.

Convention
----------
- World frame: Z up, metres. The ground is the plane ``z = min z`` of the mesh.
- A pose is a ``(4, 4) float64`` camera-to-world matrix ``T_wc``: ``x_world = T_wc @ x_cam``.
- Camera axes follow OpenCV: x right, y down, z forward (the viewing direction).
- Intrinsics are ``fx, fy, cx, cy, width, height`` in pixels. Pixel ``(u, v)`` = ``(column, row)``;
  the centre of pixel ``(i, j)`` lies at ``u = i, v = j`` (OpenCV), so a centred principal point is
  ``cx = (width - 1) / 2``.
- Depth is the z coordinate in the camera frame (not the length of the ray), in metres.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputError

CONVENTIONS = {
    "world": "Z up, metres",
    "pose": "4x4 camera-to-world matrix (x_world = T @ x_cam)",
    "camera_axes": "OpenCV: x right, y down, z forward",
    "pixels": "(u, v) = (column, row); pixel centres at integer coordinates",
    "depth": "camera z in metres",
}
"""The convention above as every output file states it."""

GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""Right-multiplying a camera-to-world matrix flips its camera axes between OpenGL (y up, z back) and OpenCV."""


def opengl_to_opencv(pose: np.ndarray) -> np.ndarray:
    """``(4, 4) float64`` OpenCV camera-to-world matrix of an OpenGL one (and back: it is an involution)."""
    return np.asarray(pose, dtype=np.float64) @ GL_TO_CV


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integer coordinates)."""

    fx: float
    """Focal length along x (columns), pixels."""
    fy: float
    """Focal length along y (rows), pixels."""
    cx: float
    """Principal point, column."""
    cy: float
    """Principal point, row."""
    width: int
    """Image width in pixels."""
    height: int
    """Image height in pixels."""

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float) -> "Intrinsics":
        """Square-pixel intrinsics with a horizontal field of view of ``fov_deg`` degrees."""
        if width < 1 or height < 1:
            raise InputError(f"image size {width}x{height} is not positive; use e.g. 512x512")
        if not 1.0 <= fov_deg <= 170.0:
            raise InputError(f"field of view {fov_deg} deg is out of range; use 1 to 170 degrees")
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2.0)
        return cls(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height)

    def matrix(self) -> np.ndarray:
        """The ``(3, 3) float64`` matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Intrinsics":
        try:
            return cls(
                fx=float(d["fx"]), fy=float(d["fy"]), cx=float(d["cx"]), cy=float(d["cy"]),
                width=int(d["width"]), height=int(d["height"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"intrinsics {d!r} are incomplete; give fx, fy, cx, cy, width, height"
            ) from exc


def look_at(position: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Camera-to-world pose of a camera at ``position`` looking at ``target``.

    Parameters
    ----------
    position, target : (3,) float
        World coordinates, metres.
    up : (3,) float, optional
        World up used to level the camera (default +Z). When the view is (anti)parallel to it,
        +Y is used instead.

    Returns
    -------
    pose : (4, 4) float64
        Camera-to-world matrix, OpenCV axes (x right, y down, z towards ``target``).
    """
    position = np.asarray(position, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    forward = target - position
    norm = np.linalg.norm(forward)
    if norm < 1e-12:
        raise InputError("camera position equals its look-at point; move the camera off the target")
    forward /= norm
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(forward, np.array([0.0, 1.0, 0.0]))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0] = right
    pose[:3, 1] = down
    pose[:3, 2] = forward
    pose[:3, 3] = position
    return pose


def check_pose(pose: np.ndarray, what: str = "pose") -> np.ndarray:
    """Return ``pose`` as ``(4, 4) float64`` after checking it is a rigid camera-to-world matrix."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InputError(f"{what} has shape {pose.shape}; expected a 4x4 camera-to-world matrix")
    if not np.all(np.isfinite(pose)):
        raise InputError(f"{what} has non-finite entries; give a finite 4x4 matrix")
    rot = pose[:3, :3]
    if (
        not np.allclose(rot.T @ rot, np.eye(3), atol=1e-4)
        or np.linalg.det(rot) < 0
        or not np.allclose(pose[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9)
    ):
        raise InputError(
            f"{what} is not rigid (rotation not orthonormal with det +1, or last row not 0 0 0 1); "
            "give a camera-to-world rotation and translation"
        )
    return pose


def pixel_directions(intrinsics: Intrinsics) -> np.ndarray:
    """Ray directions in the camera frame for every pixel, scaled so that their z is 1.

    Returns
    -------
    dirs : (H, W, 3) float64
        ``dirs[j, i] = ((i - cx) / fx, (j - cy) / fy, 1)``; a hit at parameter ``t`` along it has
        depth ``t``.
    """
    i = np.arange(intrinsics.width, dtype=np.float64)
    j = np.arange(intrinsics.height, dtype=np.float64)
    ii, jj = np.meshgrid(i, j)
    x = (ii - intrinsics.cx) / intrinsics.fx
    y = (jj - intrinsics.cy) / intrinsics.fy
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def backproject(depth: np.ndarray, pose: np.ndarray, intrinsics: Intrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image into world points.

    Parameters
    ----------
    depth : (H, W) float
        Depth (camera z) in metres; non-finite or non-positive values mean no return.
    pose : (4, 4) float
        Camera-to-world matrix (OpenCV axes).
    stride : int
        Only every ``stride``-th pixel row and column (from the first).

    Returns
    -------
    points : (N, 3) float64
        World points of the valid pixels, row-major pixel order.
    pixels : (N, 2) int64
        Their ``(i, j)`` = (column, row) pixel indices.
    """
    depth = np.asarray(depth)[::stride, ::stride]
    jj, ii = np.nonzero(np.isfinite(depth) & (depth > 0))
    d = depth[jj, ii].astype(np.float64)
    if stride != 1:
        jj, ii = jj * stride, ii * stride
    cam = np.empty((len(d), 3))
    cam[:, 0] = (ii - intrinsics.cx) / intrinsics.fx * d
    cam[:, 1] = (jj - intrinsics.cy) / intrinsics.fy * d
    cam[:, 2] = d
    points = cam @ pose[:3, :3].T + pose[:3, 3]
    return points, np.stack([ii, jj], axis=-1)


def project(points: np.ndarray, pose: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into a camera.

    Parameters
    ----------
    points : (N, 3) float
        World points, metres.
    pose : (4, 4) float
        Camera-to-world matrix (OpenCV axes).

    Returns
    -------
    uv : (N, 2) float64
        Sub-pixel ``(u, v)`` coordinates (pixel centres at integers); meaningless where depth <= 0.
    depth : (N,) float64
        Camera z of each point, metres.
    """
    points = np.asarray(points, dtype=np.float64)
    cam = (points - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * cam[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * cam[:, 1] / z + intrinsics.cy
    return np.stack([u, v], axis=-1), z
