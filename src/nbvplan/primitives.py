"""Solid primitives the scene generators build from (trimesh meshes, metres)."""

from __future__ import annotations

import numpy as np

# trimesh is imported inside the functions: importing this module (as the CLI does) stays fast.


def solid_box(lo, hi):
    """An axis-aligned box from corner ``lo`` to ``hi`` ``(3,)``."""
    import trimesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def convex_hull(points):
    """The convex hull of ``points (N, 3)``."""
    import trimesh

    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def solid_cylinder(x, y, z0, z1, r, sections=12):
    """A vertical cylinder of radius ``r`` about ``(x, y)`` from ``z0`` to ``z1``."""
    import trimesh

    return trimesh.creation.cylinder(
        radius=r, height=z1 - z0, sections=sections,
        transform=trimesh.transformations.translation_matrix([x, y, (z0 + z1) / 2]),
    )
