"""The world frame of a recorded capture: which way is up, the level frame nbvplan plans in, and the ground.

Recorded poses live in whatever world frame the recorder chose: SLAM and odometry use the first
camera's (y down, tilted as that camera was held), phones their own. nbvplan plans in a *level*
frame, Z up (its one convention), and writes every output pose back in the input's frame.

``--up`` names the input's up axis (``x``, ``-x``, ``y``, ``-y``, ``z``, ``-z``: a fixed turn of
that axis onto +Z, the same as ``plan --up y`` for ``y``) or ``auto``, which estimates it:

1. **Cameras.** People and drones hold cameras roughly upright, so the mean image-down axis of
   the cameras (their +y, OpenCV) points roughly down. Its length (1 when all cameras agree) says
   how much to trust it.
2. **Floor.** Among surface samples whose normals lie within :data:`PLANE_MAX_ANGLE_DEG` of that
   estimate, RANSAC (seeded: the same capture gives the same plane) finds the dominant plane; when it holds enough of the samples, its normal (turned to agree with
   the cameras) is the up vector, and the plane below the cameras is the ground.
3. Where neither works (one frame and no plane; cameras that disagree) it says so and asks for ``--up``.
4. The estimate is rounded to :data:`UP_STEP_DEG` in the first camera's axes (:func:`snap_up`), so
   that a survey's level frame stays the same, to the bit, while frames that add nothing new to
   it arrive, and the state of the earlier frames can be reused (:mod:`nbvplan.fusion_cache`).

With ``auto`` the level frame's heading (its +X) is the first camera's viewing direction projected
on the horizontal, so the level frame, and every candidate placed in it, turns with the capture:
the same scene in another world frame gives the same views.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .arrays import bounds
from .camera import backproject
from .capture.frame import Frame, FrameSet, ScanCloud, TurnedNormals
from .errors import InputError

UP_CHOICES = ("auto", "z", "-z", "y", "-y", "x", "-x")
"""Values of ``--up`` for recorded captures."""

PLANE_MAX_ANGLE_DEG = 30.0
"""A floor plane is looked for among surfaces within this angle of the cameras' up estimate."""
MIN_PLANE_SHARE = 0.05
"""A plane must hold this share of the (near-horizontal) surface samples to refine the up vector."""
MAX_PLANE_SAMPLES = 8000
"""RANSAC runs on at most this many near-horizontal surface samples (evenly picked)."""
MIN_CAMERA_AGREEMENT = 0.5
"""Without a plane, the cameras' mean down axis must be at least this long (1: all agree)."""
UP_STEP_DEG = 0.25
"""An estimated up vector is rounded to this step of tilt about each of two axes of the first camera."""

_AXES = {
    "z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "-y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "x": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    "-x": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
}
"""Rotation (input to level) of each named up axis: the axis onto +Z."""


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . x = offset`` in the input frame (``normal`` unit, pointing up)."""

    normal: np.ndarray
    """(3,) float64 unit normal."""
    offset: float
    """Metres."""
    inliers: int
    """Surface samples within the RANSAC threshold."""

    def height(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` signed height of ``points`` ``(N, 3)`` above the plane, metres."""
        return np.asarray(points, dtype=np.float64) @ self.normal - self.offset


@dataclass(frozen=True)
class WorldFrame:
    """The input frame's up vector and the rotation into the level frame."""

    up: np.ndarray
    """(3,) float64 unit up vector in the input frame."""
    rotation: np.ndarray
    """(3, 3) float64 rotation from the input frame to the level frame (``up`` goes to +Z)."""
    method: str
    """How ``up`` was found: ``given``, ``cameras`` or ``cameras + floor plane``."""
    ground: Plane | None = None
    """The ground or floor plane below the cameras (input frame), when one was found."""
    notes: list[str] = field(default_factory=list)

    @property
    def identity(self) -> bool:
        return bool(np.array_equal(self.rotation, np.eye(3)))

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) float64 input-to-level transform (a rotation about the origin)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        return m

    def to_level(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3)`` input-frame points in the level frame (``(3,)`` for one point)."""
        return np.asarray(points, dtype=np.float64) @ self.rotation.T

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """``(N, 3)`` level-frame points in the input frame (``(3,)`` for one point)."""
        return np.asarray(points, dtype=np.float64) @ self.rotation

    def poses_to_input(self, poses: np.ndarray) -> np.ndarray:
        """``(N, 4, 4)`` level-frame camera-to-world poses in the input frame."""
        return np.einsum("ij,njk->nik", self.matrix.T, np.asarray(poses, dtype=np.float64))

    def level(self, fs: FrameSet) -> FrameSet:
        """``fs`` with poses and normals turned into the level frame (depth and colour as they are)."""
        if self.identity:
            return fs
        m, rot = self.matrix, self.rotation
        if fs.cloud is not None:  # the frames hold no depth: only the cameras turn
            frames = [Frame(f.depth, f.normals, m @ f.pose, f.intrinsics, f.color_source) for f in fs.frames]
            cloud = ScanCloud(fs.cloud.points @ rot.T, fs.cloud.normals @ rot.T, fs.cloud.colors)
        else:
            frames = [Frame(f.depth, TurnedNormals(f.normals, rot), m @ f.pose, f.intrinsics, f.color_source) for f in fs.frames]  # turned where read
            cloud = None
        return replace(fs, frames=frames, cloud=cloud)

    def describe(self) -> dict:
        """What the JSON and the report state about the frame."""
        return {
            "up": self.up, "method": self.method,
            "ground": None if self.ground is None else {"normal": self.ground.normal, "offset_m": self.ground.offset, "inliers": self.ground.inliers},
        }


def _heading_rotation(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Rotation whose rows are the level X (``forward`` made horizontal), Y and Z (= ``up``) axes."""
    up = up / np.linalg.norm(up)
    x = forward - (forward @ up) * up
    if np.linalg.norm(x) < 1e-6:  # looking straight down or up: any horizontal heading
        x = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(up, x), up])


def _fit_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane ``(unit normal, offset)`` through ``points`` ``(N, 3)``."""
    c = points.mean(axis=0)
    n = np.linalg.svd(points - c, full_matrices=False)[2][2]
    return n, float(n @ c)


def _planes(points: np.ndarray, threshold: float, count: int = 3, seed: int = 0, iterations: int = 256) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """Up to ``count`` planes found in turn by RANSAC: ``(normal, offset, inlier mask)``.

    The hypotheses are drawn from a generator seeded with ``seed``, so the same points give the
    same planes; each winner is refined by least squares on its inliers. (Open3D's
    ``segment_plane`` does the same job, but importing Open3D costs a ``next`` call about a second.)
    """
    rng = np.random.default_rng(seed)
    left = np.arange(len(points))
    out = []
    for _ in range(count):
        if len(left) < 50:
            break
        p = points[left]
        tri = p[rng.integers(0, len(p), size=(iterations, 3))]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-12
        n, tri = n[ok] / norm[ok, None], tri[ok]
        if not len(n):
            break
        support = (np.abs(p @ n.T - np.einsum("kj,kj->k", n, tri[:, 0])) <= threshold).sum(axis=0)
        best = int(np.argmax(support))
        inl = np.abs(p @ n[best] - n[best] @ tri[best, 0]) <= threshold
        normal, offset = _fit_plane(p[inl])
        inl = np.abs(p @ normal - offset) <= threshold
        mask = np.zeros(len(points), dtype=bool)
        mask[left[inl]] = True
        out.append((normal, offset, mask))
        left = left[~inl]
    return out


def surface_samples(fs: FrameSet, stride: int = 4, normals: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """``(N, 3), (N, 3) float64`` points and normals of every ``stride``-th pixel row and column of
    each frame (of a partial scan's cloud: every ``stride**2``-th point); ``normals`` False: the
    points alone (None for the normals)."""
    if fs.cloud is not None:
        return fs.cloud.points[:: stride * stride], fs.cloud.normals[:: stride * stride] if normals else None
    pts, nrm = [], []
    for f in fs.frames:
        p, pix = backproject(f.depth, f.pose, f.intrinsics, stride)
        pts.append(p)
        if normals:
            nrm.append(f.normals[pix[:, 1], pix[:, 0]].astype(np.float64))
    return np.concatenate(pts), np.concatenate(nrm) if normals else None


def _level_planes(points: np.ndarray, normals: np.ndarray, up: np.ndarray) -> list[Plane]:
    """Planes within :data:`PLANE_MAX_ANGLE_DEG` of ``up`` holding enough of the near-horizontal
    samples, largest first, normals turned to agree with ``up``."""
    if len(points) < 50:
        return []
    cos_max = np.cos(np.radians(PLANE_MAX_ANGLE_DEG))
    flat = np.flatnonzero(np.abs(normals @ up) >= cos_max)
    if len(flat) < 50:
        return []
    flat = flat[np.linspace(0, len(flat) - 1, min(len(flat), MAX_PLANE_SAMPLES)).astype(np.int64)]
    lo, hi = bounds(points)
    threshold = max(float(np.linalg.norm(hi - lo)) / 300.0, 1e-4)
    out = []
    for n, off, mask in _planes(points[flat], threshold):
        if abs(n @ up) >= cos_max and mask.sum() >= MIN_PLANE_SHARE * len(flat):
            s = 1.0 if n @ up > 0 else -1.0
            out.append(Plane(s * n, s * off, int(mask.sum())))
    return sorted(out, key=lambda p: -p.inliers)


def _ground(planes: list[Plane], up: np.ndarray, cameras: np.ndarray) -> Plane | None:
    """The lowest plane parallel to ``up`` (within 5 degrees) with every camera above it: the floor, not a table top."""
    below = [p for p in planes if p.normal @ up >= np.cos(np.radians(5.0)) and np.all(p.height(cameras) > 0)]
    return min(below, key=lambda p: p.offset) if below else None


def estimate_up(fs: FrameSet) -> WorldFrame:
    """The up vector of a capture from its cameras and floor (module docstring)."""
    down = np.mean([f.pose[:3, 1] for f in fs.frames], axis=0)
    agreement = float(np.linalg.norm(down))
    if agreement < 1e-6:
        raise InputError("--up auto: the cameras' image-down axes cancel out, so up cannot be estimated; give --up x|-x|y|-y|z|-z")
    cam_up = -down / agreement
    points, normals = surface_samples(fs)
    planes = _level_planes(points, normals, cam_up)
    notes = []
    if planes:
        up, method = planes[0].normal, "cameras + floor plane"  # the largest level plane gives gravity
        tilt = float(np.degrees(np.arccos(np.clip(up @ cam_up, -1.0, 1.0))))
        notes.append(f"up from the cameras, refined by a plane of {planes[0].inliers} surface samples ({tilt:.1f} deg from the cameras' estimate)")
    else:
        if len(fs) < 2 or agreement < MIN_CAMERA_AGREEMENT:
            why = "one frame" if len(fs) < 2 else f"the cameras' down axes disagree (agreement {agreement:.2f})"
            raise InputError(f"--up auto: no floor or ground plane found and {why}; give --up x|-x|y|-y|z|-z")
        up, method = cam_up, "cameras"
        notes.append(f"up from the cameras alone (no floor plane found; agreement {agreement:.2f}): check it, or give --up")
    up = snap_up(up, fs.frames[0].pose[:3, :3])
    rot = _heading_rotation(up, fs.frames[0].pose[:3, 2])
    return WorldFrame(up, rot, method, _ground(planes, up, fs.positions), notes)


def snap_up(up: np.ndarray, camera: np.ndarray, step_deg: float = UP_STEP_DEG) -> np.ndarray:
    """``(3,) float64`` unit ``up`` rounded to ``step_deg`` in the frame of ``camera`` ``(3, 3)``
    (a camera-to-world rotation): seen from the camera's axis nearest to it, its tilt towards
    each of the two other axes is rounded to a multiple of the step. The rounding turns with the
    camera, so the same capture in another world frame gives the same rounded vector, turned."""
    local = camera.T @ np.asarray(up, dtype=np.float64)
    axis = int(np.argmax(np.abs(local)))
    other = [a for a in range(3) if a != axis]
    d = abs(local[axis])
    step = np.radians(step_deg)
    out = np.zeros(3)
    out[axis] = np.sign(local[axis])
    for a in other:
        out[a] = np.tan(np.round(np.arctan2(local[a], d) / step) * step)
    out = camera @ out
    return out / np.linalg.norm(out)


def world_frame(fs: FrameSet, up: str) -> WorldFrame:
    """The world frame of ``fs`` for ``--up up`` (one of :data:`UP_CHOICES`)."""
    if up == "auto":
        return estimate_up(fs)
    if up not in _AXES:
        raise InputError(f"unknown --up '{up}'; choose one of: {', '.join(UP_CHOICES)}")
    rot = _AXES[up]
    axis = rot[2].copy()
    points, normals = surface_samples(fs)
    return WorldFrame(axis, rot.copy(), "given", _ground(_level_planes(points, normals, axis), axis, fs.positions))
