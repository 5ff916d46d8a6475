"""Everything fixed about one mesh while planning over it: sensor, candidates, grid, ground truth.

A :class:`Scene` caches what each candidate view yields (its voxels and their distances to the
ground truth), so every candidate is ray-cast at most once per mesh, however many policies, steps
or oracle evaluations use it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .camera import Intrinsics
from .candidates import CandidateSet, ShellConfig, hemisphere_shells
from .capture.frame import Frame
from .capture.simulated import SimulatedSensor
from .errors import InputError
from .groundtruth import Accuracy, GroundTruth, GTMode, sample_ground_truth
from .mesh import Mesh
from .metrics import nearest_distances
from .reconstruction import Observation, grid_pair, observe_grids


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

    @classmethod
    def from_dict(cls, d: dict) -> "SceneConfig":
        """The config written as ``dataclasses.asdict`` (e.g. read back from JSON, lists for
        tuples); fields it lacks take their defaults."""
        shells = {k: tuple(v) if isinstance(v, list) else v for k, v in d["shells"].items()}
        return cls(**{**d, "shells": ShellConfig(**shells)})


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
        self.candidates = candidates or hemisphere_shells(self.center, self.radius, self.intrinsics, config.shells)
        score = config.score_voxel if config.score_voxel is not None else config.score_voxel_rel * mesh.diagonal
        self.grid, self.score_grid = grid_pair(mesh.bounds[0], self.voxel_size, score)
        self.score_voxel_size = self.score_grid.size
        """Voxel edge of the planning cloud, metres (>= ``voxel_size``)."""
        self.sensor = SimulatedSensor(mesh, config.depth_noise, config.noise_seed)
        self._gt: GroundTruth | None = None
        self._obs: dict[int, Observation] = {}
        self._score_obs: dict[int, Observation] = {}
        self._acc: dict[int, np.ndarray] = {}
        self._comp: dict[int, np.ndarray] = {}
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

    @property
    def gt(self) -> GroundTruth:
        """The ground truth, sampled on first use."""
        if self._gt is None:
            cfg = self.config
            n = int(np.clip(cfg.gt_density * self.mesh.area() / self.voxel_size**2, cfg.gt_min_points, cfg.gt_max_points))
            outer = float(np.max(np.linalg.norm(self.candidates.positions - self.center, axis=1)))
            self._gt = sample_ground_truth(
                self.sensor, n, cfg.gt_seed, self.center, max(outer, 2.0 * self.radius), cfg.gt, accuracy=cfg.accuracy
            )
            if len(self._gt) == 0:
                raise InputError(
                    f"no surface of '{self.mesh.name}' is visible from above the ground; "
                    "check --up, or use --gt surface"
                )
        return self._gt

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
        self._obs[index], self._score_obs[index] = observe_grids(self.render(index), [self.grid, self.score_grid])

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
