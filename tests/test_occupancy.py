"""The occupancy map, known-free flight and its routes, the volumetric scorer, interiors and their candidates."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from nbvplan.budget import Budget
from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.frame import FrameSet
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.errors import PlanningError
from nbvplan.mesh import from_arrays
from nbvplan.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from nbvplan.policy import plan
from nbvplan.rooms import generate_room
from nbvplan.scene import Scene
from nbvplan.scoring import make_scorer
from nbvplan.scoring.volumetric import ray_grid, unknown_gain
from nbvplan.state import PlanState
from nbvplan.survey import NextConfig, next_view

from .conftest import SMALL, box_mesh, merge

K = Intrinsics.from_fov(128, 96, 70.0)


def _room(pillar: bool = False):
    """An 8 x 6 x 3 m empty room seen from inside (faces turned inwards), with a 0.8 m pillar in the middle."""
    import trimesh

    shell = trimesh.creation.box(extents=(8.0, 6.0, 3.0))
    shell.invert()
    room = from_arrays(np.asarray(shell.vertices) + [0.0, 0.0, 1.5], np.asarray(shell.faces), "room")
    return merge(room, box_mesh((-0.4, -0.4, 0.0), (0.4, 0.4, 3.0)), name="pillar_room") if pillar else room


def _look_around(sensor, position, yaws=8):
    """Frames from ``position`` looking level in ``yaws`` directions."""
    out = []
    for a in np.linspace(0.0, 2 * np.pi, yaws, endpoint=False):
        pose = look_at(position, position + np.array([np.cos(a), np.sin(a), 0.0]))
        out.append(sensor.render(pose, K))
    return out


def _map(mesh, positions, voxel=0.1, body=0.6):
    sensor = SimulatedSensor(mesh)
    occ = OccupancyMap(np.array([-4.2, -3.2, -0.2]), np.array([4.2, 3.2, 3.2]), voxel, body)
    for p in positions:
        for f in _look_around(sensor, np.asarray(p, dtype=float)):
            occ.integrate(f.depth, f.pose, f.intrinsics)
    return occ, sensor


def test_one_view_frees_the_space_before_the_wall_marks_the_wall_and_leaves_the_rest_unknown():
    sensor = SimulatedSensor(_room())
    occ = OccupancyMap(np.array([-4.2, -3.2, -0.2]), np.array([4.2, 3.2, 3.2]), 0.1, 0.0)
    f = sensor.render(look_at(np.array([-2.0, 0.0, 1.5]), np.array([0.0, 0.0, 1.5])), K)
    occ.integrate(f.depth, f.pose, f.intrinsics)
    state = occ.state_at(np.array([[0.0, 0.0, 1.5], [3.0, 0.0, 1.5], [3.98, 0.0, 1.5], [-3.5, 0.0, 1.5], [5.0, 0.0, 1.5]]))
    assert state.tolist() == [FREE, FREE, OCCUPIED, UNKNOWN, UNKNOWN]  # ahead, ahead, the far wall, behind, outside


def test_clearance_is_a_lower_bound_on_the_distance_to_space_not_known_free():
    occ, _ = _map(_room(pillar=True), [(-3.0, 0.0, 1.5)], voxel=0.2)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-4, -3, 0], [4, 3, 3], size=(400, 3))
    got = occ.clearance(pts)
    s = occ.states()
    blocked = np.argwhere(np.pad(s != FREE, 1, constant_values=True)) - 1  # the outside counts as unknown
    lo = occ.origin + blocked * occ.voxel
    for p, c in zip(pts, got):
        gap = np.maximum(np.maximum(lo - p, p - (lo + occ.voxel)), 0.0)
        exact = float(np.sqrt((gap * gap).sum(axis=1)).min())
        if occ.state_at(p[None])[0] == FREE:
            assert c <= exact + 1e-9
            assert c >= exact - 0.5 * np.sqrt(3) * occ.voxel
        else:
            assert c < 0


def test_the_distance_transform_is_scipys_and_voxel_centres_are_cleared_as_clearance_says():
    from scipy.ndimage import distance_transform_edt

    from nbvplan.grid_kernels import distance_transform

    rng = np.random.default_rng(1)
    for shape, share in [((9, 7, 5), 0.9), ((1, 12, 3), 0.6), ((20, 16, 11), 0.995)]:
        mask = rng.random(shape) < share
        assert np.allclose(distance_transform(mask, 0.3), distance_transform_edt(mask, sampling=0.3), rtol=1e-12, atol=0)
    assert np.isinf(distance_transform(np.ones((3, 4, 2), dtype=bool), 0.1)).all()  # nothing to be near
    occ, _ = _map(_room(pillar=True), [(-3.0, 0.0, 1.5)], voxel=0.2)
    free = np.argwhere(occ.free_mask())
    centres = occ.origin + (free + 0.5) * occ.voxel
    for margin in (0.0, 0.25, 0.5, 0.9):
        want = occ.clearance(centres) >= margin
        assert 0 < want.sum() < len(want) or margin == 0.0
        assert (occ.centres_clear(free, margin) == want).all()
    assert not occ.centres_clear(np.argwhere(~occ.free_mask())[:50], 0.0).any()  # not free: never clear


def test_a_leg_blocked_by_the_pillar_is_routed_around_it_with_its_true_length():
    occ, sensor = _map(_room(pillar=True), [(-3.0, 0.0, 1.5), (0.0, -2.2, 1.5), (3.0, 0.0, 1.5)], voxel=0.1)
    start, goal, margin = np.array([-3.0, 0.0, 1.5]), np.array([3.0, 0.0, 1.5]), 0.3
    assert not occ.segment_clear(start, goal[None], margin)[0]  # the pillar is in the way
    routes = occ.routes(start, margin)
    way = routes.path(goal)
    assert way is not None
    length = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum())
    assert 6.0 < length <= routes.lengths(goal[None])[0] + 1e-9  # longer than straight, no longer than the search's bound
    samples = np.concatenate([a + np.linspace(0, 1, 200)[:, None] * (b - a) for a, b in zip(way[:-1], way[1:])])
    assert sensor.distance(samples).min() >= margin  # against the true mesh
    assert (occ.state_at(samples) == FREE).all()


def test_routes_reach_the_same_goals_with_the_same_lengths_however_much_unknown_surrounds_the_free_space():
    """The search runs in the box of the passable cells: padding the map with unknown changes nothing."""
    occ, _ = _map(_room(pillar=True), [(-3.0, 0.0, 1.5), (0.0, -2.2, 1.5), (3.0, 0.0, 1.5)], voxel=0.2)
    big = OccupancyMap(occ.origin - 2.0, occ.origin + np.asarray(occ.shape) * occ.voxel + 2.0, occ.voxel, occ.body_radius)
    shift = np.rint((occ.origin - big.origin) / occ.voxel).astype(int)
    box = tuple(slice(a, a + n) for a, n in zip(shift, occ.shape))
    big.logodds[box], big.updated[box] = occ.logodds, occ.updated
    def centre(p):  # the centre of the voxel holding p, where both maps place it alike
        return occ.origin + (np.floor((np.asarray(p) - occ.origin) / occ.voxel) + 0.5) * occ.voxel

    start = centre([-3.0, 0.0, 1.5])
    goals = np.array([centre(p) for p in ([3.0, 0.0, 1.5], [0.0, 2.0, 1.0], [2.5, -2.0, 2.0])] + [[9.0, 9.0, 9.0]])
    a, b = occ.routes(start, 0.3), big.routes(start, 0.3)
    assert np.allclose(a.lengths(goals), b.lengths(goals), rtol=1e-12, equal_nan=True)
    assert np.isfinite(a.lengths(goals)[:3]).all() and np.isinf(a.lengths(goals)[3])
    assert np.allclose(a.path(goals[0]), b.path(goals[0]), atol=1e-9)


def test_unknown_gain_matches_a_ray_by_ray_count():
    occ, sensor = _map(_room(pillar=True), [(-3.0, 0.0, 1.5)], voxel=0.2)
    s = occ.states()
    poses = np.stack([look_at(np.array([x, 1.0, 1.5]), np.array([x + 1.0, 1.0, 1.0])) for x in (-3.0, 0.0, 2.0)])
    dirs = ray_grid(K, 6)
    gain = unknown_gain(s, occ.origin, occ.voxel, poses, dirs, 12.0)
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    for pose, g in zip(poses, gain):
        count = 0
        for d in unit @ pose[:3, :3].T:
            for t in np.arange(1, int(np.ceil(12.0 / occ.voxel)) + 1) * occ.voxel:
                idx = np.floor((pose[:3, 3] + t * d - occ.origin) / occ.voxel).astype(int)
                if np.any(idx < 0) or np.any(idx >= s.shape) or s[tuple(idx)] == OCCUPIED:
                    break
                count += s[tuple(idx)] == UNKNOWN
        assert g == count
    f = sensor.render(poses[2], K)  # capturing a view leaves it less to discover
    occ.integrate(f.depth, f.pose, f.intrinsics)
    assert unknown_gain(occ.states(), occ.origin, occ.voxel, poses[2:], dirs, 12.0)[0] < 0.5 * gain[2]


def test_generated_rooms_are_the_same_for_a_seed_and_stand_on_the_floor():
    a, b = generate_room(7), generate_room(7)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert not np.array_equal(generate_room(8).vertices.shape, a.vertices.shape) or not np.array_equal(generate_room(8).vertices, a.vertices)
    flat = generate_room(3, "flat")
    assert flat.bounds[0, 2] == pytest.approx(-0.2)  # the floor slab's underside; its top is z = 0


@pytest.fixture(scope="module")
def room_scene() -> Scene:
    cfg = replace(SMALL, width=256, height=192, fov_deg=70.0, scene="interior")
    return Scene(generate_room(11, "room"), cfg)


def test_an_interior_has_candidates_inside_looking_around_and_ground_truth_seen_from_inside(room_scene):
    sc = room_scene
    cfg = sc.config.free_space
    assert len(sc.candidates) == cfg.positions * cfg.yaws * len(cfg.pitches_deg) == sc.config.candidate_count
    assert sc.sensor.distance(sc.candidates.positions).min() >= cfg.standoff_m
    # Each position looks all around.
    for g in range(cfg.positions):
        fwd = sc.candidates.poses[sc.candidates.shell == g][:, :3, 2]
        assert np.ptp(np.arctan2(fwd[:, 1], fwd[:, 0])) > np.pi
    # No ground-truth point lies on the outer faces of the walls.
    inner = sc.inside_points()
    lo, hi = inner.min(axis=0) - 1.0, inner.max(axis=0) + 1.0
    assert np.all((sc.gt.points >= lo) & (sc.gt.points <= hi))


def _replay_known_free(scene: Scene, result, margin: float) -> int:
    """Replays a known-free plan's captures into a fresh map and checks each leg against the map as
    it stood when the leg was chosen and against the true mesh; returns how many legs moved."""
    state = PlanState.start(scene, track_metrics=False, map_body=2.0 * margin)
    moved = 0
    for s in result.steps:
        if s.leg:
            start = state.position
            end = scene.candidates.positions[s.candidate]
            way = np.concatenate([start[None], np.asarray(s.leg.get("waypoints", np.zeros((0, 3)))).reshape(-1, 3), end[None]])
            samples = np.concatenate([a + np.linspace(0, 1, 100)[:, None] * (b - a) for a, b in zip(way[:-1], way[1:])])
            assert (state.occupancy.state_at(samples) == FREE).all()  # known free when chosen
            assert state.occupancy.clearance(samples).min() >= margin
            assert scene.sensor.distance(samples).min() >= margin  # and truly clear
            assert s.leg["length_m"] == pytest.approx(float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum()))
            moved += s.leg["length_m"] > 1e-6
        state.add_view(s.candidate)
    return moved


def test_a_known_free_plan_in_a_room_flies_only_through_known_free_space(room_scene):
    result = plan(room_scene, make_scorer("volumetric"), 14, seed=0, budget=Budget(clearance_m=0.25, fly="known-free"))
    assert _replay_known_free(room_scene, result, 0.25) >= 1
    assert all(s.leg["clearance_mesh_m"] >= 0.25 for s in result.steps if s.leg)
    # A leg whose straight line was not known free went around, and its flown length is what it cost.
    routed = [(prev, s) for prev, s in zip(result.steps, result.steps[1:]) if "waypoints" in s.leg]
    assert routed
    pos = room_scene.candidates.positions
    for prev, s in routed:
        assert s.leg["length_m"] > np.linalg.norm(pos[s.candidate] - pos[prev.candidate]) + 1e-6
        assert s.leg["travel_s"] == pytest.approx(s.leg["length_m"] / Budget().speed_mps)


def test_a_known_free_plan_outside_never_enters_space_unknown_when_chosen():
    from .conftest import fenced_block

    scene = Scene(fenced_block(), replace(SMALL, width=192, height=192, shells=replace(SMALL.shells, count=120)))
    result = plan(scene, make_scorer("coverage"), 6, seed=0, budget=Budget(clearance_m=0.3, fly="known-free"))
    assert len(result.steps) == 6
    assert _replay_known_free(scene, result, 0.3) >= 4


def test_volumetric_plans_are_the_same_for_the_same_seed(block_scene):
    a = plan(block_scene, make_scorer("volumetric"), 5, seed=2)
    b = plan(block_scene, make_scorer("volumetric"), 5, seed=2)
    assert [s.candidate for s in a.steps] == [s.candidate for s in b.steps]
    assert [s.score for s in a.steps] == [s.score for s in b.steps]


def _recorded(scene: Scene, indices) -> FrameSet:
    frames = [scene.render(int(i)) for i in indices]
    return FrameSet(frames, Path("recorded"))


def test_next_tells_an_interior_from_an_object_and_suggests_views_in_known_free_space(room_scene, block_scene):
    c = room_scene.candidates
    inside = _recorded(room_scene, np.flatnonzero(c.shell == 0))
    nv = next_view(inside, NextConfig(policy="volumetric", budget=Budget(clearance_m=0.25)))
    assert nv.scene_kind == "interior" and nv.fly == "known-free"
    for i in nv.ranking:
        p = nv.frame.to_input(nv.scene.candidates.positions[i]) if nv.frame is not None else nv.scene.candidates.positions[i]
        assert room_scene.sensor.distance(np.asarray(p)[None])[0] >= 0.25
    outside = _recorded(block_scene, [0, 1, 5])
    assert next_view(outside, NextConfig(policy="coverage")).scene_kind == "object"


def test_next_warns_when_the_last_camera_stands_nearer_the_unknown_than_the_clearance(room_scene):
    inside = _recorded(room_scene, np.flatnonzero(room_scene.candidates.shell == 0))
    nv = next_view(inside, NextConfig(policy="random", scene="object", budget=Budget(clearance_m=3.0)))
    assert any(n.startswith("the last camera stands") for n in nv.notes)
    assert nv.done and "pass --fly recon" in nv.stop_reason  # shells around a room: none in known-free space


def test_next_inside_a_room_plans_over_the_room_and_around_a_table_the_cameras_looked_at():
    """Cameras walking a circle in a room and looking around it: the room is the scanned scene, and
    ``next`` plans an interior over all of it (not over the table their optical axes pass nearest),
    leaving from the last camera, which stands where no frame saw (the space it stood in is free).
    The same cameras all looking down at the table: the table is the object of interest."""
    import trimesh

    from nbvplan.camera import Intrinsics, look_at
    from nbvplan.capture.simulated import SimulatedSensor
    from nbvplan.mesh import from_arrays
    from nbvplan.primitives import solid_box

    walls = [solid_box(lo, hi) for lo, hi in [
        ((-3, -3, -0.2), (3, 3, 0.0)), ((-3, -3, 2.6), (3, 3, 2.8)),  # floor, ceiling
        ((-3.2, -3, 0), (-3, 3, 2.6)), ((3, -3, 0), (3.2, 3, 2.6)), ((-3, -3.2, 0), (3, -3, 2.6)), ((-3, 3, 0), (3, 3.2, 2.6)),
    ]]
    both = trimesh.util.concatenate([*walls, solid_box((-0.5, -0.4, 0.0), (0.5, 0.4, 0.75))])
    sensor = SimulatedSensor(from_arrays(both.vertices, both.faces, "room_with_table"))
    k = Intrinsics.from_fov(128, 96, 70.0)
    turns = np.linspace(0.0, 1.6 * np.pi, 8)
    ring = [np.array([1.2 * np.cos(a), 1.2 * np.sin(a), 1.4]) for a in turns]
    ahead = [np.array([-np.sin(a + 0.4), np.cos(a + 0.4), -0.1]) for a in turns]  # walking on, looking a little outwards
    around = [sensor.render(look_at(p, p + d), k) for p, d in zip(ring, ahead)]
    nv = next_view(FrameSet(around, Path("recorded")), NextConfig(policy="coverage", budget=Budget(clearance_m=0.2)))
    assert nv.scene_kind == "interior" and nv.interest.method == "scanned scene"
    lo, hi = nv.interest.box
    assert np.all(hi[:2] - lo[:2] > 5.0)  # the room, not the 1 m table
    assert not nv.done, nv.stop_reason
    assert nv.leg["clearance_known_free_m"] >= 0.2 - 1e-9
    at_table = [sensor.render(look_at(p, np.array([0.0, 0.0, 0.5])), k) for p in ring]
    nt = next_view(FrameSet(at_table, Path("recorded")), NextConfig(policy="coverage", budget=Budget(clearance_m=0.2)))
    assert nt.scene_kind == "object" and nt.interest.method == "look-at part"
    lo, hi = nt.interest.box
    assert np.all(hi[:2] - lo[:2] < 1.5)  # the table


def test_a_lattice_map_of_recorded_frames_is_the_same_in_any_box_that_holds_their_regions():
    from nbvplan.occupancy import frame_extent, frame_region

    sensor = SimulatedSensor(_room(pillar=True))
    frames = _look_around(sensor, np.array([2.0, 1.0, 1.4]), yaws=3) + _look_around(sensor, np.array([-2.0, -1.0, 1.2]), yaws=2)
    voxel, body = 0.15, 0.2
    regions = [frame_region(frame_extent(f), voxel, body) for f in frames]
    lo, hi = np.min([r[0] for r in regions], axis=0), np.max([r[1] for r in regions], axis=0)
    assert all(np.all(frame_extent(f)[0] >= lo * voxel) and np.all(frame_extent(f)[1] <= hi * voxel) for f in frames)
    fitted = OccupancyMap.on_lattice(lo, hi, voxel, body)
    bigger = OccupancyMap.on_lattice(lo - [8, 0, 3], hi + [5, 11, 0], voxel, body)
    for f, r in zip(frames, regions):
        fitted.add_frame(f, r)
        bigger.add_frame(f, r)
    assert fitted.counts()["free"] > 1000 and fitted.counts()["occupied"] > 500
    # The same voxels the same, to the bit, and nothing outside the frames' regions touched.
    inner = tuple(slice(a, b) for a, b in zip([8, 0, 3], np.array([8, 0, 3]) + np.asarray(fitted.shape)))
    assert np.array_equal(bigger.logodds[inner], fitted.logodds) and np.array_equal(bigger.updated[inner], fitted.updated)
    assert bigger.updated.sum() == fitted.updated.sum()
    # So the smaller map's state, embedded, is the bigger map's; a map that does not fit is refused.
    embedded = OccupancyMap.on_lattice(lo - [8, 0, 3], hi + [5, 11, 0], voxel, body)
    embedded.embed(fitted)
    assert np.array_equal(embedded.logodds, bigger.logodds) and np.array_equal(embedded.updated, bigger.updated)
    with pytest.raises(ValueError, match="not inside"):
        fitted.embed(bigger)
    with pytest.raises(PlanningError, match="not inside the map"):
        OccupancyMap.on_lattice(regions[0][0] + 2, regions[0][1], voxel, body).add_frame(frames[0], regions[0])


def test_a_recorded_frame_updates_nothing_outside_its_region_even_where_its_rays_miss():
    from dataclasses import replace as dc_replace

    from nbvplan.occupancy import frame_extent, frame_region

    f = _look_around(SimulatedSensor(_room()), np.array([0.0, 0.0, 1.5]), yaws=1)[0]
    depth = f.depth.copy()
    depth[: depth.shape[0] // 2] = np.inf  # the upper half sees nothing at any range: frees nothing by the strict rule
    for frame in (f, dc_replace(f, depth=depth)):
        voxel = 0.2
        lo, hi = frame_region(frame_extent(frame), voxel, 0.2)
        whole = OccupancyMap.on_lattice(lo - 20, hi + 20, voxel, 0.2)
        whole.add_frame(frame, None)
        clipped = OccupancyMap.on_lattice(lo - 20, hi + 20, voxel, 0.2)
        clipped.add_frame(frame, (lo, hi))
        assert whole.counts()["free"] > 100
        assert np.array_equal(whole.logodds, clipped.logodds) and np.array_equal(whole.updated, clipped.updated)


def test_declared_free_space_is_a_copy_and_keeps_measured_surfaces():
    occ = OccupancyMap(np.zeros(3), np.full(3, 4.0), 0.5)
    occ.logodds[2, 2, 2], occ.updated[2, 2, 2] = 1.0, True  # a measured surface
    before = occ.free_mask().copy()
    cp = occ.copy()
    made = cp.declare_free(np.ones(cp.shape, dtype=bool))
    assert made == cp.size - 1 and not cp.free_mask()[2, 2, 2] and cp.states()[2, 2, 2] == OCCUPIED
    assert np.array_equal(occ.free_mask(), before)  # the original (a cached map) is as it was
    capsule = cp.capsule_mask(np.array([0.25, 0.25, 0.25]), np.array([3.75, 0.25, 0.25]), 0.3)
    assert capsule[:, 0, 0].all() and not capsule[:, 2, 0].any()


def test_leg_samples_never_fall_on_the_corner_a_diagonal_step_only_touches():
    """A diagonal step between the centres of two free voxels passes a corner shared with a voxel
    not free; it stays in free voxels, and the samples say so."""
    occ = OccupancyMap(np.zeros(3), np.full(3, 2.0), 1.0)
    occ.logodds[:] = -1.0
    occ.updated[:] = True
    occ.logodds[1, 1, 1] = 1.0  # occupied: it shares only the corner (1, 1, 1) with the step's voxels
    a, b = np.array([0.5, 1.5, 1.5]), np.array([1.5, 0.5, 0.5])  # voxels (0, 1, 1) and (1, 0, 0)
    assert occ.piece_clearance(a, b) >= 0.0  # every sample in a free voxel (the old samples: one in (1, 1, 1), -1)


def test_exploration_candidates_stand_in_the_allowed_space_and_look_at_the_object_and_the_frontier():
    from nbvplan.candidates import EXPLORATION_SHELL, ExplorationConfig, exploration_candidates

    rng = np.random.default_rng(0)
    allowed = rng.uniform(-1, 1, size=(200, 3))
    frontier = rng.uniform(-3, 3, size=(100, 3))
    target = np.array([5.0, 0.0, 0.0])
    c = exploration_candidates(allowed, frontier, target, K, ExplorationConfig(positions=10, frontier_views=2), seed=3)
    assert len(c) == 30 and np.all(c.shell == EXPLORATION_SHELL)
    assert all(any(np.allclose(p, q) for q in allowed) for p in c.positions)
    to_object = np.isclose(c.targets, target).all(axis=1)
    assert to_object.sum() == 10  # one view of the object per position, the others towards frontier points
    assert all(any(np.allclose(t, f) for f in frontier) for t in c.targets[~to_object])
    fwd = c.poses[:, :3, 2]
    d = c.targets - c.positions
    assert np.allclose(np.einsum("ij,ij->i", fwd, d / np.linalg.norm(d, axis=1, keepdims=True)), 1.0)
