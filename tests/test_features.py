import numpy as np
import pytest

from nbvplan.camera import Intrinsics, look_at
from nbvplan.errors import InputError
from nbvplan.features import (
    CHANNELS, POSE_FEATURES, FeatureConfig, hull_counts, mirror_grid, pose_features, raster_intrinsics, view_features,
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


def test_cell_depth_is_the_nearest_surface_in_each_cell_by_hand():
    """``view_features(cell_depth=True)``: the camera-z of the nearest covered pixel per cell, +inf
    for an empty cell; the features themselves are those without it, bit for bit."""
    k = Intrinsics.from_fov(256, 256, 60.0)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 4.0]), up=np.array([0.0, -1.0, 0.0]))  # camera frame = world frame
    far = _plane()  # z = 4, around the optical axis
    near = _plane(n=10, z=3.0) + [0.3, 0.3, 0.0]  # a small patch in front of it, off the axis
    pts = np.concatenate([far, near])
    normals = np.tile([0.0, 0.0, -1.0], (len(pts), 1))
    vis = np.ones(len(pts), dtype=int)
    args = (pts, normals, vis, 2, 0.02, pose[None], np.array([[0.0, 0.0, 4.0]]), k, FeatureConfig(64, 16))
    plain, f = view_features(*args), view_features(*args, cell_depth=True)
    assert plain.cell_depth is None and np.array_equal(plain.grid, f.grid) and np.array_equal(plain.empty, f.empty)
    d = f.cell_depth[0]
    assert d.shape == (16, 16) and d.dtype == np.float32
    covered = f.grid[0, 5] > 0
    assert np.all(np.isinf(d[~covered])) and np.all(np.isfinite(d[covered]))
    assert set(np.unique(np.round(d[covered], 4))) == {3.0, 4.0}  # only the two planes' depths
    # the patch's cells: right of and below the centre in the image (x right, y down), at z = 3
    u = (k.fx * 0.3 / 3.0 + k.cx) / 256 * 16
    assert d[int(u), int(u)] == pytest.approx(3.0) and d[6, 6] == pytest.approx(4.0)
    empty = view_features(_plane(z=-4.0), normals[:3600], vis[:3600], 2, 0.02, pose[None], np.zeros((1, 3)), k, FeatureConfig(32, 8), cell_depth=True)
    assert empty.cell_depth.shape == (1, 8, 8) and np.all(np.isinf(empty.cell_depth))


def test_empty_view_and_bad_sizes():
    k = Intrinsics.from_fov(64, 64, 60.0)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 4.0]), up=np.array([0.0, -1.0, 0.0]))
    behind = _plane(z=-4.0)  # behind the camera: nothing projects
    f = view_features(behind, np.tile([0, 0, 1.0], (len(behind), 1)), np.ones(len(behind)), 2, 0.02, pose[None], np.array([[0, 0, 4.0]]), k, FeatureConfig(32, 8))
    assert np.all(f.grid == 0) and f.empty.tolist() == [[0.0, 1.0]]
    with pytest.raises(InputError, match="divide"):
        view_features(behind, behind, np.ones(len(behind)), 2, 0.02, pose[None], np.zeros((1, 3)), k, FeatureConfig(30, 8))


def test_mirrored_features_are_the_features_of_the_mirrored_scene():
    """VIN's mirror pass: a view of a cloud mirrored in the camera's x gives the mirrored grid."""
    k = Intrinsics.from_fov(256, 256, 60.0)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, 4.0]), up=np.array([0.0, -1.0, 0.0]))  # camera frame = world frame
    rng = np.random.default_rng(3)
    xy = rng.uniform(-1.6, 1.6, size=(20000, 2))
    xy = xy[np.hypot(xy[:, 0] - 0.5, xy[:, 1]) > 0.4]  # a hole off centre: the scene is not symmetric
    z = 4.0 + 0.3 * np.sin(3.0 * xy[:, 0] + 1.0) * np.cos(2.0 * xy[:, 1])
    pts = np.column_stack([xy, z])
    normals = rng.normal(size=pts.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    vis = rng.integers(1, 5, size=len(pts))
    flip = np.array([-1.0, 1.0, 1.0])
    cfg = FeatureConfig(128, 32)
    target = np.array([[0.0, 0.0, 4.0]])
    f = view_features(pts, normals, vis, 4, 0.02, pose[None], target, k, cfg)
    m = view_features(pts * flip, normals * flip, vis, 4, 0.02, pose[None], target, k, cfg)
    assert not np.allclose(f.grid, m.grid, atol=1e-3)  # the scene is not its own mirror image
    # One pass on the mirrored scene is the mirrored grid (to float rounding), with the same F_empty.
    assert np.allclose(mirror_grid(f.grid), m.grid, atol=1e-5)
    assert np.array_equal(f.empty, m.empty)
    # numpy and torch agree, and mirroring twice is the identity.
    import torch

    assert np.array_equal(mirror_grid(torch.as_tensor(f.grid)).numpy(), mirror_grid(f.grid))
    assert np.array_equal(mirror_grid(mirror_grid(f.grid)), f.grid)


def test_pose_features_by_hand():
    """F_pose of four candidates on a sphere of radius 4 around a scene of radius 2."""
    center, radius = np.array([1.0, 1.0, 0.0]), 2.0
    cand = center + np.array([[4.0, 0, 0], [-4.0, 0, 0], [0, 0, 4.0], [0, 4.0, 0]])
    none = pose_features(cand, np.zeros((0, 3)), center, radius)
    assert none.shape == (4, POSE_FEATURES) and none.dtype == np.float32
    assert (none[:, :3] == -1).all() and (none[:, 3] == 0).all() and (none[:, 6] == 4).all()
    # One capture at half the distance in candidate 0's direction: cosines 1, -1, 0, 0; the
    # second and third largest are padding; radius 2 (4 / 2); elevation 1 only straight up.
    one = pose_features(cand, center + np.array([[2.0, 0, 0]]), center, radius)
    assert np.allclose(one[:, 0], [1, -1, 0, 0], atol=1e-6) and (one[:, 1:3] == -1).all()
    assert np.allclose(one[:, 3], one[:, 0]) and np.allclose(one[:, 4], 2.0) and np.allclose(one[:, 5], [0, 0, 1, 0])
    assert np.allclose(one[:, 6], [1.0, 3.0, np.sqrt(20.0) / 2, np.sqrt(20.0) / 2])
    # Two captures: sorted cosines and their mean; the order of the captures does not matter.
    caps = center + np.array([[0, 0, 3.0], [3.0, 0, 0]])
    two = pose_features(cand, caps, center, radius)
    assert np.allclose(two[:, :2], [[1, 0], [0, -1], [1, 0], [0, 0]], atol=1e-6) and (two[:, 2] == -1).all()
    assert np.allclose(two[:, 3], [0.5, -0.5, 0.5, 0.0], atol=1e-6)
    assert np.allclose(pose_features(cand, caps[::-1], center, radius), two)
    # Mirrored through the vertical plane x = 1 (through the centre), nothing changes.
    flip = np.array([-1.0, 1.0, 1.0])
    assert np.allclose(pose_features((cand - center) * flip + center, (caps - center) * flip + center, center, radius), two, atol=1e-6)
