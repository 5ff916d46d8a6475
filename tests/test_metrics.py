import numpy as np
import pytest

from nbvplan.groundtruth import GroundTruth
from nbvplan.metrics import ChamferTracker, cloud_metrics, nearest_distances
from nbvplan.reconstruction import Reconstruction


def test_chamfer_of_a_cloud_with_itself_is_zero():
    pts = np.random.default_rng(0).uniform(size=(500, 3))
    m = cloud_metrics(pts, GroundTruth(pts, "surface", 500), tau=0.01)
    assert m.chamfer == 0 and m.coverage == 100 and m.f1 == 1


def test_hand_computed_chamfer():
    gt = GroundTruth(np.array([[0.0, 0, 0], [1.0, 0, 0]]), "surface", 2)
    m = cloud_metrics(np.array([[0.0, 0.3, 0]]), gt, tau=0.5)
    assert m.accuracy == pytest.approx(0.3)
    assert m.completeness == pytest.approx((0.3 + np.hypot(1, 0.3)) / 2)
    assert m.chamfer == pytest.approx((m.accuracy + m.completeness) / 2)
    assert m.coverage == pytest.approx(50.0) and m.precision == 1.0
    assert m.f1 == pytest.approx(2 * 0.5 / 1.5)


def test_empty_reconstruction():
    gt = GroundTruth(np.zeros((3, 3)), "surface", 3)
    m = cloud_metrics(np.empty((0, 3)), gt, 0.1)
    assert m.points == 0 and np.isinf(m.chamfer) and m.coverage == 0


def test_tracker_equals_from_scratch_and_coverage_never_falls(house_scene):
    sc = house_scene
    tr = ChamferTracker(sc.gt, sc.tau)
    recon = Reconstruction(sc.grid)
    last_cov = -1.0
    for i in [2, 9, 14, 20, 1]:
        new = recon.fuse(sc.observation(i))
        tr.add(sc.acc_distances(i)[new], sc.comp_distances(i))
        a, b = tr.metrics(), cloud_metrics(recon.points, sc.gt, sc.tau)
        for key in ("accuracy", "completeness", "chamfer", "coverage", "precision", "f1"):
            assert getattr(a, key) == pytest.approx(getattr(b, key), rel=1e-9, abs=1e-12)
        assert a.coverage >= last_cov
        last_cov = a.coverage


def test_nearest_distances_matches_brute_force():
    rng = np.random.default_rng(1)
    a, q = rng.normal(size=(300, 3)), rng.normal(size=(50, 3))
    brute = np.linalg.norm(q[:, None] - a[None], axis=2).min(axis=1)
    assert np.allclose(nearest_distances(a, q), brute)


def test_surface_accuracy_is_the_distance_to_the_mesh_not_to_the_samples():
    from nbvplan.capture.simulated import SimulatedSensor
    from nbvplan.groundtruth import sample_ground_truth

    from .conftest import box_mesh

    sensor = SimulatedSensor(box_mesh((0, 0, 0), (4, 4, 1)))
    kw = dict(sensor=sensor, count=400, seed=0, view_center=np.array([2.0, 2, 0.5]), view_radius=10.0, mode="surface")
    samples, surface = sample_ground_truth(**kw, accuracy="samples"), sample_ground_truth(**kw)
    assert np.array_equal(samples.points, surface.points)  # the same samples; only accuracy differs
    h = np.array([0.0, 0.01, 0.05, 0.2])
    pts = np.stack([np.full(4, 1.3), np.full(4, 2.7), 1.0 + h], axis=1)  # above the top face
    assert np.allclose(surface.accuracy_distances(pts), h, atol=1e-5)
    # 400 samples on 48 m^2 lie about 0.35 m apart: the nearest one is far further than the face.
    assert np.all(samples.accuracy_distances(pts) > h + 0.02)
    m = cloud_metrics(pts, surface, tau=0.1)
    assert m.accuracy == pytest.approx(h.mean(), abs=1e-5) and m.precision == 0.75
    assert surface.accuracy_distances(np.empty((0, 3))).shape == (0,)


def test_morton_order_is_a_permutation_that_groups_nearby_points():
    from nbvplan.neighbours import morton_order

    pts = np.random.default_rng(3).uniform(-5, 5, size=(5000, 3))
    order = morton_order(pts)
    assert np.array_equal(np.sort(order), np.arange(len(pts)))
    # consecutive queries are close: far closer on average than in the sampled (random) order
    step = lambda p: np.linalg.norm(np.diff(p, axis=0), axis=1).mean()
    assert step(pts[order]) < 0.2 * step(pts)
    assert np.array_equal(morton_order(np.ones((7, 3))), np.arange(7))  # one point: input order
    assert len(morton_order(np.empty((0, 3)))) == 0


@pytest.mark.parametrize("n_queries", [10, 20000])
def test_distances_are_bit_identical_in_any_query_order(n_queries):
    from nbvplan.neighbours import PointIndex, QuerySet

    rng = np.random.default_rng(4)
    tree = PointIndex(rng.normal(size=(3000, 3)))
    queries = rng.uniform(-6, 6, size=(n_queries, 3))
    plain = tree.distances(queries, sort=False)
    some = queries[:10]
    assert np.allclose(plain[:10], np.sqrt(((some[:, None, :] - tree.points[None]) ** 2).sum(-1)).min(axis=1))
    assert np.array_equal(tree.distances(queries), plain)
    assert np.array_equal(tree.distances(QuerySet(queries)), plain)
    assert np.array_equal(nearest_distances(tree.points, QuerySet(queries)), plain)


def test_bounded_distances_are_exact_below_each_bound():
    """BoundedQueries: bit for bit PointIndex's distance wherever it is below the query's bound, so
    the minimum with any smaller bound is the same; beyond it the search may stop (inf)."""
    from nbvplan.neighbours import BoundedQueries, PointIndex

    rng = np.random.default_rng(5)
    points = rng.normal(size=(3000, 3))
    queries = rng.uniform(-6, 6, size=(20000, 3))
    exact = PointIndex(points).distances(queries)
    bounds = rng.uniform(0.0, 2.0, size=len(queries)) * exact  # half below, half above the answer
    bounds[:100] = np.inf  # no bound: always the exact distance
    got = BoundedQueries(queries, bounds).distances(points)
    below = exact < bounds
    assert 0.3 < below.mean() < 0.7
    assert np.array_equal(got[below], exact[below])
    assert np.all(got[~below] >= exact[~below]) and np.isinf(got[~below]).any()
    assert np.array_equal(np.minimum(bounds, got), np.minimum(bounds, exact))
    smaller = bounds * rng.uniform(0, 1, size=len(bounds))
    assert np.array_equal(np.minimum(smaller, got), np.minimum(smaller, exact))
    assert np.isinf(BoundedQueries(queries, bounds).distances(np.empty((0, 3)))).all()
