"""The world frame of a recorded capture: which way is up, the level frame nbvplan plans in, and the ground.

Recorded poses live in whatever world frame the recorder chose: SLAM and odometry use the first
camera's (y down, tilted as that camera was held), phones their own. nbvplan plans in a *level*
frame, Z up (its one convention), and writes every output pose back in the input's frame.

``--up`` names the input's up axis (``x``, ``-x``, ``y``, ``-y``, ``z``, ``-z``: a fixed turn of
that axis onto +Z, the same as ``plan --up y`` for ``y``) or ``auto``, which estimates it:

1. **Image rows.** Gimbals and people hold cameras with little roll, so each camera's image x axis
   (OpenCV: right) is horizontal, and up is the direction orthogonal to all of them (least
   squares, :func:`up_from_rows`), however far the cameras are pitched. Its uncertainty (one
   standard deviation) follows from how far apart the cameras face and their roll: the measured
   spread with 3 cameras or more, else :data:`ROLL_SIGMA_DEG` assumed.
2. **Ground.** Among surface samples whose normals lie within three standard deviations of that
   estimate (at least :data:`PLANE_MIN_WINDOW_DEG`), RANSAC (seeded: the same capture gives the
   same plane) finds the level planes; the lowest large one with every camera above it is the
   ground or floor, and its normal is the up vector. The angle between the two cues is reported.
3. **Image-down axes**, only where the rows do not determine up (one camera, or all facing one
   way: an uncertainty over :data:`UP_MAX_SIGMA_DEG`): their mean points roughly down (off by the
   cameras' pitch), and a ground plane within :data:`PLANE_MAX_ANGLE_DEG` of it or of the rows'
   weak estimate that leaves every camera's roll within :data:`ROLL_MAX_DEG` gives up; without
   one, ``--up`` is asked for.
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
"""A plane must hold this share of all the surface samples to be a floor or the ground (a few
low wall tops and steps are not)."""
MAX_PLANE_SAMPLES = 8000
"""RANSAC runs on at most this many near-horizontal surface samples (evenly picked)."""
ROLL_SIGMA_DEG = 0.5
"""The roll the image-rows estimate assumes, degrees (one standard deviation: a gimbal, or a camera
held level), where fewer than 3 cameras leave none to measure; with more, the measured spread where larger."""
ROLL_MAX_DEG = 10.0
"""Where the image rows do not determine up, a ground plane is taken only if it leaves every
camera's roll within this (or three times the measured roll spread, where larger): a hand-held
camera's roll (the real room of docs/real-captures.md: 5 to 9 degrees), not a sideways roof's."""
UP_MAX_SIGMA_DEG = 10.0
"""Past this uncertainty (one standard deviation, degrees) the image rows do not determine up: the
image-down axes and a ground plane must, or ``--up`` is asked for."""
UP_WARN_SIGMA_DEG = 5.0
"""Without a ground plane, an uncertainty past this is stated as a warning."""
PLANE_MIN_WINDOW_DEG = 5.0
"""A ground plane is looked for within three standard deviations of the image rows' estimate, and at least this."""
MAX_BELOW_SHARE = 0.02
"""A ground or floor plane has at most this share of the surface samples below it."""
CUE_MAX_CHI2 = 9.0
"""A plane is the ground only where its normal lies within 3 standard deviations (squared
Mahalanobis distance, both cues' uncertainties) of the image rows' estimate: a roof is not."""
PLANE_SIGMA_DEG = 1.0
"""The uncertainty stated for up from a ground plane, degrees (a plane fitted to thousands of samples; the ground's own slope dominates)."""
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
    """How ``up`` was found: ``given``, ``image rows``, ``image rows + ground plane``, ``ground plane`` or ``level plane``."""
    ground: Plane | None = None
    """The ground or floor plane below the cameras (input frame), when one was found."""
    notes: list[str] = field(default_factory=list)
    uncertainty: dict | None = None
    """``--up auto``: ``sigma_deg`` (one standard deviation of the estimate's error, degrees),
    ``rows_sigma_deg`` (of the image rows alone), ``roll_assumed_deg``, ``roll_spread_deg`` (None
    below 3 cameras) and ``cue_angle_deg`` (between the rows' or image-down estimate and the ground
    plane; None without a plane)."""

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
            "up": self.up, "method": self.method, "uncertainty": self.uncertainty,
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


def _level_planes(points: np.ndarray, normals: np.ndarray, up: np.ndarray, window_deg: float = PLANE_MAX_ANGLE_DEG) -> list[Plane]:
    """Planes within ``window_deg`` of ``up`` holding enough of the samples whose normals lie
    within it, largest first, normals turned to agree with ``up``."""
    if len(points) < 50:
        return []
    cos_max = np.cos(np.radians(window_deg))
    flat = np.flatnonzero(np.abs(normals @ up) >= cos_max)
    if len(flat) < 50:
        return []
    share = len(flat) / min(len(flat), MAX_PLANE_SAMPLES)  # samples each picked one stands for
    flat = flat[np.linspace(0, len(flat) - 1, min(len(flat), MAX_PLANE_SAMPLES)).astype(np.int64)]
    lo, hi = bounds(points)
    threshold = max(float(np.linalg.norm(hi - lo)) / 300.0, 1e-4)
    out = []
    for n, off, mask in _planes(points[flat], threshold):
        if abs(n @ up) >= cos_max and mask.sum() * share >= MIN_PLANE_SHARE * len(points):
            s = 1.0 if n @ up > 0 else -1.0
            out.append(Plane(s * n, s * off, int(round(mask.sum() * share))))
    return sorted(out, key=lambda p: -p.inliers)


def _ground(planes: list[Plane], up: np.ndarray, cameras: np.ndarray, points: np.ndarray, window_deg: float = 5.0) -> Plane | None:
    """The lowest plane within ``window_deg`` of ``up`` with every camera above it and at most
    :data:`MAX_BELOW_SHARE` of the surface samples ``points`` ``(N, 3)`` below it: the ground or
    floor, not a table top or a flat roof (among planes as large as a tenth of the largest)."""
    lo, hi = bounds(points) if len(points) else (np.zeros(3), np.ones(3))
    tol = max(float(np.linalg.norm(hi - lo)) / 100.0, 1e-3)
    below = [p for p in planes if p.normal @ up >= np.cos(np.radians(window_deg)) and np.all(p.height(cameras) > 0)
             and np.mean(p.height(points) < -tol) <= MAX_BELOW_SHARE]
    if not below:
        return None
    big = max(p.inliers for p in below)
    return min((p for p in below if p.inliers >= 0.1 * big), key=lambda p: p.offset)


@dataclass(frozen=True)
class RowsEstimate:
    """Up from the horizontality of the cameras' image rows (:func:`up_from_rows`)."""

    up: np.ndarray | None
    """(3,) float64 unit up vector, input frame (None: one camera, no estimate)."""
    sigma_deg: float
    """One standard deviation of its error, degrees, for the roll :attr:`roll_deg` (inf: not determined)."""
    roll_deg: float
    """The camera roll the uncertainty assumes, degrees: the 95 % upper bound of the roll that the
    measured spread allows (3 cameras or more), at least :data:`ROLL_SIGMA_DEG`."""
    roll_spread_deg: float | None
    """RMS roll of the cameras about the estimate, degrees (None: fewer than 3 cameras, no spread to measure)."""
    basis: np.ndarray | None = None
    """(2, 3) float64 unit directions orthogonal to ``up`` and each other: the weak one first."""
    variance: np.ndarray | None = None
    """(2,) float64 variance of the estimate's tilt along each ``basis`` direction, rad^2."""


def up_from_rows(rotations: np.ndarray) -> RowsEstimate:
    """Up as the direction orthogonal to every camera's image x axis (least squares).

    A camera without roll holds its image rows level, so its x axis (OpenCV: image right) is
    horizontal and up is orthogonal to it. With several cameras facing different ways, up is the
    eigenvector of ``sum x x^T`` with the smallest eigenvalue. Its error, for independent rolls of
    standard deviation ``s``, is about ``s * sqrt(1 / l1 + 1 / l2)`` (the other two eigenvalues):
    small when the cameras face directions far apart, unbounded as they face one way.

    Parameters
    ----------
    rotations : (N, 3, 3) float
        Camera-to-world rotations (OpenCV axes).
    """
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    x = rotations[:, :, 0]
    if len(x) < 2:
        return RowsEstimate(None, float("inf"), ROLL_SIGMA_DEG, None)
    w, v = np.linalg.eigh(x.T @ x)
    up = v[:, 0]
    image_up = -rotations[:, :, 1].sum(axis=0)
    s = up @ image_up
    if abs(s) < 1e-9:  # image rows give no sign (cameras looking straight down): they look down
        s = -(up @ rotations[:, :, 2].sum(axis=0))
    up = up if s >= 0 else -up
    roll = np.degrees(np.arcsin(np.clip(x @ up, -1.0, 1.0)))
    spread, roll_sigma = None, ROLL_SIGMA_DEG
    if len(x) >= 3:
        from scipy.special import gammaincinv  # deferred: only --up auto needs it

        dof = len(x) - 2
        spread = float(np.sqrt((roll**2).sum() / dof))
        # a few residuals say little of the roll: its 95 % upper bound (chi-square, `dof` degrees of freedom)
        roll_sigma = max(ROLL_SIGMA_DEG, spread * float(np.sqrt(dof / (2.0 * gammaincinv(0.5 * dof, 0.05)))))
    if w[1] <= 1e-12:
        return RowsEstimate(up, float("inf"), roll_sigma, spread)
    variance = np.radians(roll_sigma) ** 2 / w[1:]
    sigma = float(np.degrees(np.sqrt(variance.sum())))
    return RowsEstimate(up, sigma, roll_sigma, spread, v[:, 1:].T.copy(), variance)


def _fused(rows: RowsEstimate, normal: np.ndarray) -> tuple[np.ndarray, float, float]:
    """A plane's ``normal`` (3,) and the rows' estimate combined, each by its uncertainty (the rows'
    along their two directions, the plane's :data:`PLANE_SIGMA_DEG` in any): the fused unit up
    ``(3,)``, its standard deviation (degrees) and the squared Mahalanobis distance between the two cues."""
    t = rows.basis @ normal / max(float(rows.up @ normal), 1e-9)  # the plane's tilt from the rows' up, rad
    plane_var = np.radians(PLANE_SIGMA_DEG) ** 2
    chi2 = float(np.sum(t**2 / (rows.variance + plane_var)))
    gain = rows.variance / (rows.variance + plane_var)  # per direction: how far to go towards the plane
    up = rows.up + (gain * t) @ rows.basis
    sigma = float(np.degrees(np.sqrt(np.sum(rows.variance * plane_var / (rows.variance + plane_var)))))
    return up / np.linalg.norm(up), sigma, chi2


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0))))


def estimate_up(fs: FrameSet) -> WorldFrame:
    """The up vector of a capture from its cameras' image rows and its ground (module docstring)."""
    rot = np.stack([f.pose[:3, :3] for f in fs.frames])
    rows = up_from_rows(rot)
    points, normals = surface_samples(fs)
    notes: list[str] = []
    if rows.up is not None and rows.sigma_deg <= UP_MAX_SIGMA_DEG:  # the image rows determine up
        window = float(np.clip(3.0 * np.hypot(rows.sigma_deg, PLANE_SIGMA_DEG), PLANE_MIN_WINDOW_DEG, PLANE_MAX_ANGLE_DEG))
        planes = _level_planes(points, normals, rows.up, window)
        agree = [p for p in planes if _fused(rows, p.normal)[2] <= CUE_MAX_CHI2]
        ground = _ground(agree, rows.up, fs.positions, points, window)
        cues = _cues(rows)
        if ground is not None:
            up, uncertainty, chi2 = _fused(rows, ground.normal)
            method, cue_angle = "image rows + ground plane", _angle_deg(ground.normal, rows.up)
            notes.append(f"up from the cameras' image rows ({cues}) and a ground plane of {ground.inliers} surface samples "
                         f"{cue_angle:.1f} deg from them (within {np.sqrt(chi2):.1f} standard deviations): uncertainty {uncertainty:.1f} deg")
        else:
            up, method, uncertainty, cue_angle = rows.up, "image rows", rows.sigma_deg, None
            other = "" if not planes else (f"; the level planes seen, the largest {_angle_deg(planes[0].normal, rows.up):.1f} deg from it, "
                                           f"lean past {np.sqrt(CUE_MAX_CHI2):g} standard deviations or have surfaces or cameras below them")
            notes.append(f"up from the cameras' image rows alone ({cues}; no ground plane agrees with it{other})"
                         + (": check it, or give --up" if rows.sigma_deg > UP_WARN_SIGMA_DEG else ""))
    else:  # one camera, or all facing one way: the image-down axes, refined by a plane consistent with the rows
        down = np.mean(rot[:, :, 1], axis=0)
        agreement = float(np.linalg.norm(down))
        if agreement < 1e-6:
            raise InputError("--up auto: the cameras' image-down axes cancel out, so up cannot be estimated; give --up x|-x|y|-y|z|-z")
        cam_up = -down / agreement
        centres = [cam_up] if rows.up is None else [rows.up, cam_up]  # weak rows still point near up
        roll_max = max(ROLL_MAX_DEG, 3.0 * (rows.roll_spread_deg or 0.0))
        planes = [p for c in centres for p in _level_planes(points, normals, c, PLANE_MAX_ANGLE_DEG) if _rolls_ok(p.normal, rot, roll_max)]
        ground = _ground(planes, planes[0].normal if planes else cam_up, fs.positions, points, 2.0 * PLANE_MAX_ANGLE_DEG)
        # Gravity from the largest such plane with every camera above it: the ground, or a table top or
        # bed where little floor is in view (level too); only the ground (few samples below it) is the ground.
        level = [p for p in planes if np.all(p.height(fs.positions) > 0)]
        why = "one frame" if len(fs) < 2 else f"uncertainty {rows.sigma_deg:.0f} deg, over {UP_MAX_SIGMA_DEG:g}: the cameras face one way or roll"
        if not level:
            raise InputError(f"--up auto: the image rows of the cameras do not determine up ({why}) and no level plane within "
                             f"{PLANE_MAX_ANGLE_DEG:g} deg of them or of their image-down axes is seen below the cameras; give --up x|-x|y|-y|z|-z")
        plane = ground if ground is not None else max(level, key=lambda p: p.inliers)
        up, method = plane.normal, "ground plane" if plane is ground else "level plane"
        cue_angle = _angle_deg(up, cam_up)
        uncertainty = PLANE_SIGMA_DEG
        notes.append(f"up from a {method} of {plane.inliers} surface samples, {cue_angle:.1f} deg from the cameras' image-down axes, "
                     f"{_angle_deg(up, rows.up) if rows.up is not None else float('nan'):.1f} deg from their image rows "
                     f"(the image rows alone do not determine up: {why})")
    up = snap_up(up, fs.frames[0].pose[:3, :3])
    turn = _heading_rotation(up, fs.frames[0].pose[:3, 2])
    uncertainty_doc = {"sigma_deg": uncertainty, "rows_sigma_deg": rows.sigma_deg, "roll_assumed_deg": rows.roll_deg,
                       "roll_spread_deg": rows.roll_spread_deg, "cue_angle_deg": cue_angle}
    return WorldFrame(up, turn, method, ground, notes, uncertainty_doc)


def _cues(rows: RowsEstimate) -> str:
    """How sure the image rows are, in words."""
    spread = (f"roll spread {rows.roll_spread_deg:.1f} deg" if rows.roll_spread_deg is not None
              else f"roll {ROLL_SIGMA_DEG:g} deg assumed: too few cameras to measure it")
    return f"uncertainty {rows.sigma_deg:.1f} deg, {spread}"


def _rolls_ok(normal: np.ndarray, rotations: np.ndarray, max_deg: float) -> bool:
    """Whether ``normal`` as up leaves every camera's roll within ``max_deg``."""
    return bool(np.all(np.abs(rotations[:, :, 0] @ normal) <= np.sin(np.radians(max_deg))))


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
    return WorldFrame(axis, rot.copy(), "given", _ground(_level_planes(points, normals, axis), axis, fs.positions, points))
