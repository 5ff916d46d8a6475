import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nbvplan.errors import MeshError
from nbvplan.mesh import load_mesh


def _box(extents, center=(0, 0, 0)):
    import trimesh

    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(center))


def test_y_up_files_are_turned_z_up_and_scaled(tmp_path):
    p = tmp_path / "tall_in_y.obj"
    _box((1.0, 3.0, 2.0), (0, 1.5, 0)).export(str(p))
    m = load_mesh(p, up="y")
    ext = m.bounds[1] - m.bounds[0]
    assert np.allclose(ext, [1.0, 2.0, 3.0])  # the file's +Y (3 m) is now +Z
    assert m.bounds[0][2] == pytest.approx(0.0) and m.bounds[1][2] == pytest.approx(3.0)
    s = load_mesh(p, up="y", scale_to=14.0)
    assert (s.bounds[1] - s.bounds[0]).max() == pytest.approx(14.0)


@pytest.mark.parametrize("suffix", [".glb", ".ply", ".stl", ".off", ".obj"])
def test_formats_and_multi_part_scenes_are_merged(tmp_path, suffix):
    import trimesh

    scene = trimesh.Scene([_box((1, 1, 1), (0, 0, 0.5)), _box((0.5, 0.5, 2), (3, 0, 1))])
    p = tmp_path / f"two_parts{suffix}"
    (scene if suffix in (".glb", ".obj") else scene.to_mesh()).export(str(p))
    m = load_mesh(p)
    assert len(m.faces) == 24
    assert np.allclose(m.bounds, [[-0.5, -0.5, 0.0], [3.25, 0.5, 2.0]])


def test_unknown_up_axis(tmp_path):
    p = tmp_path / "b.obj"
    _box((1, 1, 1)).export(str(p))
    with pytest.raises(MeshError, match="unknown up axis 'w'"):
        load_mesh(p, up="w")


def test_help_does_not_import_the_heavy_libraries():
    code = "import sys, nbvplan.cli; print(any(m in sys.modules for m in ('torch', 'open3d', 'trimesh', 'scipy')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_plain_import_open3d_works_in_a_fresh_interpreter():
    out = subprocess.run([sys.executable, "-c", "import open3d; print(open3d.__version__)"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-500:]


def _house_file(tmp_path, name, transform):
    import trimesh

    from nbvplan.houses import generate_house

    h = generate_house(2)
    path = tmp_path / f"{name}.obj"
    trimesh.Trimesh(transform(h.vertices), h.faces, process=False).export(str(path))
    return path


def test_unit_and_axis_warnings_fire_on_bad_houses_only(tmp_path):
    from nbvplan.mesh import load_mesh, mesh_warnings

    def y_up(v):
        return np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)

    good = load_mesh(_house_file(tmp_path, "good", lambda v: v))
    assert mesh_warnings(good) == [] and mesh_warnings(load_mesh(Path(__file__).parents[1] / "examples" / "house.obj")) == []
    (w_mm,) = mesh_warnings(load_mesh(_house_file(tmp_path, "mm", lambda v: v * 1000.0)))
    (w_cm,) = mesh_warnings(load_mesh(_house_file(tmp_path, "cm", lambda v: v * 100.0)))
    assert "millimetres" in w_mm and "--scale-to" in w_mm and "centimetres" in w_cm
    yup = _house_file(tmp_path, "yup", y_up)
    (w_y,) = mesh_warnings(load_mesh(yup))
    assert "--up y" in w_y
    auto = load_mesh(yup, up="auto")
    assert auto.up_read == "y" and np.allclose(auto.vertices, good.vertices) and mesh_warnings(auto) == []
    down = load_mesh(_house_file(tmp_path, "minus_y", lambda v: np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)), up="auto")
    assert down.up_read == "-y" and np.allclose(down.vertices, good.vertices)


@pytest.mark.parametrize("axis", ["y", "-y", "x", "-x", "-z"])
def test_every_up_axis_turns_back_onto_z(tmp_path, axis):
    from nbvplan.mesh import _TURNS

    def turn_away(v):  # the inverse of reading with --up axis
        out = np.empty_like(v)
        for row, (src, sign) in enumerate(_TURNS[axis]):
            out[:, src] = sign * v[:, row]
        return out

    good = load_mesh(_house_file(tmp_path, "z", lambda v: v))
    back = load_mesh(_house_file(tmp_path, f"up{axis}", turn_away), up=axis)
    assert np.allclose(back.vertices, good.vertices, atol=1e-9) and back.up_read == axis
