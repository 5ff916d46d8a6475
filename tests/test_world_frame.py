"""Any world frame: ``--up auto`` finds gravity, and the next view does not depend on the frame the poses are in."""

from pathlib import Path

import numpy as np
import pytest

from nbvplan.budget import Budget
from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.frame import Frame, FrameSet
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.errors import InputError
from nbvplan.survey import NextConfig, next_document, next_view
from nbvplan.world_frame import world_frame

from .conftest import box_mesh, merge

K = Intrinsics.from_fov(48, 36, 60.0)


def _rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _tilted(pose: np.ndarray, rng, max_deg: float) -> np.ndarray:
    """``pose`` turned about its own camera axes by random angles up to ``max_deg`` (roll and pitch)."""
    from scipy.spatial.transform import Rotation

    angles = rng.uniform(-max_deg, max_deg, size=3) / np.sqrt(3)
    out = pose.copy()
    out[:3, :3] = pose[:3, :3] @ Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    return out


def _capture(seed: int, tilt_deg: float, ground: bool = True, views: int = 4) -> FrameSet:
    rng = np.random.default_rng(seed)
    parts = [box_mesh((-1, -0.7, 0), (1, 0.7, 1.4)), box_mesh((2.0, 1.0, 0), (2.6, 1.6, 0.5))]
    if ground:
        parts.append(box_mesh((-8, -8, -0.1), (8, 8, 0.0)))
    sensor = SimulatedSensor(merge(*parts))
    frames = []
    for i in range(views):
        a = 2 * np.pi * (i + rng.uniform(0, 0.3)) / views
        pose = look_at([4.0 * np.cos(a), 4.0 * np.sin(a), rng.uniform(1.5, 3.0)], [0.0, 0.0, 0.6])
        frames.append(sensor.render(_tilted(pose, rng, tilt_deg), K))
    return FrameSet(frames, source=Path(f"capture{seed}"))


def _turned(fs: FrameSet, q: np.ndarray) -> FrameSet:
    m = np.eye(4)
    m[:3, :3] = q
    frames = [Frame(f.depth, (f.normals.astype(np.float64) @ q.T).astype(np.float32), m @ f.pose, f.intrinsics) for f in fs.frames]
    return FrameSet(frames, fs.source)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_estimated_up_is_within_2_degrees_with_cameras_tilted_up_to_20(seed):
    fs = _capture(seed, tilt_deg=20.0)
    q = _rotation(np.random.default_rng(100 + seed))
    wf = world_frame(_turned(fs, q), "auto")
    truth = q @ [0.0, 0.0, 1.0]
    assert np.degrees(np.arccos(np.clip(wf.up @ truth, -1, 1))) < 2.0
    assert wf.method == "cameras + floor plane" and wf.ground is not None
    assert abs(wf.ground.offset - (q @ [0, 0, 0]) @ truth) < 0.05  # the ground is z = 0


def test_cameras_alone_give_a_rough_up_and_one_frame_without_a_plane_asks_for_up():
    fs = _capture(3, tilt_deg=5.0, ground=False, views=6)
    wf = world_frame(fs, "auto")
    assert wf.up @ [0, 0, 1] > np.cos(np.radians(25.0))  # cameras look down at ~20 deg: only roughly level
    one = FrameSet(fs.frames[:1], fs.source)
    wf1 = None
    try:
        wf1 = world_frame(one, "auto")
    except InputError as exc:
        assert "--up" in str(exc)
    if wf1 is not None:  # a flat box top may still give a plane; then it must be level
        assert wf1.method == "cameras + floor plane" and wf1.up @ [0, 0, 1] > np.cos(np.radians(2.0))


@pytest.mark.parametrize("policy", ["coverage", "vin"])
def test_next_view_is_the_same_in_a_rotated_tilted_world(policy):
    fs = _capture(4, tilt_deg=10.0)
    q = _rotation(np.random.default_rng(7))
    cfg = NextConfig(policy=policy, up="auto", budget=Budget(fly="recon"))  # shells around an object: through space not seen yet
    a = next_view(fs, cfg)
    b = next_view(_turned(fs, q), cfg)
    assert a.choice is not None and a.choice == b.choice
    da, db = next_document(a, fs, cfg), next_document(b, _turned(fs, q), cfg)
    pa, pb = np.array(da["next"]["camera_to_world"]), np.array(db["next"]["camera_to_world"])
    assert np.allclose(pb[:3, :3], q @ pa[:3, :3], atol=1e-6) and np.allclose(pb[:3, 3], q @ pa[:3, 3], atol=1e-6)
    # the views are level in the estimated frame: above the ground, looking at the object
    up = np.array(db["world_frame"]["up"])
    assert pb[:3, 3] @ up > 0.5


def test_named_axes_turn_that_axis_onto_z():
    fs = _capture(5, tilt_deg=0.0)
    for axis, q in {"y": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0.0]]), "-x": np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0.0]])}.items():
        turned = _turned(fs, q)  # the world's +Z is now the input's `axis`
        wf = world_frame(turned, axis)
        assert np.allclose(wf.rotation @ (q @ [0, 0, 1]), [0, 0, 1])
        assert wf.ground is not None


def test_a_level_frames_normals_are_turned_only_where_read_and_hash_alike_either_way():
    from nbvplan.fusion_cache import frame_digest
    from nbvplan.world_frame import WorldFrame

    sensor = SimulatedSensor(box_mesh((-1, -1, 0), (1, 1, 1.5)))
    f = sensor.render(look_at(np.array([3.0, -2.0, 1.5]), np.array([0.0, 0.0, 0.5])), K)
    rot = _rotation(np.random.default_rng(4))
    wf = WorldFrame(rot[2].copy(), rot, "given", None)
    (a,), (b,) = wf.level(FrameSet([f], Path("x"))).frames, wf.level(FrameSet([f], Path("x"))).frames
    assert "normals" not in a.__dict__  # levelling turned nothing
    before = frame_digest(a)
    assert np.array_equal(a.normals, (f.normals.astype(np.float64) @ rot.T).astype(np.float32))
    assert frame_digest(a) == before == frame_digest(b)  # the same frame, turned or not
    assert np.array_equal(a.world_points[0], b.world_points[0])
