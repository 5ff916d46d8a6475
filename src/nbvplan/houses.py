"""A seeded procedural house generator (our stand-in for Houses3K), with occluders around the house.

Each house rests on ``z = 0``, centred in x and y, Z up, metres. The same seed gives the same mesh,
bit for bit. Parts: a footprint (rectangle, L, T or U) of 1 to 3 storeys; a roof per wing (gable,
hip, flat with parapet, shed or mansard); a chimney; dormers on pitched roofs; window and door
frames; a porch with columns; a balcony; a garage; front steps; and occluders: fences, garden
walls, trees and a garden shed, placed so that parts of the walls are hidden from many views.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import Mesh, from_arrays
from .primitives import convex_hull, solid_box, solid_cylinder

# trimesh is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

FOOTPRINTS = ("rectangle", "L", "T", "U")
ROOFS = ("gable", "hip", "flat", "shed", "mansard")


@dataclass(frozen=True)
class Wing:
    """One box of the footprint: x and y ranges, metres."""

    x0: float
    x1: float
    y0: float
    y1: float


def _footprint(rng: np.random.Generator, kind: str) -> list[Wing]:
    w, d = rng.uniform(7.0, 12.0), rng.uniform(5.5, 9.0)
    main = Wing(-w / 2, w / 2, -d / 2, d / 2)
    if kind == "rectangle":
        return [main]
    ww, wd = rng.uniform(3.0, 0.55 * w), rng.uniform(3.0, 6.0)
    if kind == "L":
        return [main, Wing(w / 2 - ww, w / 2, d / 2 - 0.01, d / 2 + wd)]
    if kind == "T":
        return [main, Wing(-ww / 2, ww / 2, d / 2 - 0.01, d / 2 + wd)]
    ww = min(ww, 0.4 * w)  # U: two wings at the ends of the back side
    return [main, Wing(-w / 2, -w / 2 + ww, d / 2 - 0.01, d / 2 + wd), Wing(w / 2 - ww, w / 2, d / 2 - 0.01, d / 2 + wd)]


def _roof(rng: np.random.Generator, wing: Wing, z0: float, kind: str) -> list:
    over = rng.uniform(0.2, 0.5)
    x0, x1, y0, y1 = wing.x0 - over, wing.x1 + over, wing.y0 - over, wing.y1 + over
    along_x = (x1 - x0) >= (y1 - y0)
    span = (y1 - y0) if along_x else (x1 - x0)
    pitch = math.radians(rng.uniform(25.0, 45.0))
    h = 0.5 * span * math.tan(pitch)
    eave = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)]
    if kind == "gable":
        ridge = [(x0, (y0 + y1) / 2, z0 + h), (x1, (y0 + y1) / 2, z0 + h)] if along_x else [((x0 + x1) / 2, y0, z0 + h), ((x0 + x1) / 2, y1, z0 + h)]
        return [convex_hull(eave + ridge)]
    if kind == "hip":
        ins = 0.5 * span
        ridge = (
            [(x0 + ins, (y0 + y1) / 2, z0 + h), (x1 - ins, (y0 + y1) / 2, z0 + h)] if along_x
            else [((x0 + x1) / 2, y0 + ins, z0 + h), ((x0 + x1) / 2, y1 - ins, z0 + h)]
        )
        return [convex_hull(eave + ridge)]
    if kind == "mansard":
        ins = 0.25 * span
        top = [(x0 + ins, y0 + ins, z0 + 0.7 * h), (x1 - ins, y0 + ins, z0 + 0.7 * h), (x1 - ins, y1 - ins, z0 + 0.7 * h), (x0 + ins, y1 - ins, z0 + 0.7 * h)]
        return [convex_hull(eave + top)]
    if kind == "shed":
        hs = 0.5 * h
        return [convex_hull(eave + [(x0, y0, z0 + 0.25), (x1, y0, z0 + 0.25), (x1, y1, z0 + hs), (x0, y1, z0 + hs)])]
    # flat with a parapet
    t = 0.2
    parts = [solid_box((wing.x0, wing.y0, z0), (wing.x1, wing.y1, z0 + 0.25))]
    for lo, hi in (
        ((wing.x0, wing.y0, z0), (wing.x1, wing.y0 + t, z0 + 0.9)),
        ((wing.x0, wing.y1 - t, z0), (wing.x1, wing.y1, z0 + 0.9)),
        ((wing.x0, wing.y0, z0), (wing.x0 + t, wing.y1, z0 + 0.9)),
        ((wing.x1 - t, wing.y0, z0), (wing.x1, wing.y1, z0 + 0.9)),
    ):
        parts.append(solid_box(lo, hi))
    return parts


def _windows(rng: np.random.Generator, wing: Wing, storeys: int, storey_h: float) -> list:
    """Window frames and sills standing 8 cm proud of the walls on the wing's long sides."""
    parts = []
    for y, sign in ((wing.y0, -1.0), (wing.y1, 1.0)):
        n = max(1, int((wing.x1 - wing.x0) // 2.6))
        xs = np.linspace(wing.x0, wing.x1, n + 2)[1:-1]
        for s in range(storeys):
            zc = s * storey_h + 0.55 * storey_h
            for x in xs:
                hw, hh = 0.5 * rng.uniform(0.8, 1.3), 0.5 * rng.uniform(1.0, 1.5)
                for lo, hi in (
                    ((x - hw, y, zc - hh - 0.08), (x + hw, y + sign * 0.15, zc - hh)),  # sill
                    ((x - hw, y, zc + hh), (x + hw, y + sign * 0.08, zc + hh + 0.08)),  # lintel
                    ((x - hw - 0.08, y, zc - hh), (x - hw, y + sign * 0.08, zc + hh)),
                    ((x + hw, y, zc - hh), (x + hw + 0.08, y + sign * 0.08, zc + hh)),
                ):
                    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
                    parts.append(solid_box(lo, hi))
    return parts


def generate_house(seed: int) -> Mesh:
    """A house mesh, fully determined by ``seed``."""
    import trimesh

    rng = np.random.default_rng(seed)
    kind = FOOTPRINTS[int(rng.integers(len(FOOTPRINTS)))]
    wings = _footprint(rng, kind)
    storeys = int(rng.integers(1, 4))
    storey_h = rng.uniform(2.6, 3.2)
    height = storeys * storey_h
    roof_kind = ROOFS[int(rng.integers(len(ROOFS)))]
    parts = []
    for i, wing in enumerate(wings):
        wing_h = height if i == 0 else max(storey_h, height - storey_h * int(rng.integers(0, storeys)))
        parts.append(solid_box((wing.x0, wing.y0, 0.0), (wing.x1, wing.y1, wing_h)))
        parts.extend(_roof(rng, wing, wing_h, roof_kind))
        parts.extend(_windows(rng, wing, max(1, int(round(wing_h / storey_h))), storey_h))
    main = wings[0]
    # Chimney through the main roof.
    cx = rng.uniform(main.x0 + 1.0, main.x1 - 1.0)
    cy = rng.uniform(main.y0 + 1.0, main.y1 - 1.0)
    parts.append(solid_box((cx - 0.35, cy - 0.35, height - 0.5), (cx + 0.35, cy + 0.35, height + rng.uniform(2.0, 3.5))))
    # Dormers on pitched roofs: small gabled boxes on the front slope.
    if roof_kind in ("gable", "hip", "mansard") and rng.random() < 0.6:
        for x in np.linspace(main.x0, main.x1, 4)[1:-1]:
            y = main.y0 + 0.3 * (main.y1 - main.y0)
            parts.append(solid_box((x - 0.6, y - 0.6, height), (x + 0.6, y + 0.6, height + 1.3)))
            parts.append(convex_hull([(x - 0.75, y - 0.7, height + 1.3), (x + 0.75, y - 0.7, height + 1.3), (x + 0.75, y + 0.7, height + 1.3), (x - 0.75, y + 0.7, height + 1.3), (x, y - 0.7, height + 1.9), (x, y + 0.7, height + 1.9)]))
    # Front door frame, steps and a porch with columns on the front (-y) side.
    dx = rng.uniform(main.x0 + 1.5, main.x1 - 1.5)
    y0 = main.y0
    parts.append(solid_box((dx - 0.6, y0 - 0.1, 0.0), (dx + 0.6, y0, 2.3)))
    porch_d = rng.uniform(1.8, 3.0)
    pw = rng.uniform(2.5, 4.5)
    px0, px1 = max(main.x0, dx - pw / 2), min(main.x1, dx + pw / 2)
    deck = 0.45
    parts.append(solid_box((px0, y0 - porch_d, 0.0), (px1, y0, deck)))
    for k in range(3):  # steps
        parts.append(solid_box((dx - 0.8, y0 - porch_d - 0.35 * (k + 1), 0.0), (dx + 0.8, y0 - porch_d - 0.35 * k, deck * (3 - k) / 3)))
    col_h = min(storey_h, height) - 0.2
    for x in np.linspace(px0 + 0.2, px1 - 0.2, int(rng.integers(2, 5))):
        parts.append(solid_cylinder(x, y0 - porch_d + 0.2, deck, col_h, 0.12))
    parts.append(solid_box((px0 - 0.2, y0 - porch_d - 0.1, col_h), (px1 + 0.2, y0, col_h + 0.2)))
    # A balcony on the upper floor of the back side.
    if storeys >= 2 and rng.random() < 0.6:
        bx = rng.uniform(main.x0 + 1.5, main.x1 - 1.5)
        bz = storey_h
        side = main.y0 if len(wings) > 1 else main.y1
        sgn = -1.0 if side == main.y0 else 1.0
        ylo, yhi = sorted((side, side + sgn * 1.4))
        parts.append(solid_box((bx - 1.3, ylo, bz - 0.15), (bx + 1.3, yhi, bz)))
        rail_y = (ylo, ylo + 0.06) if sgn < 0 else (yhi - 0.06, yhi)
        parts.append(solid_box((bx - 1.3, rail_y[0], bz), (bx + 1.3, rail_y[1], bz + 1.0)))
    # A garage against one end.
    if rng.random() < 0.5:
        gx0 = main.x1
        parts.append(solid_box((gx0, main.y0, 0.0), (gx0 + 3.5, main.y0 + 6.0, 2.6)))
        parts.append(convex_hull([(gx0, main.y0 - 0.2, 2.6), (gx0 + 3.7, main.y0 - 0.2, 2.6), (gx0 + 3.7, main.y0 + 6.2, 2.6), (gx0, main.y0 + 6.2, 2.6), (gx0, main.y0 - 0.2, 3.4), (gx0, main.y0 + 6.2, 3.4)]))
    lo = np.min([p.bounds[0] for p in parts], axis=0)
    hi = np.max([p.bounds[1] for p in parts], axis=0)
    # Occluders: a fence along the front, a garden wall or hedge on one side, trees, a shed.
    margin = rng.uniform(1.5, 3.0)
    fy = lo[1] - margin
    fence_h = rng.uniform(1.2, 1.9)
    xs = np.arange(lo[0] - 1.0, hi[0] + 1.0, 1.8)
    for x in xs:
        parts.append(solid_box((x - 0.06, fy - 0.06, 0.0), (x + 0.06, fy + 0.06, fence_h)))
    for z in (0.35 * fence_h, 0.8 * fence_h):
        parts.append(solid_box((xs[0], fy - 0.03, z - 0.05), (xs[-1], fy + 0.03, z + 0.05)))
    for x in np.arange(xs[0], xs[-1], 0.3):  # pickets
        parts.append(solid_box((x, fy - 0.02, 0.0), (x + 0.12, fy + 0.02, 0.85 * fence_h)))
    wall_x = (hi[0] + rng.uniform(1.0, 2.5)) if rng.random() < 0.5 else (lo[0] - rng.uniform(1.0, 2.5))
    parts.append(solid_box((wall_x - 0.15, lo[1] - margin, 0.0), (wall_x + 0.15, hi[1] + 1.0, rng.uniform(1.5, 2.4))))
    for _ in range(int(rng.integers(1, 4))):
        ang = rng.uniform(0, 2 * math.pi)
        rad = 0.5 * np.linalg.norm(hi[:2] - lo[:2]) + rng.uniform(0.5, 3.0)
        tx, ty = rad * math.cos(ang), rad * math.sin(ang)
        trunk_h = rng.uniform(1.5, 3.0)
        parts.append(solid_cylinder(tx, ty, 0.0, trunk_h, 0.18, sections=8))
        crown = trimesh.creation.icosphere(subdivisions=1, radius=rng.uniform(1.2, 2.2))
        crown.apply_translation([tx, ty, trunk_h + 0.8 * crown.extents[2] / 2])
        parts.append(crown)
    if rng.random() < 0.5:
        sx, sy = hi[0] + rng.uniform(2.0, 4.0), rng.uniform(lo[1], hi[1])
        parts.append(solid_box((sx, sy, 0.0), (sx + 2.0, sy + 2.5, 2.0)))
        parts.append(convex_hull([(sx - 0.2, sy - 0.2, 2.0), (sx + 2.2, sy - 0.2, 2.0), (sx + 2.2, sy + 2.7, 2.0), (sx - 0.2, sy + 2.7, 2.0), (sx + 1.0, sy - 0.2, 2.8), (sx + 1.0, sy + 2.7, 2.8)]))
    merged = trimesh.util.concatenate(parts)
    v = np.asarray(merged.vertices, dtype=np.float64)
    v[:, :2] -= 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    v[:, 2] -= v[:, 2].min()
    return from_arrays(np.round(v, 9), np.asarray(merged.faces, dtype=np.int64), name=f"house_{seed:04d}")


def write_mesh(mesh: Mesh, path) -> None:
    """Write ``mesh`` to ``path`` (format from the suffix: .obj, .ply, .stl, .off, .glb)."""
    mesh.to_trimesh().export(str(path))
