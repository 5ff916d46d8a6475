import numpy as np
import pytest

from nbvplan.camera import Intrinsics, look_at
from nbvplan.errors import InputError
from nbvplan.features import (
    CHANNELS,
    FeatureConfig,
    hull_counts,
    raster_intrinsics,
    view_features,
)


def test_hull_counts_tell_holes_from_unseen_space():
    mask = np.zeros((1, 10, 10), dtype=bool)
    mask[0, 2:8, 2:8] = True
    mask[0, 4:6, 4:6] = False  # a 2x2 hole inside a 6x6 square
    assert hull_counts(mask).tolist() == [[4, 64]]
    empty = np.zeros((1, 5, 7), dtype=bool)
    assert hull_counts(empty).tolist() == [[0, 35]]
    line = np.zeros((1, 6, 6), dtype=bool)
    line[0, 3, 1:5] = True  # no area: nothing inside
    assert hull_counts(line).tolist() == [[0, 32]]


def _qhull_counts(mask):
    """The reference: every pixel tested against the facets of Qhull's hull of the covered pixels."""
    from scipy.spatial import ConvexHull, QhullError

    c, h, w = mask.shape
    jj, ii = np.mgrid[0:h, 0:w]
    pix = np.stack([ii.ravel(), jj.ravel()], axis=1).astype(np.float64)
    out = np.zeros((c, 2), dtype=np.int64)
    for k in range(c):
        empty = ~mask[k].ravel()
        jy, ix = np.nonzero(mask[k])
        try:
            eq = ConvexHull(np.stack([ix, jy], 1).astype(np.float64)).equations
            inside = np.all(pix @ eq[:, :2].T + eq[:, 2] <= 1e-9, axis=1)
        except (QhullError, ValueError):
            inside = mask[k].ravel()
        out[k] = (int((empty & inside).sum()), int((empty & ~inside).sum()))
    return out


def test_hull_counts_equal_qhull_on_random_masks():
    rng = np.random.default_rng(0)
    masks = []
    yy, xx = np.mgrid[0:40, 0:37]
    for t in range(120):
        if t % 3 == 0:
            m = rng.random((40, 37)) < rng.uniform(0.01, 0.5)
        elif t % 3 == 1:
            cy, cx, r = rng.uniform(5, 35), rng.uniform(5, 32), rng.uniform(1, 15)
            m = ((yy - cy) ** 2 + (xx - cx) ** 2 < r * r) & (rng.random((40, 37)) < 0.9)
        else:
            m = np.zeros((40, 37), dtype=bool)
            m[rng.integers(0, 40), rng.integers(0, 37)] = True
            m[rng.integers(0, 40), rng.integers(0, 37)] = True
        masks.append(m)
    masks = np.stack(masks)
    assert np.array_equal(hull_counts(masks), _qhull_counts(masks))


def test_raster_intrinsics_keep_the_field_of_view():
    k = Intrinsics.from_fov(512, 512, 60.0)
    r = raster_intrinsics(k, 128)
    assert r.width == 128 and r.fx == pytest.approx(k.fx / 4) and r.cx == pytest.approx(63.5)


def _plane(n=60, z=4.0, spacing=0.02):
    g = (np.arange(n) - n / 2) * spacing
    x, y = np.meshgrid(g, g)
    pts = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    return pts


def test_features_of_a_facing_plane_by_hand():
    k = Intrinsics.from_fov(256, 256, 60.0)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 4.0]), up=np.array([0.0, -1.0, 0.0]))  # camera frame = world frame
    assert np.allclose(pose[:3, :3], np.eye(3))
    pts = _plane()
    normals = np.tile([0.0, 0.0, -1.0], (len(pts), 1))
    vis = np.full(len(pts), 2)
    f = view_features(pts, normals, vis, 4, 0.02, pose[None], np.array([[0.0, 0.0, 4.0]]), k, FeatureConfig(64, 16))
    assert f.grid.shape == (1, CHANNELS, 16, 16) and f.base == 4.0
    share = f.grid[0, 5]
    full = share == 1.0
    assert full.sum() > 0 and share.max() == 1.0 and share.min() == 0.0
    # Fully covered cells: camera-frame normal (0, 0, -1), visibility 2/4, depth / target distance 1, no variance.
    assert np.allclose(f.grid[0, 0:3, full], [0, 0, -1], atol=1e-6)
    assert np.allclose(f.grid[0, 3, full], 0.5) and np.allclose(f.grid[0, 4, full], 1.0, atol=1e-6)
    assert np.allclose(f.grid[0, 6:, full], 0.0, atol=1e-6)
    # A solid square: no hole inside its hull; the rest of the image is unseen space.
    inside, outside = f.empty[0]
    assert inside == 0.0 and 0.0 < outside < 1.0


def test_empty_view_and_bad_sizes():
    k = Intrinsics.from_fov(64, 64, 60.0)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 4.0]), up=np.array([0.0, -1.0, 0.0]))
    behind = _plane(z=-4.0)  # behind the camera: nothing projects
    f = view_features(behind, np.tile([0, 0, 1.0], (len(behind), 1)), np.ones(len(behind)), 2, 0.02, pose[None], np.array([[0, 0, 4.0]]), k, FeatureConfig(32, 8))
    assert np.all(f.grid == 0) and f.empty.tolist() == [[0.0, 1.0]]
    with pytest.raises(InputError, match="divide"):
        view_features(behind, behind, np.ones(len(behind)), 2, 0.02, pose[None], np.zeros((1, 3)), k, FeatureConfig(30, 8))




def test_pooled_features_equal_a_numpy_pooling_of_the_zbuffer(house_scene):
    """The fused kernel's grids against gathering the z-buffer's points and pooling them in numpy."""
    from nbvplan.raster import nearest_point_index
    from nbvplan.state import PlanState

    st = PlanState.start(house_scene, [0, 7, 13])
    rec, cs = st.score_recon, house_scene.candidates
    cfg = FeatureConfig(32, 8)
    got = view_features(rec.points, rec.normals, rec.visibility, st.views, house_scene.score_voxel_size, cs.poses, cs.targets, cs.intrinsics, cfg)
    idx = nearest_point_index(rec.points, house_scene.score_voxel_size, cs.poses, raster_intrinsics(cs.intrinsics, cfg.raster))
    r, g, k = cfg.raster, cfg.grid, cfg.raster // cfg.grid
    for c in range(0, len(cs.poses), 7):
        rot, t = cs.poses[c, :3, :3], cs.poses[c, :3, 3]
        dist = np.linalg.norm(cs.targets[c] - t)
        m = idx[c]
        cov = m >= 0
        p = rec.points[m.clip(0)]
        feats = np.concatenate([rec.normals[m.clip(0)] @ rot, (rec.visibility[m.clip(0)] / st.views)[..., None], (((p - t) @ rot[:, 2]) / dist)[..., None]], axis=2)
        cells = lambda a: a.reshape(g, k, g, k, *a.shape[2:]).sum(axis=(1, 3))  # noqa: E731
        n = cells(cov.astype(float))
        mean = cells(feats * cov[..., None]) / np.maximum(n, 1)[..., None]
        var = np.maximum(cells(feats**2 * cov[..., None]) / np.maximum(n, 1)[..., None] - mean**2, 0)
        want = np.concatenate([mean, (n / k**2)[..., None], var], axis=2).transpose(2, 0, 1)
        assert np.allclose(got.grid[c], want, atol=1e-6), np.abs(got.grid[c] - want).max()
        assert np.array_equal(got.empty[c] * r * r, hull_counts(cov[None])[0].astype(np.float32))
    assert got.grid[:, 5].max() == 1.0
