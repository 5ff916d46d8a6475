import numpy as np
import pytest

from nbvplan.camera import Intrinsics, backproject, check_pose, look_at, pixel_directions, project
from nbvplan.errors import InputError


def test_from_fov_centres_the_principal_point():
    k = Intrinsics.from_fov(640, 480, 90.0)
    assert k.cx == pytest.approx(319.5) and k.cy == pytest.approx(239.5)
    assert k.fx == pytest.approx(320.0) and k.fy == k.fx


@pytest.mark.parametrize("pos", [(5, 0, 1), (-3, 4, 2), (0.1, -6, 5), (2, 2, -1)])
def test_look_at_is_rigid_opencv_and_level(pos):
    target = np.array([0.3, -0.2, 0.5])
    pose = look_at(np.array(pos, float), target)
    rot = pose[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    forward = (target - pose[:3, 3]) / np.linalg.norm(target - pose[:3, 3])
    assert np.allclose(rot[:, 2], forward)
    assert abs(rot[2, 0]) < 1e-12  # x (right) is horizontal
    assert rot[2, 1] < 0  # y points down in the world
    check_pose(pose)


def test_look_at_straight_down_does_not_degenerate():
    pose = look_at(np.array([0, 0, 10.0]), np.zeros(3))
    assert np.allclose(pose[:3, 2], [0, 0, -1]) and np.isclose(np.linalg.det(pose[:3, :3]), 1.0)


def test_backproject_then_project_returns_the_pixels():
    k = Intrinsics.from_fov(40, 30, 70.0)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 9.0, size=(30, 40))
    depth[rng.random((30, 40)) < 0.2] = 0.0  # missing returns are skipped
    pose = look_at(np.array([3.0, -2.0, 1.5]), np.array([0.0, 0.0, 0.5]))
    points, pix = backproject(depth, pose, k)
    assert len(points) == int((depth > 0).sum())
    uv, z = project(points, pose, k)
    assert np.allclose(uv, pix, atol=1e-9)
    assert np.allclose(z, depth[pix[:, 1], pix[:, 0]])


def test_pixel_directions_have_unit_z_and_hit_the_principal_point():
    k = Intrinsics(fx=100, fy=120, cx=2.0, cy=1.0, width=5, height=3)
    d = pixel_directions(k)
    assert d.shape == (3, 5, 3) and np.all(d[..., 2] == 1.0)
    assert np.allclose(d[1, 2], [0, 0, 1])
    assert np.allclose(d[0, 4], [(4 - 2) / 100, (0 - 1) / 120, 1])


@pytest.mark.parametrize(
    "bad",
    [np.eye(3), np.diag([1, 1, 2, 1.0]), np.diag([1, -1, 1, 1.0]), np.full((4, 4), np.nan)],
)
def test_check_pose_refuses_non_rigid(bad):
    with pytest.raises(InputError):
        check_pose(bad)
