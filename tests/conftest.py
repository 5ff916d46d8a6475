"""Small generated meshes and a small scene configuration so that every test runs in seconds."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from nbvplan.candidates import ShellConfig
from nbvplan.mesh import Mesh, from_arrays
from nbvplan.scene import Scene, SceneConfig


def script_module(name: str, folder: str = "scripts"):
    """The script ``<folder>/<name>.py`` imported as a module (the script folders are not packages)."""
    path = Path(__file__).resolve().parents[1] / folder / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{folder}.{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while the class is made
    spec.loader.exec_module(mod)
    return mod


SMALL = SceneConfig(
    width=96,
    height=96,
    fov_deg=60.0,
    shells=ShellConfig(count=24, shells=3, radii=(1.5, 2.0, 2.5)),
    voxel_rel=1.0 / 80.0,
    gt_density=2.0,
    gt_min_points=3000,
    gt_max_points=8000,
)


def box_mesh(lo, hi, name="box") -> Mesh:
    import trimesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    b = trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))
    return from_arrays(b.vertices, b.faces, name)


def merge(*meshes: Mesh, name="scene") -> Mesh:
    verts, faces, off = [], [], 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces + off)
        off += len(m.vertices)
    return from_arrays(np.concatenate(verts), np.concatenate(faces), name)


def fenced_block() -> Mesh:
    """A block with a wall in front of it: a tiny stand-in for a house behind a fence."""
    return merge(box_mesh((-2, -1.5, 0), (2, 1.5, 2.5)), box_mesh((-2.5, -3.0, 0), (2.5, -2.8, 1.2)), name="fenced_block")


def rock(seed: int = 0) -> Mesh:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    rng = np.random.default_rng(seed)
    v = s.vertices * rng.uniform(0.8, 1.2, size=(len(s.vertices), 1)) * [1.0, 0.7, 0.6]
    v[:, 2] -= v[:, 2].min()
    return from_arrays(v, s.faces, f"rock{seed}")


@pytest.fixture(scope="session")
def block_scene() -> Scene:
    return Scene(fenced_block(), SMALL)


@pytest.fixture(scope="session")
def house_scene() -> Scene:
    from nbvplan.houses import generate_house

    return Scene(generate_house(3), SMALL)


@pytest.fixture(scope="session")
def two_grid_scene() -> Scene:
    """The house with the defaults' layout: a fine reconstruction grid and a coarser planning grid."""
    from dataclasses import replace

    from nbvplan.houses import generate_house

    return Scene(generate_house(3), replace(SMALL, voxel_rel=1.0 / 160.0, score_voxel_rel=1.0 / 80.0))


@pytest.fixture(scope="session")
def samples_accuracy_scene() -> Scene:
    """The fenced block with accuracy measured against the nearest GT sample (``--accuracy samples``)."""
    from dataclasses import replace

    return Scene(fenced_block(), replace(SMALL, accuracy="samples"))


@pytest.fixture(scope="session")
def rock_scene() -> Scene:
    return Scene(rock(1), SMALL)
