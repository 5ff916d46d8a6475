"""The state of a plan at one step: what the scorers read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .metrics import ChamferTracker
from .occupancy import OccupancyMap
from .reconstruction import Reconstruction
from .scene import Scene


@dataclass
class PlanState:
    """What a scorer may read at one step. Scorers must not modify it."""

    scene: Scene
    """The mesh, candidates and caches."""
    recon: Reconstruction
    """The reconstruction fused from the captured views so far (the scene's ``grid``: what a plan
    writes, what the metrics and the oracle score)."""
    visited: np.ndarray
    """(C,) bool: candidates already captured."""
    order: list[int]
    """Captured candidate indices in capture order (base views first)."""
    tracker: ChamferTracker | None
    """Current metrics state (only the oracle may use it: it reads the ground truth)."""
    frame_positions: np.ndarray | None = None
    """(F, 3) float64 positions of the captured frames when they are not candidates (``nbvplan
    next`` over real frames); None when every capture is a candidate (``order``)."""
    score_recon: Reconstruction | None = None
    """The planning cloud: the same views fused into the scene's coarser ``score_grid``, which the
    scorers without ground truth read. None: ``recon`` itself (one grid)."""
    occupancy: OccupancyMap | None = None
    """What the captures have shown free, occupied and unknown (None: no map is kept; plans keep
    one for ``--fly known-free`` and for scorers with ``needs_occupancy``)."""

    def __post_init__(self) -> None:
        if self.score_recon is None:
            self.score_recon = self.recon

    @property
    def views(self) -> int:
        """Number of views captured so far (F_base)."""
        return len(self.order) if self.frame_positions is None else len(self.frame_positions)

    @property
    def captured_positions(self) -> np.ndarray:
        """(V, 3) float64 camera positions of the captures in order, metres."""
        if self.frame_positions is None:
            return self.scene.candidates.positions[self.order]
        return self.frame_positions

    @property
    def position(self) -> np.ndarray:
        """(3,) float64 current camera position (the last capture), metres."""
        return self.captured_positions[-1]

    @classmethod
    def start(cls, scene: Scene, views=(), track_metrics: bool = True, map_body: float | None = None) -> "PlanState":
        """A state with nothing captured, then ``views`` captured in order; with ``map_body``
        (metres), an occupancy map is kept whose camera positions free a ball of that radius."""
        tracker = ChamferTracker(scene.gt, scene.tau) if track_metrics else None
        recon = Reconstruction(scene.grid)
        score_recon = recon if scene.score_grid is scene.grid else Reconstruction(scene.score_grid)
        state = cls(scene, recon, np.zeros(len(scene.candidates), dtype=bool), [], tracker, score_recon=score_recon)  # type: ignore[arg-type]
        if map_body is not None:
            state.occupancy = scene.new_map(map_body)
        for v in views:
            state.add_view(int(v))
        return state

    def add_view(self, index: int) -> None:
        """Capture candidate ``index``: fuse its voxels and update the metrics bookkeeping."""
        new = self.recon.fuse(self.scene.observation(index))
        if self.score_recon is not self.recon:
            self.score_recon.fuse(self.scene.score_observation(index))
        if self.occupancy is not None:
            depth, k = self.scene.map_depth(index)
            self.occupancy.integrate(depth, self.scene.candidates.poses[index], k, self.scene.observation(index).centers)
        if self.tracker is not None:
            self.tracker.add(self.scene.acc_distances(index)[new], self.scene.comp_distances(index))
        self.visited[index] = True
        self.order.append(index)
