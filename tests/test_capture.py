import numpy as np

from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture import SimulatedSensor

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
