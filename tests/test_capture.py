import numpy as np

from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.simulated import SimulatedSensor

from .conftest import box_mesh


def test_depth_of_a_facing_wall_is_its_distance_and_normals_face_the_camera():
    wall = box_mesh((-5, 3.0, -5), (5, 3.5, 5))  # front face at y = 3
    sensor = SimulatedSensor(wall)
    k = Intrinsics.from_fov(33, 21, 60.0)
    pose = look_at(np.array([0.0, -2.0, 0.0]), np.array([0.0, 3.0, 0.0]))
    frame = sensor.render(pose, k)
    assert frame.depth.shape == (21, 33) and frame.normals.shape == (21, 33, 3)
    # Depth is camera z, so the whole fronto-parallel wall is at 5 m, edge pixels included.
    assert np.allclose(frame.depth, 5.0, atol=1e-5)
    assert np.allclose(frame.normals, [0.0, -1.0, 0.0], atol=1e-6)


def test_misses_have_zero_depth():
    sensor = SimulatedSensor(box_mesh((-0.1, 4.9, -0.1), (0.1, 5.1, 0.1)))
    k = Intrinsics.from_fov(31, 31, 60.0)
    frame = sensor.render(look_at(np.zeros(3), np.array([0, 5.0, 0])), k)
    assert frame.depth[15, 15] > 0 and frame.depth[0, 0] == 0
    assert np.all(frame.normals[frame.depth == 0] == 0)


def test_rays_are_the_float32_rounding_of_origins_and_directions():
    from nbvplan.capture.simulated import _rays

    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(1000, 3))
    origin = np.array([0.1, 1.0 / 3.0, 2.0 / 7.0])
    rays = _rays(np.broadcast_to(origin, dirs.shape), dirs)
    assert rays.dtype == np.float32 and rays.shape == (1000, 6)
    assert np.array_equal(rays, np.concatenate([np.broadcast_to(origin, dirs.shape), dirs], axis=1).astype(np.float32))
    origins = rng.normal(size=(1000, 3))  # one origin per ray, as the visibility tests give
    assert np.array_equal(_rays(origins, dirs), np.concatenate([origins, dirs], axis=1).astype(np.float32))
    assert np.array_equal(_rays(origin, dirs), rays)  # a single (3,) origin is broadcast


def test_normals_face_the_camera_from_inside_a_box():
    """From inside, every face's stored normal points away from the camera: render flips them."""
    sensor = SimulatedSensor(box_mesh((-2, -2, -2), (2, 2, 2)))
    k = Intrinsics.from_fov(24, 24, 90.0)
    pose = look_at(np.zeros(3), np.array([1.0, 0.5, 0.2]))
    frame = sensor.render(pose, k)
    assert np.all(frame.depth > 0)
    from nbvplan.camera import pixel_directions

    view = pixel_directions(k) @ pose[:3, :3].T
    assert np.all(np.einsum("hwi,hwi->hw", frame.normals, view) < 0)
    assert frame.normals.dtype == np.float32 and frame.depth.dtype == np.float32
