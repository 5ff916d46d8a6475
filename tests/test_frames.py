"""Frame folders: conventions on read and write, depth formats, Redwood folders, and bad input."""

import json

import numpy as np
import pytest

from nbvplan.camera import GL_TO_CV, Intrinsics, look_at
from nbvplan.capture.depth_files import read_depth, write_depth
from nbvplan.capture.formats import read_frames
from nbvplan.capture.frame import Frame
from nbvplan.capture.noise import normals_from_depth
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.capture.transforms import write_frames
from nbvplan.errors import InputError

from .conftest import box_mesh

K = Intrinsics.from_fov(40, 30, 60.0)


def _frame(pose=None, seed=0) -> Frame:
    pose = look_at([4.0, -3.0, 2.5], [0.0, 0.0, 0.5]) if pose is None else pose
    sensor = SimulatedSensor(box_mesh((-1, -1, 0), (1, 1, 1.5)))
    return sensor.render(pose, K)


def test_opengl_frame_reads_back_as_the_opencv_pose(tmp_path):
    f = _frame()
    write_frames(tmp_path, [f])
    doc = json.loads((tmp_path / "transforms.json").read_text())
    gl = np.array(doc["frames"][0]["transform_matrix"])
    # OpenGL camera: y up and z backwards, so its y and z columns are the OpenCV ones negated.
    assert np.allclose(gl[:3, 0], f.pose[:3, 0]) and np.allclose(gl[:3, 1], -f.pose[:3, 1]) and np.allclose(gl[:3, 2], -f.pose[:3, 2])
    assert np.array_equal(gl[:3, 3], f.pose[:3, 3])
    # nerfstudio's pixel centres are at half-integers: a centred principal point is W / 2.
    assert doc["cx"] == K.width / 2 and doc["cy"] == K.height / 2 and doc["w"] == K.width
    back = read_frames(tmp_path).frames[0]
    assert np.array_equal(back.pose, f.pose) and back.intrinsics == K
    assert np.array_equal(back.depth, f.depth) and np.array_equal(back.normals, f.normals)
    assert back.color is not None and back.color.shape == (K.height, K.width, 3)


def test_a_frames_colour_file_is_decoded_only_where_its_colour_is_read(tmp_path):
    from PIL import Image

    from nbvplan.fusion_cache import frame_digest

    f = _frame()
    rgb = np.random.default_rng(0).integers(0, 256, size=(K.height, K.width, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "c.png")
    Image.fromarray(rgb[:-1]).save(tmp_path / "small.png")
    lazy = Frame(f.depth, f.normals, f.pose, K, tmp_path / "c.png")
    digest = frame_digest(lazy)
    assert "color" not in lazy.__dict__  # hashing it decoded nothing
    assert np.array_equal(lazy.color, rgb) and frame_digest(lazy) == digest  # decoded on use; the same frame
    Image.fromarray(rgb[::-1].copy()).save(tmp_path / "c.png")
    assert frame_digest(Frame(f.depth, f.normals, f.pose, K, tmp_path / "c.png")) != digest  # another colour: another frame
    assert Frame(f.depth, f.normals, f.pose, K, tmp_path / "small.png").color is None  # of another size: no colour
    assert Frame(f.depth, f.normals, f.pose, K, tmp_path / "missing.png").color is None
    assert np.array_equal(Frame(f.depth, f.normals, f.pose, K, rgb).color, rgb)


def test_hand_written_opengl_pose_gives_the_expected_camera(tmp_path):
    # An OpenGL camera at (0, 0, 5) with the identity rotation looks down -Z, with image up = +Y.
    np.save(tmp_path / "d.npy", np.full((K.height, K.width), 2.0, dtype=np.float32))
    gl = np.eye(4)
    gl[2, 3] = 5.0
    doc = {"fl_x": K.fx, "fl_y": K.fy, "cx": K.cx + 0.5, "cy": K.cy + 0.5, "w": K.width, "h": K.height,
           "frames": [{"file_path": "none.png", "depth_file_path": "d.npy", "transform_matrix": gl.tolist()}]}
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    pose = read_frames(tmp_path / "transforms.json").frames[0].pose
    assert np.allclose(pose[:3, 2], [0, 0, -1])  # OpenCV z: the viewing direction
    assert np.allclose(pose[:3, 1], [0, -1, 0])  # OpenCV y: image down
    assert np.allclose(pose @ GL_TO_CV, gl)


@pytest.mark.parametrize("fmt,tol", [("png", 0.0005 + 1e-7), ("npy", 0.0), ("exr", 0.0)])
def test_depth_round_trip(tmp_path, fmt, tol):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 20.0, size=(7, 9)).astype(np.float32)
    depth[0, 0] = 0.0
    p = tmp_path / f"d.{fmt}"
    write_depth(p, depth, 1000.0)
    back = read_depth(p, 1000.0, "test")
    assert back.shape == depth.shape and back[0, 0] == 0.0
    assert np.max(np.abs(back - depth)) <= tol  # 16-bit millimetres: within 1 mm (0.5 mm rounding)


def test_png_refuses_depth_it_cannot_hold(tmp_path):
    with pytest.raises(InputError, match="16-bit PNG"):
        write_depth(tmp_path / "d.png", np.full((2, 2), 70.0), 1000.0)


def test_normals_from_depth_of_a_tilted_plane():
    pose = look_at([0.0, -4.0, 3.0], [0.0, 0.0, 0.0])
    sensor = SimulatedSensor(box_mesh((-20, -20, -1), (20, 20, 0)))
    f = sensor.render(pose, Intrinsics.from_fov(64, 48, 50.0))
    n = normals_from_depth(f.depth, f.pose, f.intrinsics)
    inner = n[5:-5, 5:-5].reshape(-1, 3)
    assert np.allclose(inner, [0, 0, 1], atol=1e-3)


def test_redwood_folder_written_by_open3d(tmp_path):
    import open3d as o3d
    from PIL import Image

    frames = [_frame(look_at([4.0, -3.0, 2.5], [0, 0, 0.5])), _frame(look_at([-3.0, -4.0, 3.0], [0, 0, 0.5]))]
    (tmp_path / "depth").mkdir()
    traj = o3d.camera.PinholeCameraTrajectory()
    params = []
    for i, f in enumerate(frames):
        Image.fromarray(np.rint(f.depth * 1000).astype(np.uint16)).save(tmp_path / "depth" / f"{i:06d}.png")
        p = o3d.camera.PinholeCameraParameters()
        p.intrinsic = o3d.camera.PinholeCameraIntrinsic(K.width, K.height, K.fx, K.fy, K.cx, K.cy)
        p.extrinsic = np.linalg.inv(f.pose)  # Open3D's extrinsic is world-to-camera
        params.append(p)
    traj.parameters = params
    o3d.io.write_pinhole_camera_trajectory(str(tmp_path / "trajectory.log"), traj)
    o3d.io.write_pinhole_camera_intrinsic(str(tmp_path / "intrinsic.json"), params[0].intrinsic)
    fs = read_frames(tmp_path)
    assert len(fs) == 2
    for got, want in zip(fs.frames, frames):
        assert np.allclose(got.pose, want.pose, atol=1e-6)
        assert got.intrinsics.width == K.width and np.isclose(got.intrinsics.cx, K.cx)
        assert np.max(np.abs(got.depth - want.depth)) <= 0.0005 + 1e-6


def _folder(tmp_path, **change):
    f = _frame()
    write_frames(tmp_path, [f, _frame(look_at([-4.0, 3.0, 2.0], [0, 0, 0.5]))])
    doc = json.loads((tmp_path / "transforms.json").read_text())
    return doc


def _bad(tmp_path, doc, pattern):
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=pattern) as exc:
        read_frames(tmp_path)
    msg = str(exc.value)
    assert "\n" not in msg and "transforms.json" in msg
    return msg


def test_bad_frame_folders_name_the_file_and_field(tmp_path):
    doc = _folder(tmp_path)
    d = json.loads(json.dumps(doc))
    del d["frames"][1]["depth_file_path"]
    assert "frames[1]" in _bad(tmp_path, d, "depth_file_path")
    d = json.loads(json.dumps(doc))
    d["frames"][0]["depth_file_path"] = "depth/missing.npy"
    _bad(tmp_path, d, "does not exist")
    d = json.loads(json.dumps(doc))
    d["frames"][0]["depth_file_path"] = "depth/frame_00001.bmp"
    (tmp_path / "depth" / "frame_00001.bmp").write_bytes(b"x")
    _bad(tmp_path, d, "unknown depth format")
    d = json.loads(json.dumps(doc))
    np.save(tmp_path / "depth" / "small.npy", np.ones((5, 5), dtype=np.float32))
    d["frames"][1]["depth_file_path"] = "depth/small.npy"
    assert "frames[1].depth_file_path" in _bad(tmp_path, d, "5x5 but the intrinsics say w=40 h=30")
    d = json.loads(json.dumps(doc))
    d["frames"][0]["transform_matrix"][0][0] = 3.0
    assert "frames[0].transform_matrix" in _bad(tmp_path, d, "not rigid")
    d = json.loads(json.dumps(doc))
    d["frames"] = []
    _bad(tmp_path, d, "at least 1 frame")
    d = json.loads(json.dumps(doc))
    d["k1"] = 0.1
    _bad(tmp_path, d, "undistort")


def test_missing_folder_and_broken_json(tmp_path):
    with pytest.raises(InputError, match="do not exist"):
        read_frames(tmp_path / "nope")
    (tmp_path / "transforms.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_frames(tmp_path)
    (tmp_path / "transforms.json").unlink()
    with pytest.raises(InputError, match="holds no frames nbvplan reads"):
        read_frames(tmp_path)
