"""Reconstruction metrics: accuracy, completeness, Chamfer distance, coverage, precision, recall, F1.

Definitions (all distances unsquared, metres; exact nearest neighbours from Open3D's
nanoflann KD-tree, :class:`PointIndex`, and exact point-to-triangle distances from its
``RaycastingScene``):

- accuracy = mean over reconstruction points of the distance to the mesh surface (the default,
  ``--accuracy surface``) or to the nearest ground-truth point (``--accuracy samples``), see
  :meth:`GroundTruth.accuracy_distances`;
- completeness = mean over ground-truth points of the distance to the nearest reconstruction point;
- Chamfer distance = (accuracy + completeness) / 2;
- coverage % = 100 x the share of ground-truth points within ``tau`` of the reconstruction
  (this is also the recall);
- precision = the share of reconstruction points whose accuracy distance is within ``tau``;
- F1 = 2 P R / (P + R).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .groundtruth import GroundTruth
from .neighbours import PointIndex


@dataclass(frozen=True)
class Metrics:
    """Quality of one reconstruction against the ground truth."""

    points: int
    """Number of reconstruction points."""
    accuracy: float
    """Mean reconstruction-to-GT distance, metres (nan for an empty reconstruction)."""
    completeness: float
    """Mean GT-to-reconstruction distance, metres (inf for an empty reconstruction)."""
    chamfer: float
    """(accuracy + completeness) / 2, metres."""
    coverage: float
    """Percent of GT points within tau of the reconstruction."""
    precision: float
    """Share of reconstruction points within tau of the GT, 0..1."""
    recall: float
    """Share of GT points within tau of the reconstruction, 0..1."""
    f1: float
    """Harmonic mean of precision and recall, 0..1."""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["chamfer_cm"] = 100.0 * self.chamfer
        return d


def _metrics(n: int, acc_sum: float, prec_count: int, comp: np.ndarray, tau: float) -> Metrics:
    if n == 0:
        return Metrics(0, float("nan"), float("inf"), float("inf"), 0.0, 0.0, 0.0, 0.0)
    accuracy = acc_sum / n
    completeness = float(comp.mean())
    recall = float((comp <= tau).mean())
    precision = prec_count / n
    f1 = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return Metrics(n, accuracy, completeness, 0.5 * (accuracy + completeness), 100.0 * recall, precision, recall, f1)


def cloud_metrics(points: np.ndarray, gt: GroundTruth, tau: float) -> Metrics:
    """Metrics of a point cloud ``(N, 3)`` against ``gt``, computed from scratch."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return _metrics(0, 0.0, 0, np.full(len(gt), np.inf), tau)
    acc = gt.accuracy_distances(points)
    comp = nearest_distances(points, gt.queries)
    return _metrics(len(points), float(acc.sum()), int((acc <= tau).sum()), comp, tau)


def nearest_distances(points: np.ndarray, queries) -> np.ndarray:
    """``(Q,) float64`` distance from each of ``queries`` ``(Q, 3)`` (an array or a
    :class:`~nbvplan.neighbours.QuerySet`) to the nearest of ``points`` ``(N, 3)``."""
    return PointIndex(points).distances(queries)


class ChamferTracker:
    """Metrics of a growing reconstruction, updated per fused view instead of recomputed.

    Because reconstruction points are fixed voxel centres, a fused view only adds points: the
    GT-to-reconstruction distance of each GT point is the minimum over views of its distance to
    that view's points, and the accuracy sum only gains the new points' terms. Both are exact.
    """

    def __init__(self, gt: GroundTruth, tau: float) -> None:
        self.gt = gt
        self.tau = float(tau)
        self.comp = np.full(len(gt), np.inf)
        """(G,) float64 current distance from each GT point to the reconstruction."""
        self.acc_sum = 0.0
        self.count = 0
        self.prec_count = 0

    def add(self, new_acc: np.ndarray, view_comp: np.ndarray) -> None:
        """Account for one fused view.

        Parameters
        ----------
        new_acc : (K,) float
            GT distance of each point the view added (voxels new to the reconstruction).
        view_comp : (G,) float
            Distance from each GT point to the nearest point of the whole view.
        """
        self.acc_sum += float(np.sum(new_acc))
        self.count += len(new_acc)
        self.prec_count += int(np.count_nonzero(new_acc <= self.tau))
        np.minimum(self.comp, view_comp, out=self.comp)

    def metrics(self) -> Metrics:
        return _metrics(self.count, self.acc_sum, self.prec_count, self.comp, self.tau)
