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

from .conftest import box_mesh, merge, rock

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
    assert wf.method in ("image rows + ground plane", "ground plane") and wf.ground is not None
    assert abs(wf.ground.offset - (q @ [0, 0, 0]) @ truth) < 0.05  # the ground is z = 0


def test_cameras_alone_give_up_and_one_frame_without_a_plane_asks_for_up():
    fs = _capture(3, tilt_deg=5.0, ground=False, views=6)
    wf = world_frame(fs, "auto")
    assert wf.up @ [0, 0, 1] > np.cos(np.radians(5.0))  # the image rows of 6 cameras around: rolls under 3 deg
    sensor = SimulatedSensor(rock(2))  # one frame of a rock: no plane, and one camera's rows leave its pitch open
    one = FrameSet([sensor.render(look_at([3.0, -1.0, 2.0], [0.0, 0.0, 0.4]), K_DRONE)], Path("one"))
    with pytest.raises(InputError, match=r"do not determine up \(one frame\).*give --up"):
        world_frame(one, "auto")


def _camera(heading_deg: float, pitch_deg: float, roll_deg: float, target, distance: float) -> np.ndarray:
    """A camera ``distance`` from ``target`` facing ``heading_deg`` (from +x), pitched down and rolled (Z up)."""
    h, p = np.radians(heading_deg), np.radians(pitch_deg)
    forward = np.array([np.cos(h) * np.cos(p), np.sin(h) * np.cos(p), -np.sin(p)])
    pose = look_at(np.asarray(target, float) - distance * forward, np.asarray(target, float))
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    pose[:3, :3] = pose[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # about the optical axis
    return pose


K_DRONE = Intrinsics.from_fov(96, 72, 60.0)


def _drone_capture(seed: int, views: int, apart_deg: float, roll_deg: float, ground: bool) -> tuple[FrameSet, np.ndarray]:
    """Cameras pitched 10 to 80 degrees down at a small building, facing directions ``apart_deg``
    apart, each rolled by up to ``roll_deg`` either way, in a randomly rotated world; and the true up."""
    rng = np.random.default_rng(seed)
    parts = [box_mesh((-1.5, -1.0, 0), (1.5, 1.0, 2.0)), box_mesh((2.0, 1.0, 0), (2.6, 1.6, 0.8))]
    if ground:
        parts.append(box_mesh((-40, -40, -0.1), (40, 40, 0.0)))
    sensor = SimulatedSensor(merge(*parts))
    start = rng.uniform(0, 360)
    frames = []
    for i in range(views):
        pose = _camera(start + i * apart_deg, rng.uniform(10, 80), rng.uniform(-roll_deg, roll_deg), (0.0, 0.0, 1.0), 7.0)
        frames.append(sensor.render(pose, K_DRONE))
    q = _rotation(rng)
    return _turned(FrameSet(frames, source=Path(f"drone{seed}")), q), q @ [0.0, 0.0, 1.0]


def _error_deg(up, truth) -> float:
    return float(np.degrees(np.arccos(np.clip(np.asarray(up) @ truth, -1, 1))))


@pytest.mark.parametrize("seed", range(6))
def test_up_from_pitched_rolled_cameras_with_the_ground_in_view_is_within_3_degrees(seed):
    fs, truth = _drone_capture(seed, views=3 + seed % 3, apart_deg=30.0 + 10 * seed, roll_deg=5.0, ground=True)
    wf = world_frame(fs, "auto")
    assert _error_deg(wf.up, truth) < 3.0
    assert wf.method.endswith("ground plane") and wf.ground is not None and abs(wf.ground.height(np.zeros(3))) < 0.1
    assert wf.uncertainty["roll_spread_deg"] is not None and wf.uncertainty["cue_angle_deg"] is not None


@pytest.mark.parametrize("seed", range(6))
def test_up_from_pitched_cameras_without_ground_facing_30_degrees_apart_is_within_3_degrees(seed):
    fs, truth = _drone_capture(10 + seed, views=4, apart_deg=30.0 + 5 * seed, roll_deg=2.0, ground=False)
    wf = world_frame(fs, "auto")
    assert _error_deg(wf.up, truth) < 3.0 and wf.method == "image rows"
    assert _error_deg(wf.up, truth) < 3.0 * wf.uncertainty["sigma_deg"]


@pytest.mark.parametrize("seed", range(3))
def test_two_level_drone_views_10_degrees_apart_give_up_within_2_degrees(seed):
    fs, truth = _drone_capture(20 + seed, views=2, apart_deg=10.0, roll_deg=0.0, ground=seed == 0)
    wf = world_frame(fs, "auto")
    assert _error_deg(wf.up, truth) < 2.0
    assert wf.uncertainty["roll_spread_deg"] is None and wf.uncertainty["roll_assumed_deg"] == 0.5  # two cameras: nothing to measure


def test_two_nearly_parallel_rolled_views_without_ground_ask_for_up_and_say_how_unsure():
    fs, _ = _drone_capture(30, views=2, apart_deg=1.0, roll_deg=2.0, ground=False)
    with pytest.raises(InputError, match=r"\(uncertainty \d+ deg, over 10: the cameras face one way or roll\).*give --up"):
        world_frame(fs, "auto")


def test_the_rows_uncertainty_covers_the_error_it_states():
    """Over many random captures with rolls as assumed (or measured), the error lies within 3 stated sigmas."""
    from nbvplan.world_frame import ROLL_SIGMA_DEG, up_from_rows

    rng = np.random.default_rng(0)
    covered = []
    for trial in range(400):
        views = 2 + trial % 5
        roll = ROLL_SIGMA_DEG if views < 3 else rng.uniform(0.5, 3.0)  # two cameras: the roll assumed
        heads = rng.uniform(0, 360) + np.sort(rng.uniform(0, 120, size=views))
        rot = np.stack([_camera(h, rng.uniform(10, 80), rng.normal(0, roll), (0, 0, 0), 5.0)[:3, :3] for h in heads])
        est = up_from_rows(rot)
        if np.isfinite(est.sigma_deg):
            covered.append(_error_deg(est.up, [0, 0, 1.0]) <= 3 * est.sigma_deg)
    assert np.mean(covered) > 0.95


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


def _room_capture(kind: str, seed: int) -> tuple[FrameSet, np.ndarray]:
    """Frames inside a generated room, in a randomly rotated world: a slow hand-held walk (5 cm
    steps, rolled up to 3 degrees, looking a little down) or a turn in place (8 headings)."""
    from nbvplan.rooms import generate_room

    rng = np.random.default_rng(seed)
    sensor = SimulatedSensor(generate_room(seed, kind="room"))
    k = Intrinsics.from_fov(128, 96, 70.0)
    frames = []
    for i in range(8):
        if kind == "walk":
            heading, at = 20.0 + 2.0 * i, (0.05 * i, 0.0, 1.4)
        else:
            heading, at = 45.0 * i, (0.0, 0.0, 1.4)
        h, p = np.radians(heading), np.radians(rng.uniform(10, 25))
        forward = np.array([np.cos(h) * np.cos(p), np.sin(h) * np.cos(p), -np.sin(p)])
        pose = _camera(heading, np.degrees(p), rng.uniform(-3, 3), np.asarray(at) + forward, 1.0)
        frames.append(sensor.render(pose, k))
    q = _rotation(rng)
    return _turned(FrameSet(frames, source=Path(f"{kind}{seed}")), q), q @ [0.0, 0.0, 1.0]


@pytest.mark.parametrize("kind", ["walk", "turn"])
def test_inside_a_room_a_walk_and_a_turn_in_place_find_up_and_a_safe_next_view(kind):
    fs, truth = _room_capture(kind, 3)
    wf = world_frame(fs, "auto")
    assert _error_deg(wf.up, truth) < 3.0  # from the rows (a turn), or a level plane (a walk facing one way)
    nv = next_view(fs, NextConfig(policy="coverage", budget=Budget(clearance_m=0.3)))
    assert nv.fly == "known-free" and nv.outcome == "next", nv.stop_reason
    if kind == "turn":  # cameras all round inside the room; a walk facing one wall sees too little of it to tell
        assert nv.scene_kind == "interior"
    assert nv.leg["clearance_known_free_m"] >= 0.0
