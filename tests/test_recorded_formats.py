"""Recorded capture formats: every layout of the same frames gives the same fused cloud, and bad input is refused.

The frames are simulated (a block on a ground slab), their depth rounded to whole millimetres so
that every integer depth format holds it exactly; each test writes them in one recorder's layout
and reads them back through ``read_frames``.
"""

import json

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from nbvplan.camera import GL_TO_CV, Intrinsics, look_at
from nbvplan.capture.formats import read_frames
from nbvplan.capture.frame import Frame, ReadOptions
from nbvplan.capture.poses import quaternion_matrix
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.capture.transforms import write_frames
from nbvplan.cli import app
from nbvplan.errors import InputError
from nbvplan.reconstruction import Reconstruction, VoxelGrid

from .conftest import box_mesh, merge

K = Intrinsics.from_fov(40, 30, 60.0)
N = 11  # more than 9, so that names without zero padding sort wrongly as text
runner = CliRunner()


def _quat(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_quat()  # x, y, z, w


@pytest.fixture(scope="module")
def frames() -> list[Frame]:
    scene = merge(box_mesh((-1, -1, 0), (1, 1, 1.5)), box_mesh((-6, -6, -0.1), (6, 6, 0.0)))
    sensor = SimulatedSensor(scene)
    out = []
    for i in range(N):
        a = 2 * np.pi * i / N
        f = sensor.render(look_at([4.5 * np.cos(a), 4.5 * np.sin(a), 1.8 + 0.1 * i], [0.0, 0.0, 0.6]), K)
        out.append(Frame(np.round(f.depth * 1000.0).astype(np.float32) / 1000.0, f.normals, f.pose, K))
    return out


def _cloud(fs) -> Reconstruction:
    return Reconstruction.rebuild(fs.frames, VoxelGrid(origin=np.array([-6.0, -6.0, -1.0]), size=0.05))


@pytest.fixture(scope="module")
def reference(frames, tmp_path_factory) -> Reconstruction:
    folder = tmp_path_factory.mktemp("nerfstudio")
    write_frames(folder, frames, depth_format="png")
    fs = read_frames(folder)
    assert fs.format == "nerfstudio" and len(fs) == N
    return _cloud(fs)


def _same(fs, reference: Reconstruction, frames) -> None:
    assert len(fs) == N
    for got, want in zip(fs.frames, frames):
        assert np.allclose(got.pose, want.pose, atol=1e-6) and np.array_equal(got.depth, want.depth)
    cloud = _cloud(fs)
    assert np.array_equal(cloud.keys, reference.keys) and np.array_equal(cloud.visibility, reference.visibility)


def _intr() -> str:
    return f"{K.fx!r},{K.fy!r},{K.cx!r},{K.cy!r}"


def _write_depth(path, depth, scale):
    Image.fromarray(np.round(depth * scale).astype(np.uint16)).save(path)


def test_tum_sequence_with_offset_timestamps(frames, reference, tmp_path):
    (tmp_path / "depth").mkdir()
    (tmp_path / "rgb").mkdir()
    t0 = 1305031102.0
    depth_lines, rgb_lines, gt_lines = ["# depth maps"], ["# color images"], ["# timestamp tx ty tz qx qy qz qw"]
    for i, f in enumerate(frames):
        t = t0 + i / 30.0
        _write_depth(tmp_path / "depth" / f"{t:.6f}.png", f.depth, 5000.0)
        Image.fromarray(np.full((K.height, K.width, 3), 9 * i, dtype=np.uint8)).save(tmp_path / "rgb" / f"{t + 0.004:.6f}.png")
        depth_lines.append(f"{t:.6f} depth/{t:.6f}.png")
        rgb_lines.append(f"{t + 0.004:.6f} rgb/{t + 0.004:.6f}.png")
        q = _quat(f.pose[:3, :3])
        for dt, shift in ((-0.011, 0.3), (0.007, 0.0)):  # the pose 7 ms later is the nearest; another 11 ms earlier
            p = f.pose[:3, 3] + shift
            gt_lines.append(f"{t + dt:.4f} " + " ".join(f"{x:.17g}" for x in (*p, *q)))
    t_late = t0 + 5.0  # a depth image with no pose within 0.02 s is left out, and said so
    _write_depth(tmp_path / "depth" / f"{t_late:.6f}.png", frames[0].depth, 5000.0)
    depth_lines.append(f"{t_late:.6f} depth/{t_late:.6f}.png")
    for name, lines in (("depth.txt", depth_lines), ("rgb.txt", rgb_lines), ("groundtruth.txt", gt_lines)):
        (tmp_path / name).write_text("\n".join(lines) + "\n")
    fs = read_frames(tmp_path, ReadOptions(intrinsics=_intr()))
    assert fs.format == "tum" and fs.depth_scale == 5000.0
    assert any("1 of 12 depth images have no pose" in n for n in fs.notes)
    _same(fs, reference, frames)
    assert fs.frames[3].color is not None and fs.frames[3].color[0, 0, 0] == 27


def _plain(tmp_path, frames, pose_lines, depth_suffix=".png", names=None):
    (tmp_path / "depth").mkdir(parents=True)
    names = names or [f"{i + 1}{depth_suffix}" for i in range(N)]  # 1.png ... 11.png, no zero padding
    for f, name in zip(frames, names):
        _write_depth(tmp_path / "depth" / name, f.depth, 1000.0)
    (tmp_path / "poses.txt").write_text("\n".join(pose_lines) + "\n")


def _tum_line(pose):
    return " ".join(f"{x:.17g}" for x in (*pose[:3, 3], *_quat(pose[:3, :3])))


def test_plain_folder_pgm_depth_names_without_padding_tum_order_poses(frames, reference, tmp_path):
    _plain(tmp_path, frames, [_tum_line(f.pose) for f in frames], ".pgm")
    fs = read_frames(tmp_path, ReadOptions(poses="poses.txt", intrinsics=_intr()))
    assert fs.format == "folder" and [n.split("/")[-1] for n in fs.names][:3] == ["1.pgm", "2.pgm", "3.pgm"]
    _same(fs, reference, frames)


def test_kitti_rows_and_4x4_world_to_camera_and_opengl_axes(frames, reference, tmp_path):
    rows = [" ".join(f"{x:.17g}" for x in f.pose[:3].ravel()) for f in frames]
    _plain(tmp_path / "kitti", frames, rows)
    _same(read_frames(tmp_path / "kitti", ReadOptions(poses="poses.txt", intrinsics=_intr())), reference, frames)

    w2c = []
    for f in frames:
        w2c += [" ".join(f"{x:.17g}" for x in row) for row in np.linalg.inv(f.pose)] + ["#"]
    _plain(tmp_path / "w2c", frames, w2c)
    _same(read_frames(tmp_path / "w2c", ReadOptions(poses="poses.txt", intrinsics=_intr(), poses_invert=True)), reference, frames)
    wrong = read_frames(tmp_path / "w2c", ReadOptions(poses="poses.txt", intrinsics=_intr()))  # without --poses-invert
    assert not np.allclose(wrong.frames[0].pose, frames[0].pose, atol=1e-3)

    gl = [" ".join(f"{x:.17g}" for x in (f.pose @ GL_TO_CV).ravel()) for f in frames]
    _plain(tmp_path / "gl", frames, gl)
    _same(read_frames(tmp_path / "gl", ReadOptions(poses="poses.txt", intrinsics=_intr(), camera_axes="opengl")), reference, frames)


def test_redwood_log_and_intrinsics_files(frames, reference, tmp_path):
    blocks = []
    for i, f in enumerate(frames):
        blocks += [f"{i} {i} {i + 1}"] + [" ".join(f"{x:.17g}" for x in row) for row in f.pose]
    _plain(tmp_path, frames, ["unused"], names=[f"{i:06d}.png" for i in range(N)])
    (tmp_path / "trajectory.log").write_text("\n".join(blocks) + "\n")
    (tmp_path / "camera_intrinsic.json").write_text(json.dumps({
        "width": K.width, "height": K.height, "intrinsic_matrix": [K.fx, 0, 0, 0, K.fy, 0, K.cx, K.cy, 1]}))
    fs = read_frames(tmp_path)
    assert fs.format == "redwood"
    _same(fs, reference, frames)
    (tmp_path / "cameras.txt").write_text(f"# COLMAP\n1 PINHOLE {K.width} {K.height} {K.fx!r} {K.fy!r} {K.cx + 0.5!r} {K.cy + 0.5!r}\n")
    _same(read_frames(tmp_path, ReadOptions(intrinsics="cameras.txt")), reference, frames)
    (tmp_path / "K.txt").write_text(f"{K.fx!r} 0 {K.cx!r}\n0 {K.fy!r} {K.cy!r}\n0 0 1\n")
    _same(read_frames(tmp_path, ReadOptions(intrinsics=str(tmp_path / "K.txt"))), reference, frames)
    # a second .log makes the choice the user's
    (tmp_path / "other.log").write_text((tmp_path / "trajectory.log").read_text())
    with pytest.raises(InputError, match="2 .log files.*--poses"):
        read_frames(tmp_path)
    _same(read_frames(tmp_path, ReadOptions(poses="trajectory.log")), reference, frames)


def test_nerfstudio_with_only_camera_angle_x(frames, tmp_path):
    write_frames(tmp_path, frames[:2], depth_format="png")
    doc = json.loads((tmp_path / "transforms.json").read_text())
    for key in ("fl_x", "fl_y", "cx", "cy", "w", "h"):
        del doc[key]
    doc["camera_angle_x"] = np.radians(60.0)
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    fs = read_frames(tmp_path)
    k = fs.frames[0].intrinsics
    assert (k.width, k.height) == (K.width, K.height) and k.fx == pytest.approx(K.fx) and k.fy == pytest.approx(K.fy)
    assert (k.cx, k.cy) == (K.cx, K.cy)


def test_quaternions_are_tum_order_scalar_last():
    # 90 degrees about z: x -> y
    r = quaternion_matrix(np.array([[0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]]))[0]
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0])


def _cli(args):
    r = runner.invoke(app, ["next", *map(str, args), "--policy", "coverage"])
    return r.exit_code, r.output.strip()


@pytest.mark.parametrize(
    "case, expect",
    [
        ("negative_fy", "focal length fy = -"),
        ("principal_point", "principal point"),
        ("not_rigid", "not rigid"),
        ("count", "11 depth images but 10 poses"),
        ("duplicate", "have the same pose"),
        ("bad_quaternion", "quaternion norm"),
        ("missing_intrinsics", "--intrinsics"),
    ],
)
def test_bad_recordings_are_one_line_exit_2_and_write_nothing(frames, tmp_path, case, expect):
    lines = [_tum_line(f.pose) for f in frames]
    intr = _intr()
    if case == "negative_fy":
        intr = f"{K.fx},{-K.fy},{K.cx},{K.cy}"
    elif case == "principal_point":
        intr = f"{K.fx},{K.fy},{K.width + 30},{K.cy}"
    elif case == "not_rigid":
        lines = [" ".join(f"{x:.17g}" for x in (f.pose[:3] * [[2.0], [1.0], [1.0]]).ravel()) for f in frames]
    elif case == "count":
        lines = lines[:-1]
    elif case == "duplicate":
        lines[4] = lines[3]
    elif case == "bad_quaternion":
        lines[2] = "0 0 0 0.5 0.5 0.5 0.1"
    _plain(tmp_path, frames, lines)
    args = [tmp_path, "--poses", "poses.txt", "--cloud", tmp_path / "cloud.ply"]
    if case != "missing_intrinsics":
        args += ["--intrinsics", intr]
    code, out = _cli(args)
    assert code == 2, out
    assert out.startswith("error:") and len(out.splitlines()) == 1 and expect in out, out
    assert not (tmp_path / "cloud.ply").exists()


def test_implausible_depth_scale_is_a_warning_naming_the_fix(frames, tmp_path):
    (tmp_path / "depth").mkdir()
    for i, f in enumerate(frames):
        _write_depth(tmp_path / "depth" / f"{i}.png", f.depth, 5000.0)  # TUM's scale, read as millimetres
    (tmp_path / "poses.txt").write_text("\n".join(_tum_line(f.pose) for f in frames) + "\n")
    fs = read_frames(tmp_path, ReadOptions(poses="poses.txt", intrinsics=_intr()))
    assert any("--depth-scale 5000" in n for n in fs.notes), fs.notes
    code, out = _cli([tmp_path, "--poses", "poses.txt", "--intrinsics", _intr(), "--up", "z", "--fly", "recon"])
    assert code == 0 and "warning: median depth" in out


def test_log_of_another_sequence_is_caught(frames, tmp_path):
    blocks = []
    for i, f in enumerate(frames):
        j = i if i < 5 else i + 3  # a log whose frame indices jump: not these frames' log
        blocks += [f"{j} {j} {j + 1}"] + [" ".join(f"{x:.17g}" for x in row) for row in f.pose]
    _plain(tmp_path, frames, ["unused"])
    (tmp_path / "trajectory.log").write_text("\n".join(blocks) + "\n")
    with pytest.raises(InputError, match="frame index 9 follows 5"):
        read_frames(tmp_path, ReadOptions(intrinsics=_intr()))


def test_roi_and_named_up_in_the_cli(frames, tmp_path):
    _plain(tmp_path, frames, [_tum_line(f.pose) for f in frames])
    args = [tmp_path, "--poses", "poses.txt", "--intrinsics", _intr(), "--json", "--policy", "coverage", "--fly", "recon"]
    r = runner.invoke(app, ["next", *map(str, args), "--up", "z", "--roi", "-1,-1,0,1,1,1.5"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout.strip())
    assert d["object"]["method"] == "roi" and d["center"] == pytest.approx([0, 0, 0.75]) and d["radius_m"] == pytest.approx(np.sqrt(10.25) / 2)
    assert d["world_frame"]["method"] == "given" and d["world_frame"]["ground"]["offset_m"] == pytest.approx(0.0, abs=0.02)
    r = runner.invoke(app, ["next", *map(str, args)])  # --up auto by default: the same ground, the block found by itself
    d = json.loads(r.stdout.strip())
    assert d["world_frame"]["method"] == "image rows + ground plane" and d["object"]["method"] == "look-at part"
    assert np.allclose(d["world_frame"]["up"], [0, 0, 1], atol=0.01)
    assert np.allclose(d["object"]["center"], [0, 0, 0.75], atol=0.15) and 1.0 < d["object"]["radius_m"] < 2.0
    code, out = _cli([*args, "--roi", "1,1,1,0,0,0"])
    assert code == 2 and "each min below its max" in out


def _next_json(folder, *extra):
    r = runner.invoke(app, ["next", str(folder), "--poses", "poses.txt", "--intrinsics", _intr(), "--policy", "coverage", "--fly", "recon", "--json", *extra])
    assert r.exit_code == 0, r.output
    return r.output.strip().splitlines()[-1]


def test_next_keeps_the_frames_normals_in_a_cache_that_never_changes_the_answer(frames, tmp_path):
    from nbvplan.capture.noise import normals_from_depth
    from nbvplan.capture.normal_cache import CACHE_DIR

    cache = tmp_path / CACHE_DIR / "normals"
    _plain(tmp_path, frames, [_tum_line(f.pose) for f in frames])
    plain = _next_json(tmp_path, "--no-cache")
    assert not cache.exists()  # --no-cache writes nothing
    first = _next_json(tmp_path)
    assert len(list(cache.glob("*.npy"))) == N
    assert _next_json(tmp_path) == first == plain  # from the cache: the same answer to the byte
    fs = read_frames(tmp_path, ReadOptions(poses="poses.txt", intrinsics=_intr(), cache=True))
    assert fs.normal_cache.hits == N and not fs.normal_cache.pending
    for f in fs.frames:
        assert np.array_equal(f.normals, normals_from_depth(f.depth, f.pose, f.intrinsics))
    # A frame rewritten with other depth is computed again; its old entry goes once next succeeded.
    _write_depth(tmp_path / "depth" / "3.png", frames[3].depth * 1.01, 1000.0)
    changed = _next_json(tmp_path)
    assert len(list(cache.glob("*.npy"))) == N
    assert changed == _next_json(tmp_path, "--no-cache")
    # A refused call leaves the cache as it was.
    before = sorted(p.name for p in cache.glob("*.npy"))
    _write_depth(tmp_path / "depth" / "5.png", frames[6].depth * 0.97, 1000.0)
    r = runner.invoke(app, ["next", str(tmp_path), "--poses", "poses.txt", "--intrinsics", _intr(), "--policy", "coverage", "--top", "0"])
    assert r.exit_code == 2
    assert sorted(p.name for p in cache.glob("*.npy")) == before


def test_next_fuses_only_new_frames_from_the_cached_state_and_gives_the_same_answer(frames, tmp_path):
    from nbvplan.capture.normal_cache import CACHE_DIR

    fused = tmp_path / CACHE_DIR / "fused"
    lines = [_tum_line(f.pose) for f in frames]
    _plain(tmp_path, frames[:-1], lines[:-1], names=[f"{i + 1}.png" for i in range(N - 1)])

    def call(*extra):  # the default flight rule for recorded frames: through known-free space (the map is cached too)
        r = runner.invoke(app, ["next", str(tmp_path), "--poses", "poses.txt", "--intrinsics", _intr(), "--policy", "vin", "--clearance", "0.3", "--json", *extra])
        assert r.exit_code in (0, 3), r.output
        out = r.output.strip().splitlines()
        return out[-1], [ln for ln in out if ln.startswith("cache:")]

    plain, said = call("--no-cache")
    assert not fused.exists() and not said  # --no-cache writes nothing
    assert call() == (plain, [])  # nothing to reuse yet: the state is kept
    assert len(list(fused.glob("*.npz"))) == 1
    # One new frame: the first N - 1 come from the cache, and the answer is the no-cache one to the byte.
    _write_depth(tmp_path / "depth" / f"{N}.png", frames[-1].depth, 1000.0)
    (tmp_path / "poses.txt").write_text("\n".join(lines) + "\n")
    cached, said = call()
    assert said == [f"cache: the fused state of the first {N - 1} of {N} frames reused"]
    assert cached == call("--no-cache")[0]
    assert json.loads(cached)["frames"] == N and json.loads(cached)["occupancy"] is not None
    assert call() == (cached, [f"cache: the fused state of the first {N} of {N} frames reused"])
    assert len(list(fused.glob("*.npz"))) == 1
    # An earlier frame changed: nothing is reused, and the answer is again the no-cache one.
    _write_depth(tmp_path / "depth" / "3.png", frames[3].depth, 1000.0)
    changed, said = call()
    assert not said and changed == call("--no-cache")[0] and changed != cached
    # A damaged entry is not read: the call fuses everything and replaces it.
    for p in fused.glob("*.npz"):
        p.write_bytes(b"not an npz")
    assert call() == (changed, [])
    assert call()[1] == [f"cache: the fused state of the first {N} of {N} frames reused"]
    # A call without a map (legs through the reconstruction) keeps the frames' boxes too, so a
    # later call that maps places them as without the cache.
    assert call("--fly", "recon")[0] == call("--fly", "recon", "--no-cache")[0]
    assert call()[0] == changed


def test_the_grids_of_recorded_frames_stay_put_while_the_region_moves_about_the_world_origin():
    """A SLAM system's first camera is the world origin, inside the scene: a survey's region of
    interest wanders across it from one call to the next, and the grids must not move with it
    (else the fused state of the earlier frames could never be reused)."""
    from nbvplan.interest import Interest
    from nbvplan.survey import NextConfig, _grids

    def grids(center):
        _, _, grid, score = _grids(Interest(np.asarray(center, dtype=np.float64), 3.9, "look-at part"), NextConfig())
        return grid, score

    def same(a, b):
        return all(x.origin.tolist() == y.origin.tolist() and x.size == y.size for x, y in zip(a, b))

    first = grids([-0.01, 0.02, -0.3])
    assert all(same(grids(c), first) for c in ([0.01, -0.02, 0.3], [-0.62, 0.99, -1.5], [40.0, -40.0, 12.0]))
    utm = np.array([3.0e5 + 0.1, 4.2e6 - 0.1, 80.0])  # UTM-sized coordinates: the same voxels, keys in range
    for grid in grids(utm):
        assert grid.size == first[0].size or grid.size == first[1].size
        pts = utm + np.random.default_rng(0).uniform(-8.0, 8.0, size=(100, 3))
        assert np.abs(grid.centers(grid.keys(pts)) - pts).max() <= 0.5 * grid.size * (1 + 1e-9)
