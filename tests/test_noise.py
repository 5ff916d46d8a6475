"""The simulated depth noise: growth with depth, dropouts, determinism, and the plan it feeds."""

import math

import numpy as np
import pytest

from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.noise import noise_model
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.errors import InputError

from .conftest import box_mesh

K = Intrinsics.from_fov(64, 64, 40.0)


def _wall_frame(distance, tilt_deg=0.0, model="kinect", seed=0):
    """A camera looking at a big wall (the plane y = 0) from ``distance`` m, turned by ``tilt_deg``."""
    sensor = SimulatedSensor(box_mesh((-50, 0, -50), (50, 1, 50)), model, seed)
    t = math.radians(tilt_deg)
    pos = np.array([distance * math.sin(t), -distance * math.cos(t), 0.0])
    return sensor.render(look_at(pos, [0.0, 0.0, 0.0]), K), sensor.render_clean(look_at(pos, [0.0, 0.0, 0.0]), K)


@pytest.mark.parametrize("model", ["kinect", "realsense"])
def test_axial_noise_grows_with_the_square_of_depth(model):
    stds = []
    for z in (1.0, 3.0):
        noisy, clean = _wall_frame(z, model=model)
        ok = noisy.depth > 0
        stds.append(float(np.std(noisy.depth[ok] - clean.depth[ok])))
    m = noise_model(model)
    want = m.sigma_z(np.array([3.0]), np.array([0.0]))[0] / m.sigma_z(np.array([1.0]), np.array([0.0]))[0]
    assert stds[1] / stds[0] == pytest.approx(want, rel=0.2)
    assert stds[0] == pytest.approx(m.sigma_z(np.array([1.0]), np.array([0.0]))[0], rel=0.25)


def test_grazing_angles_and_range_return_nothing():
    steep, _ = _wall_frame(2.0, tilt_deg=80.0)  # 80 deg incidence at the centre: beyond Kinect's 75
    assert (steep.depth > 0).mean() < 0.5
    far, _ = _wall_frame(6.0)  # beyond Kinect's 4 m
    assert not (far.depth > 0).any()
    near, _ = _wall_frame(2.0)
    assert (near.depth > 0).mean() > 0.95


def test_depth_edges_lose_their_returns():
    sensor = SimulatedSensor(box_mesh((-0.3, -0.3, -0.3), (0.3, 0.3, 0.3)), "realsense", 0)
    pose = look_at([0.0, -2.0, 0.0], [0.0, 0.0, 0.0])
    noisy, clean = sensor.render(pose, K), sensor.render_clean(pose, K)
    hit = clean.depth > 0
    # The clean silhouette's border row/column is gone; the inside is kept.
    border = hit & ~np.pad(hit[1:-1, 1:-1] & hit[:-2, 1:-1] & hit[2:, 1:-1] & hit[1:-1, :-2] & hit[1:-1, 2:], 1)
    assert border.any() and not (noisy.depth[border] > 0).any()
    assert (noisy.depth[hit & ~border] > 0).mean() > 0.8


def test_noise_is_fixed_by_seed_and_pose():
    a, _ = _wall_frame(2.0, seed=1)
    b, _ = _wall_frame(2.0, seed=1)
    c, _ = _wall_frame(2.0, seed=2)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.normals, b.normals)
    assert not np.array_equal(a.depth, c.depth)


def test_no_noise_is_the_clean_render_and_unknown_models_are_refused():
    sensor = SimulatedSensor(box_mesh((-1, -1, 0), (1, 1, 1)))
    pose = look_at([3.0, -2.0, 2.0], [0, 0, 0.5])
    assert np.array_equal(sensor.render(pose, K).depth, sensor.render_clean(pose, K).depth)
    with pytest.raises(InputError, match="kinect"):
        noise_model("tof")


def test_noisy_plan_is_worse_but_runs(block_scene):
    from dataclasses import replace

    from nbvplan.policy import plan
    from nbvplan.scene import Scene
    from nbvplan.scoring import make_scorer

    from .conftest import SMALL, fenced_block

    mesh = fenced_block()
    scale = 1.5 / float(np.max(mesh.bounds[1] - mesh.bounds[0]))  # a 1.5 m object: Kinect range
    from nbvplan.mesh import from_arrays

    small = from_arrays(mesh.vertices * scale, mesh.faces, "small_block")
    clean = plan(Scene(small, SMALL), make_scorer("coverage"), 6)
    noisy = plan(Scene(small, replace(SMALL, depth_noise="kinect")), make_scorer("coverage"), 6)
    assert noisy.steps[-1].metrics.accuracy > clean.steps[-1].metrics.accuracy
    assert noisy.steps[-1].metrics.coverage > 50.0
