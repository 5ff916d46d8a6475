import numpy as np

from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.groundtruth import sample_ground_truth

from .conftest import box_mesh, merge


def test_visible_gt_drops_the_underside_and_enclosed_surfaces():
    outer = box_mesh((-1, -1, 0), (1, 1, 2))
    inner = box_mesh((-0.3, -0.3, 0.5), (0.3, 0.3, 1.0))  # sealed inside the outer box
    sensor = SimulatedSensor(merge(outer, inner))
    vis = sample_ground_truth(sensor, 20000, 0, np.array([0, 0, 1.0]), 6.0, "visible")
    full = sample_ground_truth(sensor, 20000, 0, np.array([0, 0, 1.0]), 6.0, "surface")
    assert len(full) == 20000 and len(vis) < len(full)
    inside = np.all(np.abs(vis.points[:, :2]) < 0.31, axis=1) & (vis.points[:, 2] > 0.49) & (vis.points[:, 2] < 1.01)
    assert not inside.any()
    bottom = (vis.points[:, 2] < 1e-6) & np.all(np.abs(vis.points[:, :2]) < 0.99, axis=1)
    assert not bottom.any()
    # Kept: the outer top (4 m^2) and sides (16 m^2) of 25.92 m^2 in all (inner box 1.92 m^2).
    expected = 20000 * 20.0 / 25.92
    assert abs(len(vis) - expected) < 0.03 * expected


def test_same_seed_same_ground_truth():
    sensor = SimulatedSensor(box_mesh((0, 0, 0), (1, 2, 3)))
    a = sample_ground_truth(sensor, 5000, 7, np.array([0.5, 1, 1.5]), 8.0)
    b = sample_ground_truth(sensor, 5000, 7, np.array([0.5, 1, 1.5]), 8.0)
    assert np.array_equal(a.points, b.points)
