"""Ground truth for the metrics: a dense sampling of the mesh surface that can be seen from above."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .candidates import fibonacci_band
from .capture.simulated import SimulatedSensor
from .neighbours import PointIndex, QuerySet

GTMode = Literal["visible", "surface"]
Accuracy = Literal["samples", "surface"]


@dataclass
class GroundTruth:
    """Reference points the reconstruction is compared with."""

    points: np.ndarray
    """(G, 3) float64 surface points, metres."""
    mode: str
    """``"visible"`` (only surface seen from above the ground) or ``"surface"`` (all of it)."""
    sampled: int
    """How many surface points were drawn before the visibility filter."""
    surface_distance: Callable[[np.ndarray], np.ndarray] | None = None
    """Exact distance ``(N,)`` from points ``(N, 3)`` to the mesh surface; when set, accuracy uses
    it instead of the distance to the nearest of ``points``."""

    def __post_init__(self) -> None:
        self.index = PointIndex(self.points)
        self._queries: QuerySet | None = None

    @property
    def queries(self) -> QuerySet:
        """:attr:`points` prepared as the queries of every completeness computation (their Morton
        order, made once; see :mod:`nbvplan.neighbours`)."""
        if self._queries is None:
            self._queries = QuerySet(self.points)
        return self._queries

    def accuracy_distances(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` error of each reconstruction point ``(N, 3)``: its distance to the mesh
        surface when :attr:`surface_distance` is set, else to the nearest ground-truth sample."""
        if self.surface_distance is None:
            return self.index.distances(points)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.asarray(self.surface_distance(points), dtype=np.float64) if len(points) else np.empty(0)

    def __len__(self) -> int:
        return len(self.points)


def sample_ground_truth(
    sensor: SimulatedSensor,
    count: int,
    seed: int,
    view_center: np.ndarray,
    view_radius: float,
    mode: GTMode = "visible",
    views: int = 256,
    min_elevation_deg: float = 1.0,
    accuracy: Accuracy = "surface",
    viewpoints: np.ndarray | None = None,
) -> GroundTruth:
    """Sample ``count`` area-uniform surface points and keep those visible from above the ground.

    A point is visible when the straight segment from it to at least one of ``views`` viewpoints
    meets no other surface. The viewpoints form a Fibonacci lattice over the whole upper
    hemisphere (elevation ``min_elevation_deg`` to 90 degrees) of radius ``view_radius`` about
    ``view_center``, i.e. every direction a camera above the ground could look from. Surfaces only
    visible from below the ground (the underside, the inside of closed rooms) are dropped, so a
    capture from above can bring completeness to (nearly) zero. Faces count as two-sided, so
    meshes with flipped normals are handled.

    Parameters
    ----------
    sensor : SimulatedSensor
        Ray caster of the mesh.
    count : int
        Number of surface samples drawn (before the visibility filter).
    seed : int
        Seed of the surface sampling.
    view_center : (3,) float
        Centre of the viewpoint hemisphere, metres.
    view_radius : float
        Its radius, metres (use the outermost candidate shell's).
    accuracy : {"samples", "surface"}
        What accuracy measures a reconstruction point against: the nearest sample, or the mesh
        surface itself (exact point-to-triangle distance, :meth:`SimulatedSensor.distance`; not
        inflated by the spacing of the samples).
    viewpoints : (V, 3) float, optional
        The points visibility is tested from, replacing the hemisphere (an interior: points of its
        free space).
    """
    mesh = sensor.mesh
    rng = np.random.default_rng(seed)
    tri = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(area), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    bary = np.stack([1.0 - s, s * (1.0 - r2), s * r2], axis=1)
    points = np.einsum("nk,nkd->nd", bary, tri[face])
    surface = sensor.distance if accuracy == "surface" else None
    if mode == "surface":
        return GroundTruth(points, "surface", count, surface)
    if viewpoints is None:
        viewpoints = np.asarray(view_center) + view_radius * fibonacci_band(views, min_elevation_deg, 90.0)
    eps = 1e-5 * mesh.diagonal
    pending = np.arange(count)
    visible = np.zeros(count, dtype=bool)
    for vp in viewpoints:
        if len(pending) == 0:
            break
        p = points[pending]
        d = vp - p
        length = np.linalg.norm(d, axis=1, keepdims=True)
        origins = p + d / length * eps
        seen = ~sensor.occluded(origins, d, tfar=1.0)
        visible[pending[seen]] = True
        pending = pending[~seen]
    return GroundTruth(points[visible], "visible", count, surface)
