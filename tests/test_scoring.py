import numpy as np
import pytest

from nbvplan.errors import InputError
from nbvplan.raster import coverage_counts, nearest_point_index
from nbvplan.scoring import SCORERS, make_scorer
from nbvplan.scoring.oracle import _completeness, naive_rri
from nbvplan.state import PlanState


def _state(scene, views):
    return PlanState.start(scene, views)


def _footprint_pixels(points, voxel, pose, k):
    """Reference splat, one point at a time in numpy: ``{point: [flat pixel, ...]}`` and each point's depth.

    The float32 arithmetic is the kernels' term by term (``(p - t) @ R``, ``u = fx * x / z + cx``),
    so the footprints agree to the pixel; the loops are plain Python.
    """
    f = np.float32
    p = np.asarray(points, dtype=f)
    rot, t = np.asarray(pose, dtype=f)[:3, :3], np.asarray(pose, dtype=f)[:3, 3]
    d = p - t
    x, y, z = (d[:, 0] * rot[0, a] + d[:, 1] * rot[1, a] + d[:, 2] * rot[2, a] for a in range(3))
    near = f(1e-3)
    zc = np.maximum(z, near)
    u, v = f(k.fx) * x / zc + f(k.cx), f(k.fy) * y / zc + f(k.cy)
    s = np.maximum(f(0.5 * voxel * k.fx) / zc, f(0.5))
    pixels = {}
    for m in np.flatnonzero(z > near):
        cols = [i for i in range(int(np.ceil(u[m] - s[m])), int(np.floor(u[m] + s[m])) + 1) if 0 <= i < k.width]
        rows = [j for j in range(int(np.ceil(v[m] - s[m])), int(np.floor(v[m] + s[m])) + 1) if 0 <= j < k.height]
        if cols and rows:
            pixels[int(m)] = [j * k.width + i for j in rows for i in cols]
    return pixels, z


def _brute_coverage(points, voxel, poses, k):
    out = np.zeros(len(poses), dtype=np.int64)
    for c, pose in enumerate(poses):
        pixels, _ = _footprint_pixels(points, voxel, pose, k)
        out[c] = len({q for px in pixels.values() for q in px})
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
        pixels, z = _footprint_pixels(pts, block_scene.voxel_size, cs.poses[c], cs.intrinsics)
        best = {}
        for point, px in pixels.items():
            for q in px:
                if q not in best or z[point] < z[best[q]]:
                    best[q] = point
        flat = idx[c].reshape(-1)
        assert set(np.flatnonzero(flat >= 0).tolist()) == set(best)
        got = flat[list(best)]
        assert np.array_equal(z[got], z[list(best.values())])  # the nearest depth wins (ties: either point)
        assert got.max() > 0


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


@pytest.mark.parametrize("scene_name", ["house_scene", "two_grid_scene"])
def test_the_oracles_bounded_rows_give_the_rri_of_full_rows_bit_for_bit(scene_name, request):
    """The completeness rows are searched only below the GT distances of the first scored state;
    the RRI is that of every candidate's full distances, bit for bit, also for a later state that
    is not a continuation of the first (its rows are searched again)."""
    scene = request.getfixturevalue(scene_name)
    bounded, full = make_scorer("oracle"), make_scorer("oracle")
    full.bounded = False
    bounded.reset(scene, 0)
    full.reset(scene, 0)
    for views in ([0, 1], [0, 1, 12], [3, 4, 19, 22, 8], [5]):
        st = _state(scene, views)
        assert np.array_equal(bounded.score(st), full.score(st)), views
    assert np.isinf(bounded.comp).any()  # the search stopped at the bounds somewhere
    assert np.isfinite(full.comp).all()


def test_the_oracles_union_distances_are_each_views_own_bit_for_bit(samples_accuracy_scene, house_scene):
    """The oracle computes each voxel's accuracy distance once over the union of the candidates'
    voxels; every view's share of it is what the scene gives for that view alone, to the bit (both
    the mesh-surface and the nearest-sample accuracy)."""
    for scene in (house_scene, samples_accuracy_scene):
        oracle = make_scorer("oracle")
        oracle.reset(scene, 0)
        for i in range(0, len(scene.candidates), 7):
            keys = scene.observation(i).keys
            assert np.array_equal(oracle.acc_u[np.searchsorted(oracle.union, keys)], scene.acc_distances(i)), i


def test_completeness_rows_reduced_a_few_at_a_time_are_numpys_mean_bit_for_bit():
    rng = np.random.default_rng(3)
    for rows in (1, 4, 7, 121):
        comp = rng.exponential(size=(rows, 5003))
        comp[rng.random(comp.shape) < 0.2] = np.inf
        current = rng.exponential(size=5003)
        assert np.array_equal(_completeness(current, comp), np.minimum(current[None, :], comp).mean(axis=1))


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


def test_shipped_weights_by_name_and_the_realsense_ones_extend_the_default(tmp_path, monkeypatch):
    """--weights takes a shipped name where no such file exists, and none takes the sensor's; the
    realsense weights hold the default ones' members bit for bit and two more that decide every
    stage but the third view."""
    import hashlib
    import json
    from pathlib import Path

    from nbvplan.model import check_weights, load_weights, networks
    from nbvplan.scoring.vin import SHIPPED_WEIGHTS, default_weights, resolve_weights

    assert resolve_weights(None) == default_weights() and resolve_weights("default") == default_weights()
    sense = resolve_weights("realsense")
    assert sense == default_weights("realsense") and sense.name == SHIPPED_WEIGHTS["realsense"]
    # None takes the sensor's weights: the D435's noise model its own, any other the default ones
    assert resolve_weights(None, "realsense") == sense and resolve_weights("default", "realsense") == default_weights()
    assert resolve_weights(None, "kinect") == resolve_weights(None, "none") == default_weights()
    assert make_scorer("vin", depth_noise="realsense").weights == sense
    cfg = check_weights(sense)[0]
    assert cfg.members == 6 and [list(s) for s in cfg.member_stages] == [[], [], [2], [2], [], []]
    meta = json.loads(sense.with_suffix(".json").read_text())
    assert meta["added_to"]["sha256"] == hashlib.sha256(default_weights().read_bytes()).hexdigest()
    assert meta["data"]["settings"]["scene"]["depth_noise"] == "realsense" and meta["data"]["settings"]["data"]["scale_to"] == 1.5
    base, grown = networks(load_weights(default_weights()).model), networks(load_weights(sense).model)
    for a, b in zip(base, grown[:4]):
        assert all(np.array_equal(v.numpy(), b.state_dict()[k].numpy()) for k, v in a.state_dict().items())
    monkeypatch.chdir(tmp_path)
    (tmp_path / "realsense").write_text("")  # a file of that name is the user's, not the shipped weights
    assert resolve_weights("realsense") == Path("realsense")
    with pytest.raises(InputError, match="do not exist; give --weights PATH"):
        make_scorer("vin", weights="kinect")
