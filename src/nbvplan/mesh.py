"""Load a mesh file into a checked, Z-up triangle mesh in metres."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from .errors import MeshError

# trimesh is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

UpAxis = Literal["z", "y"]
"""The up axis of a mesh file: ``z`` as nbvplan's world, or ``y`` (rotated +Y onto +Z on read)."""

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
"""File endings ``nbvplan`` treats as meshes when it searches a folder."""


@dataclass(frozen=True)
class MeshOptions:
    """How a mesh file is read."""

    up: UpAxis = "z"
    """The file's up axis."""
    scale_to: float | None = None
    """Rescale so the longest side has this length, metres."""


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in the world frame (Z up, metres)."""

    vertices: np.ndarray
    """(V, 3) float64 vertex positions."""
    faces: np.ndarray
    """(F, 3) int64 vertex indices of each triangle."""
    name: str
    """Short name (the file stem)."""

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner of the axis-aligned bounding box."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def center(self) -> np.ndarray:
        """(3,) float64 centre of the bounding box."""
        return self.bounds.mean(axis=0)

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal, metres."""
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    @property
    def radius(self) -> float:
        """Radius of the bounding sphere about :attr:`center` (half the diagonal), metres."""
        return 0.5 * self.diagonal

    @property
    def ground_z(self) -> float:
        """Height of the ground plane: the lowest vertex."""
        return float(self.vertices[:, 2].min())

    def area(self) -> float:
        """Total surface area, square metres."""
        tri = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def from_arrays(vertices: np.ndarray, faces: np.ndarray, name: str = "mesh") -> Mesh:
    """Build a checked :class:`Mesh` from ``(V, 3)`` vertices and ``(F, 3)`` faces."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    _check(vertices, faces, name)
    return Mesh(vertices=vertices, faces=faces, name=name)


def load_mesh(
    path: str | Path,
    up: UpAxis = "z",
    scale_to: float | None = None,
) -> Mesh:
    """Read any mesh trimesh reads (OBJ, PLY, STL, OFF, GLB/GLTF); scene parts are merged.

    Parameters
    ----------
    path : path-like
        The mesh file.
    up : {"z", "y"}
        The file's up axis. ``"y"`` rotates +Y onto +Z (a +90 degree turn about X).
    scale_to : float, optional
        Rescale about the origin so that the longest bounding-box side is this many metres.

    Raises
    ------
    MeshError
        Missing or unreadable file, no triangles, non-finite vertices, or a flat or degenerate mesh.
    """
    path = Path(path)
    if up not in ("z", "y"):
        raise MeshError(f"unknown up axis '{up}'; choose one of: z, y")
    if not path.exists():
        raise MeshError(f"mesh file '{path}' does not exist; check the path")
    if path.is_dir():
        raise MeshError(f"'{path}' is a folder, not a mesh file; give a .obj, .ply, .stl, .off, .glb or .gltf file")
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshError(
            f"'{path}' could not be read as a mesh ({first}); give a valid OBJ, PLY, STL, OFF, GLB or GLTF file"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"'{path}' holds no triangle mesh; give a file with faces (not only points or lines)")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    _check(vertices, faces, str(path))
    if up == "y":
        vertices = np.stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]], axis=1)
    if scale_to is not None:
        if not np.isfinite(scale_to) or scale_to <= 0:
            raise MeshError(f"--scale-to {scale_to} is not a positive length; give metres, e.g. 14")
        longest = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
        vertices = vertices * (scale_to / longest)
    return Mesh(vertices=vertices, faces=faces, name=path.stem)


def _check(vertices: np.ndarray, faces: np.ndarray, what: str) -> None:
    if len(faces) == 0 or len(vertices) == 0:
        raise MeshError(f"'{what}' has no triangles; give a mesh with at least one face")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"'{what}' is not a triangle mesh (vertices {vertices.shape}, faces {faces.shape})")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"'{what}' has faces that index missing vertices; repair the file")
    used = vertices[np.unique(faces)]
    if not np.all(np.isfinite(used)):
        bad = int((~np.isfinite(used)).any(axis=1).sum())
        raise MeshError(f"'{what}' has {bad} vertices with NaN or infinite coordinates; repair or re-export the mesh")
    extent = used.max(axis=0) - used.min(axis=0)
    longest = float(extent.max())
    if longest <= 0:
        raise MeshError(f"'{what}' is degenerate: all vertices coincide; give a mesh with real extent")
    if float(extent.min()) < 1e-4 * longest:
        raise MeshError(
            f"'{what}' is flat (extent {extent.round(6).tolist()} m); nbvplan plans around 3D objects, "
            "give a mesh with depth in all three axes"
        )
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not np.isfinite(area.sum()) or area.sum() <= 1e-12 * longest**2:
        raise MeshError(f"'{what}' is degenerate: its triangles have no area; give a mesh with real faces")
