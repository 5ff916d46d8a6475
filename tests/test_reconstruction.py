import numpy as np

from nbvplan.reconstruction import Reconstruction


def test_voxel_keys_and_centres_round_trip(block_scene):
    grid = block_scene.grid
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, size=(1000, 3))
    keys = grid.keys(pts)
    centres = grid.centers(keys)
    assert np.all(np.abs(centres - pts) <= grid.size / 2 + 1e-12)
    assert np.array_equal(grid.keys(centres), keys)


def test_incremental_fusion_equals_a_rebuild(house_scene):
    order = [0, 5, 11, 17, 23, 3]
    recon = Reconstruction(house_scene.grid)
    seen = set()
    for i in order:
        obs = house_scene.observation(i)
        before = len(recon)
        new = recon.fuse(obs)
        assert len(recon) == before + int(new.sum())
        assert set(obs.keys[new].tolist()).isdisjoint(seen)
        seen |= set(obs.keys.tolist())
        assert np.all(np.diff(recon.keys) > 0)
    frames = [house_scene.render(i) for i in order]
    ref = Reconstruction.rebuild(frames, house_scene.grid)
    assert np.array_equal(recon.keys, ref.keys)
    assert np.array_equal(recon.visibility, ref.visibility)
    assert np.array_equal(recon.count, ref.count)
    assert np.allclose(recon.normal_sum, ref.normal_sum) and np.allclose(recon.depth_sum, ref.depth_sum)
    assert recon.visibility.max() <= len(order) and recon.visibility.min() >= 1
    n = recon.normals
    assert np.allclose(np.linalg.norm(n[np.linalg.norm(recon.normal_sum, axis=1) > 0], axis=1), 1.0)


def test_points_lie_near_the_surface(block_scene):
    recon = Reconstruction(block_scene.grid)
    recon.fuse(block_scene.observation(4))
    d = block_scene.gt.index.distances(recon.points)
    assert d.max() < 2 * block_scene.voxel_size


def test_the_planning_cloud_is_the_same_views_fused_into_the_coarser_grid(two_grid_scene):
    from nbvplan.state import PlanState

    scene = two_grid_scene
    assert np.isclose(scene.score_voxel_size, 2 * scene.voxel_size) and scene.score_grid is not scene.grid
    order = [0, 5, 11, 17]
    st = PlanState.start(scene, order)
    frames = [scene.render(i) for i in order]
    for recon, grid in ((st.recon, scene.grid), (st.score_recon, scene.score_grid)):
        ref = Reconstruction.rebuild(frames, grid)
        assert recon.grid is grid
        assert np.array_equal(recon.keys, ref.keys) and np.array_equal(recon.visibility, ref.visibility)
        assert np.array_equal(recon.count, ref.count) and np.allclose(recon.normal_sum, ref.normal_sum)
    # Every pixel lands in one voxel of each grid; the coarse grid has fewer voxels.
    assert st.recon.count.sum() == st.score_recon.count.sum()
    assert len(st.score_recon) < len(st.recon)


def test_one_grid_when_the_planning_voxel_is_not_coarser(house_scene):
    from nbvplan.state import PlanState

    # SMALL's reconstruction voxel (1/80 of the diagonal) is coarser than the planning default (1/200):
    # the planning voxel is raised to it and both clouds are one.
    assert house_scene.score_voxel_size == house_scene.voxel_size and house_scene.score_grid is house_scene.grid
    st = PlanState.start(house_scene, [0, 5])
    assert st.score_recon is st.recon and house_scene.score_observation(5) is house_scene.observation(5)
