"""Real captures in the loop: replaying saved frames through ``next``, ``capture``, and the survey script."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nbvplan.cli import app

SMALL = ["--width", "64", "--height", "64", "--candidates", "24"]
runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def house_file(tmp_path_factory):
    from nbvplan.houses import generate_house, write_mesh

    p = tmp_path_factory.mktemp("house") / "house.obj"
    write_mesh(generate_house(5), p)
    return p


def _poses(out: Path) -> list:
    return json.loads((out / "poses.json").read_text())["views"]


@pytest.mark.parametrize("policy", ["vin", "coverage"])
def test_next_on_saved_frames_picks_the_plans_seventh_view(house_file, tmp_path, policy):
    args = [str(house_file), "--policy", policy, "--quiet", "--order", "greedy", *SMALL]  # next flies leg by leg: the greedy order
    r = runner.invoke(app, ["plan", *args, "--max-views", "6", "--out", str(tmp_path / "p6"), "--save-frames", str(tmp_path / "frames")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["plan", *args, "--max-views", "7", "--out", str(tmp_path / "p7")])
    assert r.exit_code == 0, r.output
    seventh = _poses(tmp_path / "p7")[6]
    cloud = tmp_path / "next_cloud.ply"
    r = runner.invoke(app, ["next", str(tmp_path / "frames"), "--policy", policy, "--json", "--top", "4", "--cloud", str(cloud)])
    assert r.exit_code == 0, r.output
    import open3d as o3d

    pcd = o3d.io.read_point_cloud(str(cloud))
    assert pcd.has_colors() and len(pcd.points) == json.loads(r.stdout.strip())["points"]
    doc = json.loads(r.stdout.strip())
    assert doc["frames"] == 6 and not doc["done"]
    assert doc["next"]["candidate"] == seventh["candidate"]
    assert doc["next"]["score"] == seventh["score"]  # the same cloud and features, bit for bit
    assert np.array_equal(doc["next"]["camera_to_world"], seventh["camera_to_world"])
    assert [v["candidate"] for v in doc["ranking"]][0] == seventh["candidate"] and len(doc["ranking"]) == 4
    assert doc["points"] == json.loads((tmp_path / "p6" / "report.json").read_text())["final"]["points"]
    # The plan's own 7 views as the candidate set: the 6 flown ones match frames, the 7th is left.
    r = runner.invoke(app, ["next", str(tmp_path / "frames"), "--policy", policy, "--json", "--candidates-file", str(tmp_path / "p7" / "poses.json")])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout.strip())
    assert d["candidates"] == 7 and d["next"]["candidate"] == 6 and len(d["ranking"]) == 1


def test_next_applies_budgets_from_the_last_frame(house_file, tmp_path):
    frames = tmp_path / "frames"
    r = runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--time-budget", "20"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout.strip())
    assert doc["spent"]["seconds"] + doc["next"]["leg"]["travel_s"] <= 20 + 1e-9
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--time-budget", "0.01"])
    assert r.exit_code == 3
    doc = json.loads(r.stdout.strip())
    assert doc["done"] and doc["next"] is None and "time budget" in doc["stop_reason"]
    r = runner.invoke(app, ["next", str(frames), "--max-views", "2"])
    assert r.exit_code == 3 and "max views" in r.output
    r = runner.invoke(app, ["next", str(frames), "--policy", "oracle"])
    assert r.exit_code == 2 and "true mesh" in r.output


def test_next_on_frames_of_a_version_with_one_grid_uses_one_grid(house_file, tmp_path):
    frames = tmp_path / "frames"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL]).exit_code == 0
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--fly", "recon"])
    new = json.loads(r.stdout.strip())
    assert new["score_voxel_size_m"] > new["voxel_size_m"]  # the defaults: 1/200 and 1/500 of the diagonal
    doc = json.loads((frames / "transforms.json").read_text())
    for key in ("score_voxel_size", "score_grid_origin"):
        del doc["nbvplan"]["scene"][key]
    (frames / "transforms.json").write_text(json.dumps(doc))
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--fly", "recon"])
    assert r.exit_code == 0, r.output
    old = json.loads(r.stdout.strip())
    assert old["score_voxel_size_m"] == old["voxel_size_m"] == new["voxel_size_m"] and old["points"] == new["points"]
    assert old["next"]["score"] != new["next"]["score"]  # coverage now splats the fine cloud


def test_next_without_scene_metadata_uses_the_clouds_box(house_file, tmp_path):
    frames = tmp_path / "frames"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL]).exit_code == 0
    doc = json.loads((frames / "transforms.json").read_text())
    del doc["nbvplan"]  # as a real capture would be: no mesh, no grid
    (frames / "transforms.json").write_text(json.dumps(doc))
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--fly", "recon"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout.strip())
    assert d["candidates"] == 120 and d["points"] > 0
    r = runner.invoke(app, ["next", str(frames), "--policy", "coverage", "--json", "--fly", "recon", "--center", "0,0,2", "--radius", "9"])
    d = json.loads(r.stdout.strip())
    assert d["center"] == pytest.approx([0, 0, 2], abs=1e-9) and d["radius_m"] == 9
    assert np.isclose(np.linalg.norm(np.array(d["next"]["position"]) - [0, 0, 2]), 9 * np.array([1.5, 2.0, 2.5])).any()


def test_next_takes_the_weights_of_the_sensor_the_frames_record(house_file, tmp_path):
    """Frames captured through the D435's noise model are scored with the realsense weights, and
    the loop flies the views plan chooses under that noise; frames without nbvplan's record (a real
    sensor's) and --weights default are scored with the default ones."""
    sensor = [*SMALL, "--scale-to", "3", "--depth-noise", "realsense"]
    frames = tmp_path / "frames"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *sensor]).exit_code == 0
    for _ in range(2):
        r = runner.invoke(app, ["next", str(frames), "--json"])
        assert r.exit_code == 0, r.output
        doc = json.loads(r.stdout.strip())
        assert Path(doc["weights"]).name == "vin-realsense.safetensors"
        (tmp_path / "next.json").write_text(r.stdout)
        assert runner.invoke(app, ["capture", str(house_file), "--pose", str(tmp_path / "next.json"), "--out", str(frames), *sensor]).exit_code == 0
    r = runner.invoke(app, ["plan", str(house_file), "--max-views", "4", "--order", "greedy", "--quiet", "--no-html", "--out", str(tmp_path / "p"), *sensor])
    assert r.exit_code == 0, r.output
    planned = [np.array(v["camera_to_world"]) for v in _poses(tmp_path / "p")]
    flown = [np.array(f["transform_matrix"]) @ np.diag([1.0, -1, -1, 1]) for f in json.loads((frames / "transforms.json").read_text())["frames"]]
    assert len(flown) == 4 and all(np.array_equal(a, b) for a, b in zip(planned, flown))
    r = runner.invoke(app, ["next", str(frames), "--json", "--weights", "default"])
    assert r.exit_code == 0 and Path(json.loads(r.stdout.strip())["weights"]).name == "vin.safetensors"
    doc = json.loads((frames / "transforms.json").read_text())
    del doc["nbvplan"]  # as a real capture would be: no record of the sensor
    (frames / "transforms.json").write_text(json.dumps(doc))
    r = runner.invoke(app, ["next", str(frames), "--json", "--fly", "recon"])
    assert r.exit_code == 0, r.output
    assert Path(json.loads(r.stdout.strip())["weights"]).name == "vin.safetensors"


def test_capture_refuses_bad_input(house_file, tmp_path):
    r = runner.invoke(app, ["capture", str(house_file), "--out", str(tmp_path / "f")])
    assert r.exit_code == 2 and "--pose" in r.output
    p = tmp_path / "pose.json"
    p.write_text(json.dumps({"camera_to_world": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}))
    r = runner.invoke(app, ["capture", str(house_file), "--pose", str(p), "--out", str(tmp_path / "f")])
    assert r.exit_code == 2 and "not rigid" in r.output and not (tmp_path / "f").exists()
    p.write_text(json.dumps({"position": [30, 0, 10], "look_at": [0, 0, 3]}))
    r = runner.invoke(app, ["capture", str(house_file), "--pose", str(p), "--out", str(tmp_path / "f"), *SMALL])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["capture", str(house_file), "--pose", str(p), "--out", str(tmp_path / "f"), *SMALL])
    assert r.exit_code == 2 and "already holds a frame at this pose" in r.output and "--append" in r.output
    r = runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(tmp_path / "f"), *SMALL])
    assert r.exit_code == 2 and "--base-views would add the base views again" in r.output
    r = runner.invoke(app, ["capture", str(house_file), "--pose", str(p), "--out", str(tmp_path / "f"), "--width", "80", "--append"])
    assert r.exit_code == 2 and "other intrinsics" in r.output
    assert len(json.loads((tmp_path / "f" / "transforms.json").read_text())["frames"]) == 1
    r = runner.invoke(app, ["capture", str(house_file), "--pose", str(p), "--out", str(tmp_path / "f"), "--append", *SMALL])
    assert r.exit_code == 0 and len(json.loads((tmp_path / "f" / "transforms.json").read_text())["frames"]) == 2


def test_survey_loop_script_reproduces_the_plan(house_file, tmp_path):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env["CAPTURE_OPTS"] = " ".join(SMALL)
    env["NEXT_OPTS"] = "--policy coverage --max-views 5"
    frames = tmp_path / "survey"
    r = subprocess.run(["bash", str(ROOT / "examples" / "survey_loop.sh"), str(house_file), str(frames)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "survey done: 5 frames" in r.stderr
    r2 = runner.invoke(app, ["plan", str(house_file), "--policy", "coverage", "--max-views", "5", "--quiet", "--order", "greedy", "--out", str(tmp_path / "p"), *SMALL])
    assert r2.exit_code == 0
    planned = [np.array(v["camera_to_world"]) for v in _poses(tmp_path / "p")]
    flown = [np.array(f["transform_matrix"]) @ np.diag([1.0, -1, -1, 1]) for f in json.loads((frames / "transforms.json").read_text())["frames"]]
    assert len(flown) == 5 and all(np.array_equal(a, b) for a, b in zip(planned, flown))


def test_plan_exports_waypoints_and_nerfstudio_files(house_file, tmp_path):
    out = tmp_path / "p"
    r = runner.invoke(app, ["plan", str(house_file), "--policy", "coverage", "--max-views", "4", "--quiet", "--out", str(out), "--export", "csv,nerfstudio", *SMALL])
    assert r.exit_code == 0, r.output
    views = _poses(out)
    rows = (out / "waypoints.csv").read_text().splitlines()
    assert rows[0] == "step,x,y,z,yaw,pitch" and len(rows) == 5
    for row, v in zip(rows[1:], views):
        step, x, y, z, yaw, pitch = map(float, row.split(","))
        d = np.array(v["look_at"]) - np.array(v["position"])
        assert np.allclose([x, y, z], v["position"], atol=1e-6)
        assert np.isclose(yaw, np.degrees(np.arctan2(d[1], d[0])), atol=1e-3)
        assert np.isclose(pitch, np.degrees(np.arcsin(d[2] / np.linalg.norm(d))), atol=1e-3) and pitch < 0
    cam = json.loads((out / "nerfstudio" / "camera_path.json").read_text())
    tf = json.loads((out / "nerfstudio" / "transforms.json").read_text())
    assert len(cam["camera_path"]) == 4 and cam["render_width"] == 64 and len(tf["frames"]) == 4
    for c, f, v in zip(cam["camera_path"], tf["frames"], views):
        gl = np.array(c["camera_to_world"]).reshape(4, 4)
        assert np.allclose(gl, f["transform_matrix"]) and np.allclose(gl @ np.diag([1.0, -1, -1, 1]), v["camera_to_world"])
    r = runner.invoke(app, ["plan", str(house_file), "--quiet", "--out", str(tmp_path / "q"), "--export", "kml", *SMALL])
    assert r.exit_code == 2 and "unknown export" in r.output


def test_next_reads_a_redwood_style_folder(house_file, tmp_path):
    """Frames with no normals and no metadata (a real sensor's folder) still give a next view."""
    from PIL import Image

    from nbvplan.camera import Intrinsics
    from nbvplan.mesh import load_mesh
    from nbvplan.scene import Scene, SceneConfig

    scene = Scene(load_mesh(house_file), SceneConfig(width=64, height=64))
    (tmp_path / "depth").mkdir()
    log = []
    for i, c in enumerate((0, 7, 50)):
        f = scene.render(c)
        Image.fromarray(np.rint(f.depth * 1000).astype(np.uint16)).save(tmp_path / "depth" / f"{i:06d}.png")
        log.append(f"{i} {i} {i + 1}")
        log += [" ".join(f"{x:.10f}" for x in row) for row in f.pose]
    (tmp_path / "trajectory.log").write_text("\n".join(log) + "\n")
    k: Intrinsics = scene.intrinsics
    (tmp_path / "intrinsic.json").write_text(json.dumps({"width": 64, "height": 64, "intrinsic_matrix": [k.fx, 0, 0, 0, k.fy, 0, k.cx, k.cy, 1]}))
    r = runner.invoke(app, ["next", str(tmp_path), "--policy", "vin", "--json", "--top", "3", "--fly", "recon"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout.strip())
    assert d["frames"] == 3 and d["points"] > 100 and len(d["ranking"]) == 3


def test_next_on_bad_frames_is_one_line_and_exit_2(house_file, tmp_path):
    frames = tmp_path / "frames"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL]).exit_code == 0
    doc = json.loads((frames / "transforms.json").read_text())
    del doc["frames"][1]["depth_file_path"]
    (frames / "transforms.json").write_text(json.dumps(doc))
    r = runner.invoke(app, ["next", str(frames)])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "frames[1]" in lines[0] and "depth_file_path" in lines[0] and "Traceback" not in r.output
    r = runner.invoke(app, ["next", str(tmp_path / "nowhere")])
    assert r.exit_code == 2 and "do not exist" in r.output


def test_next_from_a_partial_scan_cloud_and_poses(house_file, tmp_path):
    """A simulated plan's fused cloud plus its camera poses (no depth) gives a sensible next view,
    read as a PLY with --poses/--intrinsics and as a transforms.json naming it in ply_file_path."""
    frames = tmp_path / "frames"
    r = runner.invoke(app, ["plan", str(house_file), "--quiet", "--max-views", "5", "--out", str(tmp_path / "p"), "--save-frames", str(frames), *SMALL])
    assert r.exit_code == 0, r.output
    fixed = ["--policy", "coverage", "--json", "--up", "z", "--center", "0,0,3", "--radius", "8", "--voxel", "0.05", "--score-voxel", "0.15"]
    r = runner.invoke(app, ["next", str(frames), *fixed, "--cloud", str(tmp_path / "scan.ply")])
    assert r.exit_code == 0, r.output
    from_frames = json.loads(r.stdout.strip())
    doc = json.loads((frames / "transforms.json").read_text())
    poses = [np.array(f["transform_matrix"]) @ np.diag([1.0, -1, -1, 1]) for f in doc["frames"]]
    rows = [" ".join(f"{x:.17g}" for x in p[:3].ravel()) for p in poses]  # KITTI rows, OpenCV camera-to-world
    (tmp_path / "poses.txt").write_text("\n".join(rows) + "\n")
    k = f"{doc['fl_x']},{doc['fl_y']},{doc['cx'] - 0.5},{doc['cy'] - 0.5},{doc['w']},{doc['h']}"
    r = runner.invoke(app, ["next", str(tmp_path / "scan.ply"), "--poses", str(tmp_path / "poses.txt"), "--intrinsics", k, *fixed])
    assert r.exit_code == 0, r.output
    from_cloud = json.loads(r.stdout.strip())
    assert from_cloud["format"] == "cloud" and from_cloud["frames"] == 5
    assert abs(from_cloud["points"] - from_frames["points"]) <= 0.01 * from_frames["points"]
    captured = np.array([p[:3, 3] for p in poses])
    nxt = np.array(from_cloud["next"]["position"])
    assert np.linalg.norm(captured - nxt, axis=1).min() > 0.5  # a new view, not one already taken
    assert from_frames["next"]["candidate"] in [v["candidate"] for v in from_cloud["ranking"]]
    # the same scan as nerfstudio's ns-process-data writes it: frames without depth, ply_file_path
    for f in doc["frames"]:
        f.pop("depth_file_path")
        f.pop("normal_file_path", None)
    doc.pop("nbvplan")
    doc["ply_file_path"] = "../scan.ply"
    (frames / "transforms.json").write_text(json.dumps(doc))
    r = runner.invoke(app, ["next", str(frames), *fixed])
    assert r.exit_code == 0, r.output
    again = json.loads(r.stdout.strip())
    assert again["next"]["candidate"] == from_cloud["next"]["candidate"] and again["points"] == from_cloud["points"]


def _strip_block(frames: Path) -> None:
    """Remove the nbvplan block, as a real drone's frames carry none."""
    p = frames / "transforms.json"
    doc = json.loads(p.read_text())
    doc.pop("nbvplan", None)
    p.write_text(json.dumps(doc))


@pytest.mark.parametrize("house", ["example", 900, 902])
def test_next_on_two_pitched_drone_views_of_a_house_without_the_block_gives_a_safe_view(tmp_path, house):
    """The start of a drone survey: two base views pitched down at a house (the example's, or a
    generated one), frames with no record of nbvplan, the defaults (--up auto, --fly known-free)
    and --clearance 1: a next view, exit 0, reached through the space the depth has shown free,
    with up found within 2 degrees."""
    from nbvplan.houses import generate_house, write_mesh

    mesh = ROOT / "examples" / "house.obj"
    if house != "example":
        mesh = tmp_path / "house.obj"
        write_mesh(generate_house(house), mesh)
    frames = tmp_path / "f"
    assert runner.invoke(app, ["capture", str(mesh), "--base-views", "--out", str(frames)]).exit_code == 0
    _strip_block(frames)
    r = runner.invoke(app, ["next", str(frames), "--clearance", "1", "--json", "--no-cache"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["outcome"] == "next" and d["fly"] == "known-free" and d["world_frame"]["method"].startswith("image rows")
    assert np.degrees(np.arccos(np.clip(np.array(d["world_frame"]["up"]) @ [0, 0, 1.0], -1, 1))) < 2.0
    leg = d["next"]["leg"]
    assert leg["clearance_known_free_m"] >= 0.0  # inside known-free space all the way
    assert d["candidates"] > 120  # the shells and the views from the known-free space


def test_next_tells_done_from_stuck_by_exit_code_and_json(house_file, tmp_path):
    frames = tmp_path / "f"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL]).exit_code == 0
    _strip_block(frames)
    done = runner.invoke(app, ["next", str(frames), "--max-views", "2", "--json", "--no-cache"])
    assert done.exit_code == 3 and json.loads(done.stdout.strip().splitlines()[-1])["outcome"] == "done"
    stuck = runner.invoke(app, ["next", str(frames), "--clearance", "500", "--json", "--no-cache"])  # no space that wide is known free
    assert stuck.exit_code == 4, stuck.output
    d = json.loads(stuck.stdout.strip().splitlines()[-1])
    assert d["outcome"] == "stuck" and d["done"] and d["stop_reason"].startswith("known-free")
    assert "--free-above" in d["stop_reason"] and "--fly recon" in d["stop_reason"]  # says what to pass
    for bad in (["--free-box", "0,0,nan,1,1,1"], ["--center", "inf,0,0"], ["--free-above", "-1"], ["--body-radius", "nan"]):
        r = runner.invoke(app, ["next", str(frames), *bad])
        assert r.exit_code == 2 and r.output.count("error:") == 1, (bad, r.output)
    r = runner.invoke(app, ["plan", str(house_file), "--start", "nan,0,0", "--out", str(tmp_path / "p"), *SMALL])
    assert r.exit_code == 2 and "finite" in r.output and not (tmp_path / "p").exists()


def test_declared_free_space_lets_a_stuck_survey_go_on(house_file, tmp_path):
    frames = tmp_path / "f"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(frames), *SMALL]).exit_code == 0
    _strip_block(frames)
    stuck = runner.invoke(app, ["next", str(frames), "--clearance", "3", "--json", "--no-cache"])
    assert stuck.exit_code == 4, stuck.output
    free = runner.invoke(app, ["next", str(frames), "--clearance", "3", "--free-above", "0.5", "--json", "--no-cache"])
    assert free.exit_code == 0, free.output
    d = json.loads(free.stdout.strip().splitlines()[-1])
    assert d["occupancy"]["declared_free"]["free_above"] > 0 and d["next"]["leg"]["clearance_known_free_m"] >= 0.0


def test_survey_loop_script_reports_a_stall_as_an_error(house_file, tmp_path):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env["CAPTURE_OPTS"] = " ".join(SMALL)
    env["NEXT_OPTS"] = "--policy coverage --max-views 5 --fly known-free --clearance 500"
    r = subprocess.run(["bash", str(ROOT / "examples" / "survey_loop.sh"), str(house_file), str(tmp_path / "s")], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 4 and "error: the survey is stuck after 2 frames: known-free" in r.stderr
    assert "survey done" not in r.stderr


def test_capture_with_ground_renders_the_ground_around_the_mesh(house_file, tmp_path):
    from nbvplan.capture.formats import read_frames
    from nbvplan.capture.frame import ReadOptions

    bare, ground = tmp_path / "bare", tmp_path / "ground"
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(bare), *SMALL]).exit_code == 0
    assert runner.invoke(app, ["capture", str(house_file), "--base-views", "--out", str(ground), "--ground", *SMALL]).exit_code == 0
    a, b = read_frames(bare, ReadOptions()), read_frames(ground, ReadOptions())
    assert [np.array_equal(x.pose, y.pose) for x, y in zip(a.frames, b.frames)] == [True, True]  # the same views
    for x, y in zip(a.frames, b.frames):
        seen = x.depth > 0
        assert (y.depth > 0).sum() > seen.sum()  # the ground fills what was sky
        assert np.allclose(y.depth[seen], x.depth[seen], atol=1e-4) or np.mean(np.isclose(y.depth[seen], x.depth[seen], atol=1e-4)) > 0.95
    assert a.meta == b.meta  # the block records the mesh's scene either way


def test_a_frame_matches_the_candidate_that_looks_its_way_among_several_at_its_position():
    from nbvplan.camera import Intrinsics, look_at
    from nbvplan.candidates import CandidateSet
    from nbvplan.survey import _matches

    p = np.array([1.0, 2.0, 3.0])
    poses = np.stack([look_at(p, p + [1.0, 0, 0]), look_at(p, p + [0, 1.0, 0]), look_at(p + 5.0, p)])
    c = CandidateSet(poses, Intrinsics.from_fov(8, 8, 60.0), poses[:, :3, 3] + poses[:, :3, 2])
    assert _matches(np.stack([p, p]), np.stack([poses[1, :3, :3], poses[0, :3, :3]]), c, 1e-9) == [1, 0]
