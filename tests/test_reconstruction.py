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
