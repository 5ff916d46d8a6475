import numpy as np
import pytest
import torch

from nbvplan.errors import InputError
from nbvplan.raster import coverage_counts, nearest_point_index, splat
from nbvplan.scoring import SCORERS, make_scorer
from nbvplan.scoring.oracle import naive_rri
from nbvplan.state import PlanState


def _state(scene, views):
    return PlanState.start(scene, views)


def _brute_coverage(points, voxel, poses, k):
    npix = k.width * k.height
    out = np.zeros(len(poses), dtype=np.int64)
    for c0, c1, pieces in splat(points, voxel, poses, k, torch.device("cpu")):
        occ = torch.zeros((c1 - c0) * npix, dtype=torch.bool)
        for cam, pixel, _, _ in pieces:
            occ[cam * npix + pixel] = True
        out[c0:c1] = occ.view(c1 - c0, -1).sum(1).numpy()
    return out


def test_coverage_count_equals_pixel_enumeration(house_scene):
    st = _state(house_scene, [0, 7, 13])
    cs = house_scene.candidates
    fast = coverage_counts(st.recon.points, house_scene.voxel_size, cs.poses, cs.intrinsics)
    assert np.array_equal(fast, _brute_coverage(st.recon.points, house_scene.voxel_size, cs.poses, cs.intrinsics))
    assert fast.max() > 0


def test_footprint_of_a_single_point_by_hand():
    from nbvplan.camera import Intrinsics, look_at

    k = Intrinsics(fx=100.0, fy=100.0, cx=10.0, cy=10.0, width=21, height=21)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 5.0]), up=np.array([0.0, -1.0, 0.0]))
    # A voxel of 0.1 m at 5 m spans 2 pixels: half-width 1 px around the centre pixel (10, 10).
    counts = coverage_counts(np.array([[0.0, 0.0, 5.0]]), 0.1, pose[None], k)
    assert counts.tolist() == [9]
    idx = nearest_point_index(np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 3.0]]), 0.01, pose[None], k)
    assert idx[0, 10, 10].item() == 1 and idx[0, 0, 0].item() == -1


def test_a_candidates_coverage_score_never_rises_when_a_view_is_fused(house_scene):
    scorer = make_scorer("coverage")
    views = [4, 15]
    prev = scorer.score(_state(house_scene, views))
    for v in [20, 9, 2]:
        views.append(v)
        cur = scorer.score(_state(house_scene, views))
        assert np.all(cur <= prev)
        prev = cur


def test_zbuffer_keeps_the_nearest_point(block_scene):
    st = _state(block_scene, [1, 8, 16])
    cs = block_scene.candidates
    pts = st.recon.points
    idx = nearest_point_index(pts, block_scene.voxel_size, cs.poses[:3], cs.intrinsics)
    for c in range(3):
        z = (pts - cs.poses[c, :3, 3]) @ cs.poses[c, :3, 2]
        for c0, c1, pieces in splat(pts, block_scene.voxel_size, cs.poses[c : c + 1], cs.intrinsics):
            best = {}
            for _, pixel, point, _ in pieces:
                for p, q in zip(pixel.tolist(), point.tolist()):
                    if p not in best or z[q] < z[best[p]] - 1e-6:
                        best[p] = q
        flat = idx[c].reshape(-1)
        got = flat[list(best)].numpy()
        assert np.allclose(z[got], z[list(best.values())], atol=2e-6)
        assert (flat >= 0).sum().item() == len(best)


@pytest.mark.parametrize("scene_name", ["house_scene", "block_scene", "rock_scene", "two_grid_scene", "samples_accuracy_scene"])
def test_fast_oracle_equals_naive_recomputation(scene_name, request):
    scene = request.getfixturevalue(scene_name)
    oracle = make_scorer("oracle")
    oracle.reset(scene, 0)
    for views in ([0, 1], [0, 1, 12], [3, 4, 19, 22, 8]):
        st = _state(scene, views)
        fast = oracle.score(st)
        slow = naive_rri(st)
        assert np.allclose(fast, slow, rtol=1e-6, atol=1e-9), np.abs(fast - slow).max()
        assert np.all(fast[views] <= 1e-12)  # a captured view adds nothing
        assert np.all(fast <= 1.0)


def test_random_is_seeded_and_uniform_spreads(house_scene):
    a, b = make_scorer("random"), make_scorer("random")
    a.reset(house_scene, 3)
    b.reset(house_scene, 3)
    st = _state(house_scene, [0, 1])
    assert np.array_equal(a.score(st), b.score(st))
    u = make_scorer("uniform").score(st)
    pos = house_scene.candidates.positions
    best = int(np.argmax(u))
    assert np.isclose(u[best], np.linalg.norm(pos[:, None] - pos[[0, 1]][None], axis=2).min(axis=1).max())


def test_unknown_policy_is_refused_by_name():
    with pytest.raises(InputError, match="unknown policy 'foo'; choose one of: " + ", ".join(tuple(SCORERS))):
        make_scorer("foo")


def test_scorers_without_ground_truth_read_the_planning_cloud(two_grid_scene):
    from nbvplan.features import FeatureConfig, candidate_features, view_features

    scene = two_grid_scene
    st = _state(scene, [0, 7, 13])
    cs = scene.candidates
    k = cs.intrinsics
    cov = make_scorer("coverage").score(st)
    coarse = coverage_counts(st.score_recon.points, scene.score_voxel_size, cs.poses, k)
    fine = coverage_counts(st.recon.points, scene.voxel_size, cs.poses, k)
    assert np.array_equal(cov, k.width * k.height - coarse) and not np.array_equal(coarse, fine)
    cfg = FeatureConfig(32, 8)
    got = candidate_features(st, cfg)
    sr = st.score_recon
    ref = view_features(sr.points, sr.normals, sr.visibility, 3, scene.score_voxel_size, cs.poses, cs.targets, k, cfg)
    assert np.array_equal(got.grid, ref.grid) and np.array_equal(got.empty, ref.empty)
