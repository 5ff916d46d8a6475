"""Candidate views: hemispherical shells of look-at cameras around the object."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Intrinsics, check_pose, look_at
from .errors import InputError
from .io import read_json

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


@dataclass(frozen=True)
class ShellConfig:
    """How the default candidate set is laid out."""

    count: int = 120
    """Total number of candidates, split as evenly as possible over the shells."""
    shells: int = 3
    """Number of concentric hemispherical shells."""
    radii: tuple[float, ...] = (1.5, 2.0, 2.5)
    """Shell radii as multiples of the bounding-sphere radius (one per shell; if fewer are
    given than shells, the radii are spread evenly between the first and the last)."""
    min_elevation_deg: float = 10.0
    """Lowest elevation above the horizontal plane through the object centre, degrees."""
    max_elevation_deg: float = 80.0
    """Highest elevation, degrees (below 90 so that no camera looks straight down)."""

    def radii_for_shells(self) -> np.ndarray:
        r = np.asarray(self.radii, dtype=np.float64)
        if len(r) == self.shells:
            return r
        if len(r) == 0:
            raise InputError("no shell radii given; give e.g. --radii 1.5,2.0,2.5")
        if self.shells == 1:
            return r[:1]
        return np.linspace(r[0], r[-1], self.shells)


@dataclass
class CandidateSet:
    """A fixed set of candidate camera poses that a plan chooses from."""

    poses: np.ndarray
    """(C, 4, 4) float64 camera-to-world matrices (OpenCV axes)."""
    intrinsics: Intrinsics
    """Sensor intrinsics shared by every candidate."""
    targets: np.ndarray
    """(C, 3) float64 look-at point of each candidate, metres."""
    shell: np.ndarray = field(default=None)  # type: ignore[assignment]
    """(C,) int64 index of the shell each candidate lies on (-1 for user-given poses)."""

    def __post_init__(self) -> None:
        self.poses = np.asarray(self.poses, dtype=np.float64)
        self.targets = np.asarray(self.targets, dtype=np.float64)
        if self.shell is None:
            self.shell = np.full(len(self.poses), -1, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def positions(self) -> np.ndarray:
        """(C, 3) float64 camera centres in the world, metres."""
        return self.poses[:, :3, 3]


def fibonacci_band(n: int, min_elev_deg: float, max_elev_deg: float, phase: float = 0.0) -> np.ndarray:
    """``n`` evenly spread unit directions in an elevation band of the upper hemisphere.

    Points are equal-area spaced: heights uniform in ``sin(elevation)``, azimuths stepped by the
    golden angle (a Fibonacci lattice restricted to the band).

    Returns
    -------
    dirs : (n, 3) float64
        Unit vectors, ``z = sin(elevation)``.
    """
    lo, hi = math.sin(math.radians(min_elev_deg)), math.sin(math.radians(max_elev_deg))
    k = np.arange(n, dtype=np.float64)
    z = hi - (k + 0.5) / n * (hi - lo)
    az = phase + k * GOLDEN_ANGLE
    rho = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([rho * np.cos(az), rho * np.sin(az), z], axis=1)


def hemisphere_shells(
    center: np.ndarray, radius: float, intrinsics: Intrinsics, config: ShellConfig = ShellConfig()
) -> CandidateSet:
    """Candidates on ``config.shells`` hemispherical shells about ``center``, all looking at it.

    Parameters
    ----------
    center : (3,) float
        The object's centre (the look-at point and the shells' centre), metres.
    radius : float
        The object's bounding-sphere radius, metres; shell radii are multiples of it.
    intrinsics : Intrinsics
        The sensor every candidate shares.
    config : ShellConfig
        Number of candidates and shells, the radii and the elevation band.

    Returns
    -------
    CandidateSet
        ``config.count`` candidates: poses ``(C, 4, 4) float64`` camera-to-world (OpenCV axes),
        positions and look-at targets ``(C, 3) float64``, metres.
    """
    if config.shells < 1 or config.count < config.shells:
        raise InputError(
            f"{config.count} candidates on {config.shells} shells is impossible; "
            "give at least one candidate per shell"
        )
    if not 0.0 <= config.min_elevation_deg < config.max_elevation_deg < 90.0:
        raise InputError(
            f"elevation range {config.min_elevation_deg}..{config.max_elevation_deg} deg is invalid; "
            "give 0 <= min < max < 90"
        )
    radii = config.radii_for_shells()
    if np.any(radii <= 1.0):
        raise InputError(f"shell radii {radii.tolist()} must exceed 1 bounding-sphere radius, e.g. 1.5,2.0,2.5")
    center = np.asarray(center, dtype=np.float64)
    per_shell = np.full(config.shells, config.count // config.shells)
    per_shell[: config.count % config.shells] += 1
    poses, targets, shell = [], [], []
    for s, (n, r) in enumerate(zip(per_shell, radii)):
        # Each shell's lattice is turned by a different phase so the shells interleave.
        dirs = fibonacci_band(int(n), config.min_elevation_deg, config.max_elevation_deg, phase=s * 2.0 * math.pi / (config.shells * 1.618))
        for d in dirs:
            poses.append(look_at(center + r * radius * d, center))
            targets.append(center)
            shell.append(s)
    return CandidateSet(np.stack(poses), intrinsics, np.stack(targets), np.asarray(shell, dtype=np.int64))


def load_candidates(path, intrinsics: Intrinsics, center: np.ndarray) -> CandidateSet:
    """Candidates from a JSON file: a ``poses.json`` document or a list of its ``views`` entries.

    Each entry needs ``camera_to_world`` (4x4, OpenCV axes); ``look_at`` is optional (default: the
    point on the optical axis nearest to ``center``). Entries may carry ``intrinsics``; if they do,
    all must agree and they replace ``intrinsics``.
    """
    path = Path(path)
    doc = read_json(path, "candidates file", "a poses.json or a list of poses")
    entries = doc.get("views") if isinstance(doc, dict) else doc
    if not isinstance(entries, list) or not entries:
        raise InputError(f"candidates file '{path}' holds no poses; give a poses.json or a JSON list of {{\"camera_to_world\": ...}}")
    poses, targets, intr = [], [], []
    for i, e in enumerate(entries):
        if not isinstance(e, dict) or "camera_to_world" not in e:
            raise InputError(f"candidates file '{path}': entry {i} has no 'camera_to_world'; give a 4x4 matrix per view")
        try:
            pose = check_pose(np.asarray(e["camera_to_world"], dtype=np.float64), f"'{path}' entry {i} camera_to_world")
        except (TypeError, ValueError):
            raise InputError(f"candidates file '{path}': entry {i} camera_to_world is not a 4x4 matrix of numbers") from None
        poses.append(pose)
        if e.get("look_at") is not None:
            targets.append(np.asarray(e["look_at"], dtype=np.float64).reshape(3))
        else:
            fwd = pose[:3, 2]
            targets.append(pose[:3, 3] + fwd * max(float((np.asarray(center) - pose[:3, 3]) @ fwd), 1e-3))
        if e.get("intrinsics") is not None:
            intr.append(Intrinsics.from_dict(e["intrinsics"]))
    if intr:
        if len(intr) != len(entries) or any(k != intr[0] for k in intr):
            raise InputError(f"candidates file '{path}': entries disagree on intrinsics; give the same intrinsics for all or none")
        intrinsics = intr[0]
    return CandidateSet(np.stack(poses), intrinsics, np.stack(targets))


def load_pose(path) -> np.ndarray:
    """One ``(4, 4) float64`` camera-to-world pose (OpenCV axes) from a JSON file.

    Accepted: ``{"camera_to_world": 4x4}``, the JSON ``nbvplan next --json`` prints (its
    ``next`` view), ``{"position": [x, y, z], "look_at": [x, y, z]}``, or a bare 4x4 list.
    """
    path = Path(path)
    doc = read_json(path, "pose file", '{"camera_to_world": 4x4}')
    if isinstance(doc, dict) and "next" in doc and "frames" in doc:
        if doc["next"] is None:
            raise InputError(f"pose file '{path}' has no next view (the survey is done: {doc.get('stop_reason')}); stop capturing")
        doc = doc["next"]
    try:
        if isinstance(doc, dict) and "camera_to_world" in doc:
            return check_pose(np.asarray(doc["camera_to_world"], dtype=np.float64), f"'{path}' camera_to_world")
        if isinstance(doc, dict) and "position" in doc and "look_at" in doc:
            return look_at(np.asarray(doc["position"], dtype=np.float64).reshape(3), np.asarray(doc["look_at"], dtype=np.float64).reshape(3))
        if isinstance(doc, list):
            return check_pose(np.asarray(doc, dtype=np.float64), f"'{path}'")
    except (TypeError, ValueError):
        raise InputError(f"pose file '{path}' holds values that are not numbers; give a 4x4 matrix of numbers") from None
    raise InputError(f"pose file '{path}' has no pose; give {{\"camera_to_world\": 4x4}} or {{\"position\": ..., \"look_at\": ...}}")


@dataclass(frozen=True)
class FreeSpaceConfig:
    """How candidates in free space are laid out (interiors; ``--scene interior``)."""

    positions: int = 7
    """Camera positions, spread by farthest-point sampling over the allowed space."""
    yaws: int = 8
    """View directions per position and pitch, evenly spaced in azimuth."""
    pitches_deg: tuple[float, ...] = (-25.0, 15.0)
    """Pitches of the view directions, degrees (negative: down); every yaw has each of them."""
    standoff_m: float = 0.6
    """Least distance of a position from any surface (and, from recorded frames, from space not
    known to be free), metres."""
    layer_m: float = 0.5
    """Thickness of the horizontal layer the positions are spread over, metres: about the flight
    height (the cameras' height when there are captures, else the middle of the free space), so
    that moving between them needs no climb through space no view has seen."""


def farthest_points(points: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Indices ``(min(count, N),) int64`` of ``count`` points of ``points (N, 3)`` spread by
    farthest-point sampling from a seeded first point (deterministic)."""
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    first = int(np.random.default_rng(seed).integers(n))
    chosen = [first]
    d = np.linalg.norm(points - points[first], axis=1)
    for _ in range(min(count, n) - 1):
        nxt = int(np.argmax(d))
        chosen.append(nxt)
        d = np.minimum(d, np.linalg.norm(points - points[nxt], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def free_space_candidates(
    allowed: np.ndarray, intrinsics: Intrinsics, config: FreeSpaceConfig = FreeSpaceConfig(), seed: int = 0,
    height: float | None = None,
) -> CandidateSet:
    """Candidates at positions spread over ``allowed`` space, each looking several ways.

    Parameters
    ----------
    allowed : (N, 3) float
        Points a camera may stand at (free space with the standoff), metres.
    intrinsics : Intrinsics
        The sensor every candidate shares.
    config : FreeSpaceConfig
        Positions, yaw steps and pitches.
    seed : int
        Picks the first position of the farthest-point sampling.
    height : float, optional
        Flight height, metres: the positions lie within half ``config.layer_m`` of the allowed
        height nearest to it (default: the median height of ``allowed``).

    Returns
    -------
    CandidateSet
        ``positions * yaws * len(pitches_deg)`` candidates (fewer positions if ``allowed`` has fewer points); the
        look-at target of each is 1 m along its view direction; ``shell`` is the position's index.
    """
    allowed = np.asarray(allowed, dtype=np.float64).reshape(-1, 3)
    if len(allowed) == 0:
        raise InputError("no free space to place candidates in; give a smaller --clearance, or --scene object")
    if config.positions < 1 or config.yaws < 1 or not config.pitches_deg:
        raise InputError("free-space candidates need at least one position, one yaw and one pitch")
    z = allowed[:, 2]
    level = float(np.median(z)) if height is None else float(z[np.argmin(np.abs(z - height))])
    layer = allowed[np.abs(z - level) <= 0.5 * config.layer_m]
    picks = layer[farthest_points(layer, config.positions, seed)]
    poses, targets, group = [], [], []
    for p_i, p in enumerate(picks):
        for k in range(config.yaws * len(config.pitches_deg)):
            yaw = 2.0 * math.pi * (k // len(config.pitches_deg)) / config.yaws
            pitch = math.radians(config.pitches_deg[k % len(config.pitches_deg)])
            d = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
            poses.append(look_at(p, p + d))
            targets.append(p + d)
            group.append(p_i)
    return CandidateSet(np.stack(poses), intrinsics, np.stack(targets), np.asarray(group, dtype=np.int64))


EXPLORATION_SHELL = -2
"""``CandidateSet.shell`` of the candidates placed in known-free space (:func:`exploration_candidates`)."""


@dataclass(frozen=True)
class ExplorationConfig:
    """How candidates in the space the depth has shown free are laid out (``--fly known-free``,
    outside; positions and frontier points within the ball the shells span about the object: the
    known-free space a drone's depth carves over the ground reaches far beyond the survey)."""

    positions: int = 24
    """Camera positions, spread by farthest-point sampling over the known-free space with the clearance."""
    frontier_views: int = 2
    """Views per position towards the nearest points of the frontier (free space next to unknown)."""
    frontier_points: int = 48
    """Frontier points the views may look at, spread by farthest-point sampling."""


def exploration_candidates(
    allowed: np.ndarray, frontier: np.ndarray, target: np.ndarray, intrinsics: Intrinsics,
    config: ExplorationConfig = ExplorationConfig(), seed: int = 0,
) -> CandidateSet:
    """Candidates standing in known-free space, each looking at the object and towards the frontier
    (a receding-horizon exploration step: the views that push the known-free space outwards).

    Parameters
    ----------
    allowed : (N, 3) float
        Points a camera may stand at (known-free, with the clearance), metres.
    frontier : (M, 3) float
        Centres of free voxels next to unknown space, metres (may be empty).
    target : (3,) float
        The object of interest's centre: every position has one view of it.
    intrinsics : Intrinsics
        The sensor every candidate shares.
    config : ExplorationConfig
        Positions and views.
    seed : int
        Picks the first position of the farthest-point sampling.

    Returns
    -------
    CandidateSet
        Up to ``positions * (1 + frontier_views)`` candidates (none where ``allowed`` is empty);
        ``shell`` is :data:`EXPLORATION_SHELL`; the look-at target of a frontier view is its frontier point.
    """
    allowed = np.asarray(allowed, dtype=np.float64).reshape(-1, 3)
    frontier = np.asarray(frontier, dtype=np.float64).reshape(-1, 3)
    target = np.asarray(target, dtype=np.float64).reshape(3)
    picks = allowed[farthest_points(allowed, config.positions, seed)]
    marks = frontier[farthest_points(frontier, config.frontier_points, seed)]
    poses, targets = [], []
    for p in picks:
        looks = [target] if np.linalg.norm(target - p) > 1e-6 else []
        if len(marks) and config.frontier_views > 0:
            d = np.linalg.norm(marks - p, axis=1)
            far = np.flatnonzero(d > 1e-6)
            looks += [marks[i] for i in far[np.argsort(d[far], kind="stable")[: config.frontier_views]]]
        for t in looks:
            poses.append(look_at(p, t))
            targets.append(t)
    if not poses:
        return CandidateSet(np.zeros((0, 4, 4)), intrinsics, np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    return CandidateSet(np.stack(poses), intrinsics, np.stack(targets), np.full(len(poses), EXPLORATION_SHELL, dtype=np.int64))


def joined(a: CandidateSet, b: CandidateSet) -> CandidateSet:
    """The candidates of ``a`` then those of ``b`` (the same intrinsics)."""
    return CandidateSet(np.concatenate([a.poses, b.poses]), a.intrinsics, np.concatenate([a.targets, b.targets]), np.concatenate([a.shell, b.shell]))
