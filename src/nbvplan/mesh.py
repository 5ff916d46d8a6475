"""Load a mesh file into a checked, Z-up triangle mesh in metres."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

import numpy as np

from .errors import MeshError

# trimesh is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

UpAxis = Literal["z", "y", "-y", "x", "-x", "-z", "auto"]
"""The up axis of a mesh file: ``z`` as nbvplan's world, another axis (turned onto +Z on read), or
``auto`` (``y`` or ``-y`` where the shape clearly says so, else ``z``; see :func:`guess_up`)."""

_TURNS = {
    "y": ((0, 1.0), (2, -1.0), (1, 1.0)),
    "-y": ((0, 1.0), (2, 1.0), (1, -1.0)),
    "x": ((2, -1.0), (1, 1.0), (0, 1.0)),
    "-x": ((2, 1.0), (1, 1.0), (0, -1.0)),
    "-z": ((0, 1.0), (1, -1.0), (2, -1.0)),
}
"""Per up axis, the rotation onto +Z as (source axis, sign) of the new x, y and z: exact, no rounding."""

MAX_DIAGONAL_M = 2000.0
"""A bounding-box diagonal above this (metres) is probably millimetres or centimetres."""
MIN_DIAGONAL_M = 0.01
"""A bounding-box diagonal below this (metres) is probably kilometres."""
NET_NORMAL_MIN = 0.2
"""An area-weighted mean normal at least this long (1: all faces alike) says which way an open surface faces up."""
MIN_AXIS_DIAGONAL_M = 2.0
"""Axis warnings are for scenes: smaller objects (a radiator, a towel) rest on any side."""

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
    up_read: str = "z"
    """The file's up axis as it was read (``--up``, or what ``--up auto`` picked)."""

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


def with_ground(mesh: Mesh, reach: float) -> Mesh:
    """``mesh`` standing on a square ground plane at its lowest height, ``reach`` metres from its
    box centre each way (two triangles, facing up): the world a drone's camera sees around a
    building, where the mesh alone would leave the sky all round it."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    cx, cy = 0.5 * (lo[:2] + hi[:2])
    z = float(lo[2])
    quad = np.array([[cx - reach, cy - reach, z], [cx + reach, cy - reach, z], [cx + reach, cy + reach, z], [cx - reach, cy + reach, z]])
    faces = np.array([[0, 1, 2], [0, 2, 3]]) + len(mesh.vertices)
    return from_arrays(np.concatenate([mesh.vertices, quad]), np.concatenate([mesh.faces, faces]), f"{mesh.name} on the ground")


def check_mesh_path(path: str | Path) -> None:
    """Refuse a mesh path that does not exist or is a folder (cheap: commands call it before any heavy work)."""
    path = Path(path)
    if not path.exists():
        raise MeshError(f"mesh file '{path}' does not exist; check the path")
    if path.is_dir():
        raise MeshError(f"'{path}' is a folder, not a mesh file; give a .obj, .ply, .stl, .off, .glb or .gltf file")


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
    up : {"z", "y", "-y", "x", "-x", "-z", "auto"}
        The file's up axis, turned onto +Z: ``"y"`` by a +90 degree turn about X (+Y onto +Z), the
        others likewise (:data:`_TURNS`); ``"auto"`` picks ``y`` or ``-y`` where the shape clearly
        says so (:func:`picked_up`), else ``z``.
    scale_to : float, optional
        Rescale about the origin so that the longest bounding-box side is this many metres.

    Raises
    ------
    MeshError
        Missing or unreadable file, no triangles, non-finite vertices, or a flat or degenerate mesh.
    """
    path = Path(path)
    if up not in get_args(UpAxis):
        raise MeshError(f"unknown up axis '{up}'; choose one of: {', '.join(get_args(UpAxis))}")
    check_mesh_path(path)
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
    if up == "auto":
        up = picked_up(Mesh(vertices, faces, path.stem))
    if up in _TURNS:
        vertices = np.stack([sign * vertices[:, axis] for axis, sign in _TURNS[up]], axis=1)
    if scale_to is not None:
        if not np.isfinite(scale_to) or scale_to <= 0:
            raise MeshError(f"--scale-to {scale_to} is not a positive length; give metres, e.g. 14")
        longest = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
        vertices = vertices * (scale_to / longest)
    return Mesh(vertices=vertices, faces=faces, name=path.stem, up_read=up)


def _flat_extremes(vertices: np.ndarray, faces: np.ndarray) -> dict[str, float]:
    """Per axis direction (``-x`` ... ``+z``), the share of the surface area that lies flat on the
    mesh's extreme in that direction (normal within 10 degrees of it, within 2 % of the extent)."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    total = float(area.sum())
    normal = np.divide(cross, 2.0 * area[:, None], out=np.zeros_like(cross), where=area[:, None] > 0)
    centroid = tri.mean(axis=1)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    band = 0.02 * float((hi - lo).max())
    out = {}
    for a, axis in enumerate("xyz"):
        for sign in (-1.0, 1.0):
            edge = lo[a] if sign < 0 else hi[a]
            flat = (sign * normal[:, a] >= np.cos(np.radians(10.0))) & (np.abs(centroid[:, a] - edge) <= band)
            out[f"{'-' if sign < 0 else '+'}{axis}"] = float(area[flat].sum()) / total
    return out


def guess_up(vertices: np.ndarray, faces: np.ndarray) -> tuple[str | None, str]:
    """The mesh's up direction (``+z``, ``-y`` ...) where its shape says so clearly, and the cue.

    Two cues, the first that speaks:

    1. **open surfaces**: the area-weighted mean normal. A closed surface sums to zero; a building
       without a floor, a terrain, a scan seen from above point their excess of area upwards (at
       least :data:`NET_NORMAL_MIN`).
    2. **a flat base**: a flat face on one extreme with none as large on the opposite extreme
       (walls come in pairs, a pitched roof is not flat), across the mesh's smallest extent, while
       far less lies flat at its -Z extreme: a ground slab or a footprint read on its side.

    Returns ``(None, "")`` for the many shapes that say nothing (rocks, closed boxes, furniture).
    """
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    net = cross.sum(axis=0) / max(float(np.linalg.norm(cross, axis=1).sum()), 1e-300)
    k = int(np.argmax(np.abs(net)))
    if abs(net[k]) >= NET_NORMAL_MIN:
        return ("-" if net[k] < 0 else "+") + "xyz"[k], "mean normal"
    flat = _flat_extremes(vertices, faces)

    def opposite(d: str) -> str:
        return ("+" if d[0] == "-" else "-") + d[1]

    excess = sorted(((flat[d] - flat[opposite(d)], d) for d in flat), reverse=True)
    (best, d), (second, _) = excess[0], excess[1]
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    axis = "xyz".index(d[1])
    if best >= 0.05 and best >= 2.0 * max(second, 0.0) and extent[axis] <= extent.min() * 1.0001 and flat["-z"] < 0.25 * best:
        return opposite(d), "flat base"
    return None, ""


def picked_up(mesh: "Mesh") -> str:
    """What ``--up auto`` reads a mesh as: ``y`` or ``-y`` where :func:`mesh_warnings` would say it
    lies on its side, else ``z``."""
    up, _ = guess_up(mesh.vertices, mesh.faces)
    return up.lstrip("+") if up in ("+y", "-y") and mesh.diagonal >= MIN_AXIS_DIAGONAL_M else "z"


def mesh_warnings(mesh: "Mesh") -> list[str]:
    """``warning:`` lines for a mesh whose size or axes look wrong for a scene, naming the fix."""
    out = []
    d = mesh.diagonal
    if d > MAX_DIAGONAL_M:
        out.append(
            f"the mesh is {d:,.0f} m across: is it in millimetres ({d / 1000:,.1f} m) or centimetres ({d / 100:,.1f} m)? "
            "give --scale-to METRES (its real longest side)"
        )
    elif d < MIN_DIAGONAL_M:
        out.append(f"the mesh is {d * 1000:.2g} mm across: is it in kilometres? give --scale-to METRES (its real longest side)")
    up, cue = guess_up(mesh.vertices, mesh.faces)
    if up in ("+y", "-y") and d >= MIN_AXIS_DIAGONAL_M:
        out.append(f"the mesh's {cue} says its up is {up}, not +Z: is it {up.lstrip('+').upper()}-up? give --up {up.lstrip('+')} (or --up auto)")
    return out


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
