"""A seeded generator of interiors to plan inside: rooms and L-shaped flats, furnished.

Each interior stands on ``z = 0`` (the floor's top), Z up, metres, centred in x and y; the same
seed (and the same furniture files) gives the same mesh, bit for bit. Parts: a floor and a ceiling
slab; walls 0.15 m thick with window openings (holes to the outside, whose sills and lintels are
part of the wall) and, in a flat, a partition wall between the two wings with a door opening;
0 to 2 floor-to-ceiling columns; furniture of simple primitives (tables, chairs, cabinets, sofas,
beds, shelves) or meshes given by path, placed without overlapping, off the walls and out of the
door's way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import Mesh, from_arrays
from .primitives import solid_box, solid_cylinder

# trimesh is imported inside the functions that use it: importing this module (as the CLI does) stays fast.

WALL = 0.15
"""Wall thickness, metres."""
KINDS = ("room", "flat")


@dataclass(frozen=True)
class Rect:
    """An axis-aligned floor rectangle, metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    def shrink(self, m: float) -> "Rect":
        return Rect(self.x0 + m, self.y0 + m, self.x1 - m, self.y1 - m)

    def overlaps(self, o: "Rect") -> bool:
        return self.x0 < o.x1 and o.x0 < self.x1 and self.y0 < o.y1 and o.y0 < self.y1


def _wall(a: tuple[float, float], b: tuple[float, float], height: float, openings=()) -> list:
    """Boxes of a straight axis-aligned wall from ``a`` to ``b`` (its centre line), full height,
    with rectangular ``openings`` ``(s0, s1, z0, z1)`` (``s``: distance along the wall from ``a``)."""
    (ax, ay), (bx, by) = a, b
    length = abs(bx - ax) + abs(by - ay)
    along_x = abs(bx - ax) > 0

    def piece(s0, s1, z0, z1):
        if s1 - s0 <= 1e-6 or z1 - z0 <= 1e-6:
            return None
        if along_x:
            x0, x1 = min(ax, bx) + s0, min(ax, bx) + s1
            return solid_box((x0, ay - WALL / 2, z0), (x1, ay + WALL / 2, z1))
        y0, y1 = min(ay, by) + s0, min(ay, by) + s1
        return solid_box((ax - WALL / 2, y0, z0), (ax + WALL / 2, y1, z1))

    parts, s = [], 0.0
    for s0, s1, z0, z1 in sorted(openings):
        parts += [piece(s, s0, 0.0, height), piece(s0, s1, 0.0, z0), piece(s0, s1, z1, height)]
        s = s1
    parts.append(piece(s, length, 0.0, height))
    return [p for p in parts if p is not None]


def _windows(rng: np.random.Generator, length: float) -> list[tuple[float, float, float, float]]:
    """0 to 2 window openings along a wall of ``length`` metres."""
    out, s = [], 0.6
    for _ in range(int(rng.integers(0, 3))):
        w = rng.uniform(0.8, 1.6)
        s0 = s + rng.uniform(0.2, 1.5)
        if s0 + w > length - 0.6:
            break
        out.append((s0, s0 + w, rng.uniform(0.8, 1.0), rng.uniform(1.9, 2.2)))
        s = s0 + w
    return out


def _table(x, y, w, d, h=0.75):
    parts = [solid_box((x - w / 2, y - d / 2, h - 0.04), (x + w / 2, y + d / 2, h))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = x + sx * (w / 2 - 0.06), y + sy * (d / 2 - 0.06)
            parts.append(solid_box((lx - 0.03, ly - 0.03, 0.0), (lx + 0.03, ly + 0.03, h - 0.04)))
    return parts


def _chair(x, y):
    return _table(x, y, 0.45, 0.45, 0.45) + [solid_box((x - 0.225, y + 0.19, 0.45), (x + 0.225, y + 0.225, 0.95))]


def _furniture(rng: np.random.Generator, kind: str, x: float, y: float, w: float, d: float) -> list:
    """Primitive furniture of ``kind`` filling the ``w`` x ``d`` footprint centred at ``x, y``."""
    if kind == "table":
        parts = _table(x, y, w, d)
        for cx in (x - w / 4, x + w / 4):
            parts += _chair(cx, y + d / 2 + 0.3)
        return parts
    if kind == "cabinet":
        return [solid_box((x - w / 2, y - d / 2, 0.0), (x + w / 2, y + d / 2, rng.uniform(0.8, 2.0)))]
    if kind == "shelf":
        h = rng.uniform(1.4, 2.1)
        parts = [solid_box((x - w / 2, y - d / 2, 0.0), (x - w / 2 + 0.03, y + d / 2, h)), solid_box((x + w / 2 - 0.03, y - d / 2, 0.0), (x + w / 2, y + d / 2, h))]
        for z in np.linspace(0.1, h, 5):
            parts.append(solid_box((x - w / 2, y - d / 2, z - 0.03), (x + w / 2, y + d / 2, z)))
        return parts
    if kind == "sofa":
        return [solid_box((x - w / 2, y - d / 2, 0.0), (x + w / 2, y + d / 2, 0.45)), solid_box((x - w / 2, y + d / 2 - 0.2, 0.45), (x + w / 2, y + d / 2, 0.85))]
    # bed
    return [solid_box((x - w / 2, y - d / 2, 0.0), (x + w / 2, y + d / 2, 0.5)), solid_box((x - w / 2, y + d / 2 - 0.08, 0.0), (x + w / 2, y + d / 2, 1.0))]


FURNITURE = {"table": (1.2, 1.8, 0.7, 1.0), "cabinet": (0.6, 1.6, 0.4, 0.6), "shelf": (0.8, 1.6, 0.3, 0.4), "sofa": (1.6, 2.2, 0.8, 1.0), "bed": (1.4, 2.0, 1.9, 2.1)}
"""Primitive furniture: width range and depth range, metres."""


def _mesh_part(mesh: Mesh, rng: np.random.Generator, x: float, y: float, size: float):
    import trimesh

    t = mesh.to_trimesh()
    t.apply_scale(size / max(float(np.max(t.extents)), 1e-9))
    t.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * math.pi), (0, 0, 1)))
    lo, hi = t.bounds
    t.apply_translation([x - 0.5 * (lo[0] + hi[0]), y - 0.5 * (lo[1] + hi[1]), -lo[2]])
    return t


def generate_room(seed: int, kind: str | None = None, furniture: tuple[Mesh, ...] = ()) -> Mesh:
    """A furnished interior, seeded.

    Parameters
    ----------
    seed : int
        Fixes everything.
    kind : {"room", "flat"}, optional
        One rectangular room, or an L-shaped flat of two wings joined by a door (default: drawn).
    furniture : tuple of Mesh
        Meshes placed among the primitives (each scaled to 0.6 to 1.4 m, turned about Z).

    Returns
    -------
    Mesh
        Z up, metres, the floor's top at ``z = 0``, named ``room_{seed:04d}``.
    """
    import trimesh

    rng = np.random.default_rng(seed)
    kind = kind or KINDS[int(rng.integers(len(KINDS)))]
    height = rng.uniform(2.5, 3.2)
    W, D = rng.uniform(4.0, 7.0), rng.uniform(3.5, 5.5)
    wings = [Rect(0.0, 0.0, W, D)]
    door = None
    if kind == "flat":
        w2, d2 = rng.uniform(3.0, 5.0), rng.uniform(2.8, D - 0.4)
        wings.append(Rect(W, 0.0, W + w2, d2))
        door = (rng.uniform(0.4, d2 - 1.3), 0.9)  # along the partition x = W: start, width
    parts = []
    for r in wings:  # slabs
        parts.append(solid_box((r.x0 - WALL / 2, r.y0 - WALL / 2, -0.2), (r.x1 + WALL / 2, r.y1 + WALL / 2, 0.0)))
        parts.append(solid_box((r.x0 - WALL / 2, r.y0 - WALL / 2, height), (r.x1 + WALL / 2, r.y1 + WALL / 2, height + 0.2)))
    main = wings[0]
    walls = [((main.x0, main.y0), (main.x1, main.y0)), ((main.x0, main.y1), (main.x1, main.y1)), ((main.x0, main.y0), (main.x0, main.y1))]
    if kind == "flat":
        wing = wings[1]
        walls += [((wing.x0, wing.y0), (wing.x1, wing.y0)), ((wing.x0, wing.y1), (wing.x1, wing.y1)), ((wing.x1, wing.y0), (wing.x1, wing.y1)),
                  ((main.x1, wing.y1), (main.x1, main.y1))]
        s0, w = door
        parts += _wall((main.x1, 0.0), (main.x1, wing.y1), height, [(s0, s0 + w, 0.0, 2.1)])
    else:
        walls.append(((main.x1, main.y0), (main.x1, main.y1)))
    for a, b in walls:
        length = abs(b[0] - a[0]) + abs(b[1] - a[1])
        parts += _wall(a, b, height, _windows(rng, length))
    # Keep-out zones: a band along the walls, the door's swing, and whatever is placed.
    taken: list[Rect] = []
    if door is not None:
        taken.append(Rect(main.x1 - 1.0, door[0] - 0.2, main.x1 + 1.0, door[0] + door[1] + 0.2))
    for _ in range(int(rng.integers(0, 3))):
        r = wings[int(rng.integers(len(wings)))].shrink(1.0)
        if r.x1 <= r.x0 or r.y1 <= r.y0:
            continue
        x, y = rng.uniform(r.x0, r.x1), rng.uniform(r.y0, r.y1)
        if rng.random() < 0.5:
            parts.append(solid_box((x - 0.15, y - 0.15, 0.0), (x + 0.15, y + 0.15, height)))
        else:
            parts.append(solid_cylinder(x, y, 0.0, height, 0.18))
        taken.append(Rect(x - 0.5, y - 0.5, x + 0.5, y + 0.5))
    items = [("mesh", m) for m in furniture] + [(k, None) for k in rng.choice(list(FURNITURE), size=int(rng.integers(3, 8)))]
    for name, mesh in items:
        for _ in range(30):  # rejection sampling of a free spot
            wing = wings[int(rng.integers(len(wings)))]
            if name == "mesh":
                w = d = rng.uniform(0.6, 1.4)
            else:
                (wl, wh, dl, dh) = FURNITURE[str(name)]
                w, d = rng.uniform(wl, wh), rng.uniform(dl, dh)
            if rng.random() < 0.5:
                w, d = d, w
            inner = wing.shrink(WALL / 2 + 0.1)
            if inner.x1 - inner.x0 < w or inner.y1 - inner.y0 < d:
                continue
            x, y = rng.uniform(inner.x0 + w / 2, inner.x1 - w / 2), rng.uniform(inner.y0 + d / 2, inner.y1 - d / 2)
            spot = Rect(x - w / 2 - 0.3, y - d / 2 - 0.3, x + w / 2 + 0.3, y + d / 2 + 0.3)
            if any(spot.overlaps(t) for t in taken):
                continue
            taken.append(spot)
            if name == "mesh":
                parts.append(_mesh_part(mesh, rng, x, y, w))
            else:
                parts += _furniture(rng, str(name), x, y, w, d)
            break
    merged = trimesh.util.concatenate(parts)
    v = np.asarray(merged.vertices, dtype=np.float64)
    v[:, :2] -= 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    return from_arrays(np.round(v, 9), np.asarray(merged.faces, dtype=np.int64), name=f"room_{seed:04d}")
