"""Everything fixed about one mesh while planning over it: sensor, candidates, grid, ground truth.

A :class:`Scene` caches what each candidate view yields (its voxels and their distances to the
ground truth), so every candidate is ray-cast at most once per mesh, however many policies, steps
or oracle evaluations use it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np

from .camera import Intrinsics
from .candidates import CandidateSet, FreeSpaceConfig, ShellConfig, farthest_points, free_space_candidates, hemisphere_shells
from .capture.frame import Frame
from .capture.simulated import SimulatedSensor
from .errors import InputError
from .groundtruth import Accuracy, GroundTruth, GTMode, sample_ground_truth
from .mesh import Mesh
from .metrics import nearest_distances
from .occupancy import OccupancyMap, map_voxel_size, pooled_depth
from .reconstruction import Observation, grid_pair, observe_grids

SceneKind = Literal["object", "interior"]
"""What is planned: an object seen from outside (shells around it), or an interior seen from
inside (candidates in its free space)."""


@dataclass(frozen=True)
class SceneConfig:
    """Sensor, candidate, voxel and metric settings (sizes relative to the object unless stated)."""

    width: int = 512
    """Image width, pixels."""
    height: int = 512
    """Image height, pixels."""
    fov_deg: float = 60.0
    """Horizontal field of view, degrees."""
    shells: ShellConfig = field(default_factory=ShellConfig)
    """Layout of the candidate shells."""
    scene: SceneKind = "object"
    """``object``: candidates on shells around the mesh, ground truth seen from above the ground;
    ``interior``: candidates in the mesh's enclosed free space, ground truth seen from inside it."""
    free_space: FreeSpaceConfig = field(default_factory=FreeSpaceConfig)
    """Layout of the candidates of an interior."""
    map_voxel_rel: float = 1.0 / 150.0
    """Voxel edge of the occupancy map (``--fly known-free``, the volumetric scorer) as a fraction
    of the bounding-box diagonal; coarser where the mapped box would need over 3 million voxels."""
    voxel_rel: float = 1.0 / 500.0
    """Voxel edge of the reconstruction (the cloud a plan writes and the metrics and the oracle
    score) as a fraction of the bounding-box diagonal (ignored if ``voxel`` set)."""
    voxel: float | None = None
    """Voxel edge in metres, overriding ``voxel_rel``."""
    score_voxel_rel: float = 1.0 / 200.0
    """Voxel edge of the planning cloud, the coarser copy of the reconstruction that the scorers
    without ground truth read (coverage's splat, VIN's features), as a fraction of the diagonal
    (ignored if ``score_voxel`` set). Never finer than the reconstruction's."""
    score_voxel: float | None = None
    """Planning-cloud voxel edge in metres, overriding ``score_voxel_rel``."""
    tau_rel: float = 1.0 / 100.0
    """Metric threshold tau as a fraction of the bounding-box diagonal (ignored if ``tau`` set)."""
    tau: float | None = None
    """Metric threshold in metres, overriding ``tau_rel``."""
    gt: GTMode = "visible"
    """Ground truth: surface seen from above the ground, or the whole surface."""
    accuracy: Accuracy = "surface"
    """Accuracy of a reconstruction point: its distance to the mesh surface (``surface``, exact,
    not inflated by the samples' spacing) or to the nearest ground-truth sample (``samples``, the
    paper's point-cloud Chamfer distance). The oracle and its training labels use the same."""
    gt_density: float = 3.0
    """Surface samples drawn per voxel-face area (``gt_density * area / voxel**2``; spacing about
    ``voxel / sqrt(gt_density)``), clamped to the two bounds below, before the visibility filter."""
    gt_min_points: int = 20_000
    gt_max_points: int = 150_000
    gt_seed: int = 0
    """Seed of the GT surface sampling (fixed, so every policy and run sees the same GT)."""
    depth_noise: str = "none"
    """Simulated sensor noise: ``none``, ``kinect`` or ``realsense`` (:mod:`nbvplan.noise`)."""
    noise_seed: int = 0
    """Seeds the depth noise (each view's noise is fixed by it and the view's pose)."""

    @property
    def candidate_count(self) -> int:
        """How many candidates the default layout has (shells, or free-space positions times yaws)."""
        f = self.free_space
        return f.positions * f.yaws * len(f.pitches_deg) if self.scene == "interior" else self.shells.count

    @classmethod
    def from_dict(cls, d: dict) -> "SceneConfig":
        """The config written as ``dataclasses.asdict`` (e.g. read back from JSON, lists for
        tuples); fields it lacks take their defaults."""
        shells = {k: tuple(v) if isinstance(v, list) else v for k, v in d["shells"].items()}
        free = {k: tuple(v) if isinstance(v, list) else v for k, v in d.get("free_space", {}).items()}
        return cls(**{**d, "shells": ShellConfig(**shells), "free_space": FreeSpaceConfig(**free)})


class Scene:
    """One mesh prepared for planning.

    Parameters
    ----------
    mesh : Mesh
        The object, world frame (Z up, metres).
    config : SceneConfig
        Settings.
    candidates : CandidateSet, optional
        Replaces the default hemispherical shells.
    """

    def __init__(self, mesh: Mesh, config: SceneConfig = SceneConfig(), candidates: CandidateSet | None = None) -> None:
        self.mesh = mesh
        self.config = config
        self.intrinsics = Intrinsics.from_fov(config.width, config.height, config.fov_deg)
        self.center = mesh.center
        self.radius = mesh.radius
        self.voxel_size = config.voxel if config.voxel is not None else config.voxel_rel * mesh.diagonal
        self.tau = config.tau if config.tau is not None else config.tau_rel * mesh.diagonal
        if not np.isfinite(self.tau) or self.tau <= 0:
            raise InputError(f"tau {self.tau} is not a positive distance; give metres, e.g. --tau 0.05")
        self.sensor = SimulatedSensor(mesh, config.depth_noise, config.noise_seed)
        self._inside: np.ndarray | None = None
        if candidates is None and config.scene == "interior":
            candidates = free_space_candidates(self.inside_points(), self.intrinsics, config.free_space)
        self.candidates = candidates or hemisphere_shells(self.center, self.radius, self.intrinsics, config.shells)
        score = config.score_voxel if config.score_voxel is not None else config.score_voxel_rel * mesh.diagonal
        self.grid, self.score_grid = grid_pair(mesh.bounds[0], self.voxel_size, score)
        self.score_voxel_size = self.score_grid.size
        """Voxel edge of the planning cloud, metres (>= ``voxel_size``)."""
        self._gt: GroundTruth | None = None
        self._obs: dict[int, Observation] = {}
        self._score_obs: dict[int, Observation] = {}
        self._acc: dict[int, np.ndarray] = {}
        self._comp: dict[int, np.ndarray] = {}
        self._map_depth: dict[int, tuple[np.ndarray, Intrinsics]] = {}
        self.renders = 0
        """How many views were ray-cast (each candidate at most once)."""

    def geometry(self) -> dict:
        """What a frames folder records so that ``nbvplan next`` rebuilds this scene's grid and shells.

        Keys: ``center`` (3,), ``radius``, ``voxel_size`` and ``score_voxel_size`` (metres),
        ``grid_origin`` and ``score_grid_origin`` (3,), ``shells`` (the :class:`ShellConfig`
        fields), ``mesh`` (the mesh name).
        """
        return {
            "mesh": self.mesh.name,
            "center": [float(x) for x in self.center],
            "radius": float(self.radius),
            "voxel_size": float(self.voxel_size),
            "grid_origin": [float(x) for x in self.grid.origin],
            "score_voxel_size": float(self.score_voxel_size),
            "score_grid_origin": [float(x) for x in self.score_grid.origin],
            "shells": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self.config.shells).items()},
            "depth_noise": self.config.depth_noise,
            "noise_seed": self.config.noise_seed,
        }

    def inside_points(self, spacing_count: int = 40_000) -> np.ndarray:
        """``(N, 3) float64`` points of the mesh's enclosed free space: a regular lattice over its
        box (about ``spacing_count`` points) kept where the point is at least the free-space
        standoff from every surface and the mesh lies straight ahead of it along all six axis
        directions (walled in: inside, and not in a window opening). Made once."""
        if self._inside is None:
            lo, hi = self.mesh.bounds
            step = (float(np.prod(np.maximum(hi - lo, 1e-9))) / spacing_count) ** (1.0 / 3.0)
            axes = [np.arange(lo[a] + 0.5 * step, hi[a], step) for a in range(3)]
            pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
            pts = pts[self.sensor.distance(pts) >= self.config.free_space.standoff_m]
            big = 10.0 * self.mesh.diagonal
            for axis in np.concatenate([np.eye(3), -np.eye(3)]):  # walled in on all six sides
                pts = pts[self.sensor.occluded(pts, np.broadcast_to(axis, pts.shape), big)]
            if len(pts) == 0:
                raise InputError(
                    f"'{self.mesh.name}' has no enclosed space at least {self.config.free_space.standoff_m:g} m from its surfaces; "
                    "it is not an interior: leave out --scene interior, or give a smaller --standoff"
                )
            self._inside = pts
        return self._inside

    @property
    def gt(self) -> GroundTruth:
        """The ground truth, sampled on first use."""
        if self._gt is None:
            cfg = self.config
            n = int(np.clip(cfg.gt_density * self.mesh.area() / self.voxel_size**2, cfg.gt_min_points, cfg.gt_max_points))
            outer = float(np.max(np.linalg.norm(self.candidates.positions - self.center, axis=1)))
            viewpoints = None
            if cfg.scene == "interior":  # seen from anywhere inside, not from above
                inside = self.inside_points()
                viewpoints = inside[farthest_points(inside, 256, cfg.gt_seed)]
            self._gt = sample_ground_truth(
                self.sensor, n, cfg.gt_seed, self.center, max(outer, 2.0 * self.radius), cfg.gt, accuracy=cfg.accuracy,
                viewpoints=viewpoints,
            )
            if len(self._gt) == 0:
                where = "from inside" if cfg.scene == "interior" else "from above the ground"
                raise InputError(
                    f"no surface of '{self.mesh.name}' is visible {where}; "
                    "check --up and --scene, or use --gt surface"
                )
        return self._gt

    def new_map(self, body_radius: float) -> OccupancyMap:
        """An empty occupancy map of the box holding the mesh and every candidate (padded by two
        voxels), voxel ``map_voxel_rel`` of the diagonal or coarser; each camera position frees a
        ball of ``body_radius``."""
        pos = self.candidates.positions
        lo = np.minimum(self.mesh.bounds[0], pos.min(axis=0))
        hi = np.maximum(self.mesh.bounds[1], pos.max(axis=0))
        voxel = map_voxel_size(lo, hi, self.config.map_voxel_rel * self.mesh.diagonal)
        lo, hi = lo - 2.0 * voxel, hi + 2.0 * voxel
        return OccupancyMap(lo, hi, map_voxel_size(lo, hi, voxel), body_radius)

    def map_depth(self, index: int) -> tuple[np.ndarray, Intrinsics]:
        """The depth of candidate ``index`` min-pooled 2 x 2 (``(H/2, W/2) float32``; inf where the
        rays hit nothing, 0 where the noise dropped a pixel) and its intrinsics, for the occupancy
        map (from the one render)."""
        if index not in self._map_depth:
            self._observe(index)
        return self._map_depth[index]

    def render(self, index: int) -> Frame:
        """Ray-cast candidate ``index`` (not cached; use :meth:`observation` for planning)."""
        self.renders += 1
        return self.sensor.render(self.candidates.poses[index], self.candidates.intrinsics)

    def observation(self, index: int) -> Observation:
        """Voxels of the reconstruction grid seen from candidate ``index`` (ray-cast once, then cached)."""
        if index not in self._obs:
            self._observe(index)
        return self._obs[index]

    def score_observation(self, index: int) -> Observation:
        """Voxels of the planning grid seen from candidate ``index`` (from the same single render;
        the same object as :meth:`observation` when the two grids are one)."""
        if index not in self._score_obs:
            self._observe(index)
        return self._score_obs[index]

    def _observe(self, index: int) -> None:
        frame = self.render(index)
        self._obs[index], self._score_obs[index] = observe_grids(frame, [self.grid, self.score_grid])
        # The simulated sensor sees a surface at any range: a ray that hits nothing crosses free
        # space all the way (inf), unlike a pixel the noise model dropped (0: nothing known).
        clean = frame if self.sensor.noise is None else self.sensor.render_clean(frame.pose, frame.intrinsics)
        depth = np.where(clean.depth > 0, frame.depth, np.inf).astype(np.float32)
        self._map_depth[index] = pooled_depth(depth, frame.intrinsics)

    def observations(self) -> list[Observation]:
        return [self.observation(i) for i in range(len(self.candidates))]

    def acc_distances(self, index: int) -> np.ndarray:
        """``(K,) float64`` accuracy distance of each voxel centre of view ``index`` (to the GT
        samples or the mesh surface, ``config.accuracy``)."""
        d = self._acc.get(index)
        if d is None:
            obs = self.observation(index)
            d = self.gt.accuracy_distances(obs.centers)
            self._acc[index] = d
        return d

    def comp_distances(self, index: int) -> np.ndarray:
        """``(G,) float64`` distance from each GT point to the nearest voxel centre of view ``index``."""
        d = self._comp.get(index)
        if d is None:
            d = nearest_distances(self.observation(index).centers, self.gt.queries)
            self._comp[index] = d
        return d

