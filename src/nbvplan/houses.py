"""Seeded procedural houses (our stand-in for Houses3K) with occluders around them, and farm compounds.

Each house rests on ``z = 0``, centred in x and y, Z up, metres. The same seed gives the same mesh,
bit for bit. Parts: a footprint (rectangle, L, T or U) of 1 to 3 storeys; a roof per wing (gable,
hip, flat with parapet, shed or mansard); a chimney; dormers on pitched roofs; window and door
frames; a porch with columns; a balcony; a garage; front steps; and occluders: fences, garden
walls, trees and a garden shed, placed so that parts of the walls are hidden from many views.
:func:`generate_compound` puts several such buildings around a yard (see :data:`COMPOUNDS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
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
        parts += _tree(rng, rad * math.cos(ang), rad * math.sin(ang), trunk=(1.5, 3.0), crown=(1.2, 2.2), trunk_r=0.18)
    if rng.random() < 0.5:
        sx, sy = hi[0] + rng.uniform(2.0, 4.0), rng.uniform(lo[1], hi[1])
        parts.append(solid_box((sx, sy, 0.0), (sx + 2.0, sy + 2.5, 2.0)))
        parts.append(convex_hull([(sx - 0.2, sy - 0.2, 2.0), (sx + 2.2, sy - 0.2, 2.0), (sx + 2.2, sy + 2.7, 2.0), (sx - 0.2, sy + 2.7, 2.0), (sx + 1.0, sy - 0.2, 2.8), (sx + 1.0, sy + 2.7, 2.8)]))
    return _finished(parts, f"house_{seed:04d}")


COMPOUNDS = ("farmstead", "courtyard", "cluster")
"""Layouts of :func:`generate_compound`: buildings on three sides of a walled yard; four wings
closed around an inner courtyard with a gate passage; a loose group of turned buildings inside a fence."""


def _turned(parts: list, yaw: float | None, x: float, y: float) -> list:
    """``parts`` (trimesh meshes, built about the origin) turned by ``yaw`` radians about Z, then
    moved to ``(x, y)``; ``yaw`` None turns a building's front (local -y) to face the origin."""
    import trimesh

    if yaw is None:
        yaw = math.atan2(-x, y)
    m = trimesh.transformations.rotation_matrix(yaw, (0.0, 0.0, 1.0))
    m[:2, 3] = (x, y)
    for part in parts:
        part.apply_transform(m)
    return parts


def _building(rng: np.random.Generator, w: float, d: float, barn: bool) -> list:
    """One building of a compound about the origin, its front (the door) facing -y: a box of
    ``w`` by ``d`` metres, sometimes with a rear wing, its own roof, windows and a door frame.
    A barn is one tall storey with a wide door."""
    storey_h = rng.uniform(4.0, 6.5) if barn else rng.uniform(2.6, 3.2)
    storeys = 1 if barn else int(rng.integers(1, 3))
    h = storeys * storey_h
    wings = [Wing(-w / 2, w / 2, -d / 2, d / 2)]
    if rng.random() < 0.35:  # a lower rear wing: an L-shaped footprint
        ww = rng.uniform(0.3, 0.5) * w
        x0 = -w / 2 if rng.random() < 0.5 else w / 2 - ww
        wings.append(Wing(x0, x0 + ww, d / 2 - 0.01, d / 2 + rng.uniform(3.0, 5.0)))
    roof = ("gable", "hip", "shed")[int(rng.integers(3))] if barn else ROOFS[int(rng.integers(len(ROOFS)))]
    parts = []
    for i, wing in enumerate(wings):
        wing_h = h if i == 0 else max(2.6, h - rng.uniform(0.5, 2.0))
        parts.append(solid_box((wing.x0, wing.y0, 0.0), (wing.x1, wing.y1, wing_h)))
        parts.extend(_roof(rng, wing, wing_h, roof))
        if not barn:
            parts.extend(_windows(rng, wing, storeys if i == 0 else 1, storey_h))
    dw, dh = (rng.uniform(1.8, 2.6), min(h - 0.5, rng.uniform(3.5, 4.5))) if barn else (0.6, 2.3)
    dx = rng.uniform(-w / 2 + dw + 0.5, w / 2 - dw - 0.5)
    for lo, hi in (
        ((dx - dw - 0.12, -d / 2 - 0.12, 0.0), (dx - dw, -d / 2, dh)),
        ((dx + dw, -d / 2 - 0.12, 0.0), (dx + dw + 0.12, -d / 2, dh)),
        ((dx - dw - 0.12, -d / 2 - 0.12, dh), (dx + dw + 0.12, -d / 2, dh + 0.15)),
    ):
        parts.append(solid_box(lo, hi))
    return parts


def _wall(x0: float, y0: float, x1: float, y1: float, height: float, gate: float = 0.0) -> list:
    """A 0.3 m thick wall from ``(x0, y0)`` to ``(x1, y1)`` on the ground, with a ``gate`` metres wide gap in its middle."""
    length = math.hypot(x1 - x0, y1 - y0)
    if length < 0.5:
        return []
    spans = [(0.0, length)] if gate <= 0 else [(0.0, (length - gate) / 2), ((length + gate) / 2, length)]
    parts = []
    for a, b in spans:
        if b - a > 0.3:
            parts.extend(_turned([solid_box((a, -0.15, 0.0), (b, 0.15, height))], math.atan2(y1 - y0, x1 - x0), x0, y0))
    return parts


def _fence(x0: float, y0: float, x1: float, y1: float, height: float) -> list:
    """A post-and-rail fence from ``(x0, y0)`` to ``(x1, y1)``: posts every 2 m and two rails."""
    length = math.hypot(x1 - x0, y1 - y0)
    if length < 1.0:
        return []
    parts = [solid_box((t - 0.07, -0.07, 0.0), (t + 0.07, 0.07, height)) for t in np.linspace(0.0, length, max(2, int(length // 2.0) + 1))]
    parts += [solid_box((0.0, -0.03, z - 0.06), (length, 0.03, z + 0.06)) for z in (0.4 * height, 0.85 * height)]
    return _turned(parts, math.atan2(y1 - y0, x1 - x0), x0, y0)


def _tree(rng: np.random.Generator, x: float, y: float, trunk=(1.5, 3.5), crown=(1.3, 2.8), trunk_r: float = 0.2) -> list:
    """A tree at ``(x, y)`` on the ground: a trunk of radius ``trunk_r`` and height drawn from
    the range ``trunk``, and a crown of radius drawn from ``crown`` (metres)."""
    import trimesh

    trunk_h = rng.uniform(*trunk)
    top = trimesh.creation.icosphere(subdivisions=1, radius=rng.uniform(*crown))
    top.apply_translation([x, y, trunk_h + 0.8 * top.extents[2] / 2])
    return [solid_cylinder(x, y, 0.0, trunk_h, trunk_r, sections=8), top]


def _finished(parts: list, name: str) -> Mesh:
    """``parts`` as one :class:`Mesh` called ``name``, centred in x and y and resting on ``z = 0``."""
    import trimesh

    merged = trimesh.util.concatenate(parts)
    v = np.asarray(merged.vertices, dtype=np.float64)
    v[:, :2] -= 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))
    v[:, 2] -= v[:, 2].min()
    return from_arrays(np.round(v, 9), np.asarray(merged.faces, dtype=np.int64), name=name)


def _props(rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float) -> list:
    """Clutter in the yard ``[x0, x1] x [y0, y1]``: round bales, a stack of square bales, a cart, a well, a woodpile."""
    parts = []
    for _ in range(int(rng.integers(2, 6))):
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        kind = int(rng.integers(5))
        if kind == 0:  # round bales
            for k in range(int(rng.integers(1, 4))):
                parts.append(solid_cylinder(x + 1.6 * k, y, 0.0, 1.2, 0.75, sections=10))
        elif kind == 1:  # square bales, stacked
            for k in range(int(rng.integers(1, 4))):
                parts.append(solid_box((x, y, 0.6 * k), (x + 2.4, y + 1.1, 0.6 * (k + 1))))
        elif kind == 2:  # a cart: a deck on two wheels and a shaft
            parts.append(solid_box((x, y, 0.7), (x + 3.0, y + 1.6, 0.8)))
            parts.append(solid_box((x + 1.2, y - 0.1, 0.0), (x + 1.8, y, 1.0)))
            parts.append(solid_box((x + 1.2, y + 1.6, 0.0), (x + 1.8, y + 1.7, 1.0)))
            parts.append(solid_box((x + 3.0, y + 0.7, 0.65), (x + 5.0, y + 0.9, 0.75)))
        elif kind == 3:  # a well with a little roof
            parts.append(solid_cylinder(x, y, 0.0, 0.9, 0.8, sections=12))
            parts.append(solid_box((x - 0.8, y - 0.05, 0.9), (x - 0.7, y + 0.05, 2.2)))
            parts.append(solid_box((x + 0.7, y - 0.05, 0.9), (x + 0.8, y + 0.05, 2.2)))
            parts.append(convex_hull([(x - 1.0, y - 0.7, 2.2), (x + 1.0, y - 0.7, 2.2), (x + 1.0, y + 0.7, 2.2), (x - 1.0, y + 0.7, 2.2), (x - 1.0, y, 2.7), (x + 1.0, y, 2.7)]))
        else:  # a woodpile against nothing in particular
            parts.append(solid_box((x, y, 0.0), (x + rng.uniform(2.0, 4.0), y + 0.9, rng.uniform(0.8, 1.6))))
    return parts


def generate_compound(seed: int, layout: str | None = None) -> Mesh:
    """A compound of several buildings around a yard, fully determined by ``seed`` (and ``layout``).

    ``layout`` is one of :data:`COMPOUNDS` (None: drawn from the seed). A farmstead has a house on
    the back of a 14-26 m yard, a barn and often a stable or shed on its sides, and a wall or fence
    with a gate closing the front; a courtyard farm closes four wings around an inner courtyard
    that only high views and the gate passage see; a cluster turns 3 to 5 buildings to arbitrary
    headings inside a fence. Props (bales, carts, a well, woodpiles) stand in the yard and trees
    around it. Rests on ``z = 0``, centred in x and y, Z up, metres; about 25 to 60 m across.
    """

    rng = np.random.default_rng([seed, 1])  # a stream of its own: compound k is not house k
    drawn = COMPOUNDS[int(rng.integers(len(COMPOUNDS)))]  # drawn either way: a layout asked for is the compound drawn with it
    layout = drawn if layout is None else layout
    if layout not in COMPOUNDS:
        raise InputError(f"layout {layout!r} is not a compound layout; choose one of: {', '.join(COMPOUNDS)}")
    yw, yd = rng.uniform(14.0, 26.0), rng.uniform(12.0, 22.0)  # the yard
    parts = []
    if layout == "farmstead":
        hd = rng.uniform(7.0, 10.0)
        parts += _turned(_building(rng, rng.uniform(0.5, 0.8) * yw, hd, barn=False), 0.0, rng.uniform(-0.15, 0.15) * yw, yd / 2 + hd / 2)
        bd = rng.uniform(9.0, 14.0)
        side = 1.0 if rng.random() < 0.5 else -1.0
        parts += _turned(_building(rng, rng.uniform(0.7, 1.0) * yd, bd, barn=True), None, side * (yw / 2 + bd / 2), 0.0)
        if rng.random() < 0.7:
            sd = rng.uniform(5.0, 8.0)
            sy = rng.uniform(-0.2, 0.2) * yd
            parts += _turned(_building(rng, rng.uniform(0.4, 0.8) * yd, sd, barn=rng.random() < 0.5), None, -side * (yw / 2 + sd / 2), sy)
        else:
            parts += _wall(-side * yw / 2, -yd / 2, -side * yw / 2, yd / 2, rng.uniform(1.6, 2.4))  # the side opposite the barn
        if rng.random() < 0.6:
            parts += _wall(-yw / 2, -yd / 2, yw / 2, -yd / 2, rng.uniform(1.6, 2.6), gate=rng.uniform(3.5, 5.0))
        else:
            parts += _fence(-yw / 2, -yd / 2, -2.5, -yd / 2, rng.uniform(1.1, 1.6)) + _fence(2.5, -yd / 2, yw / 2, -yd / 2, rng.uniform(1.1, 1.6))
    elif layout == "courtyard":
        d = rng.uniform(7.0, 10.0)
        ow = yw + 2 * d  # the outer width: the back wing spans the side wings too
        parts += _turned(_building(rng, ow, d, barn=False), 0.0, 0.0, yd / 2 + d / 2)  # back wing, front to the yard
        for sgn in (-1.0, 1.0):  # side wings, the yard's length
            parts += _turned(_building(rng, yd + 0.02, d, barn=rng.random() < 0.5), None, sgn * (yw / 2 + d / 2), 0.0)
        gate = rng.uniform(3.5, 4.5)
        half = (ow - gate) / 2
        for sgn in (-1.0, 1.0):  # the front wing in two halves, turned to face the yard
            parts += _turned(_building(rng, half, d, barn=rng.random() < 0.5), math.pi, sgn * (gate / 2 + half / 2), -yd / 2 - d / 2)
        arch_z = rng.uniform(3.6, 4.4)
        parts.append(solid_box((-gate / 2 - 0.05, -yd / 2 - d, arch_z), (gate / 2 + 0.05, -yd / 2, arch_z + rng.uniform(1.5, 2.5))))
    else:  # a cluster inside a fence
        placed: list[tuple[float, float, float]] = []
        for k in range(int(rng.integers(3, 6))):
            w, d = rng.uniform(6.0, 14.0), rng.uniform(5.0, 10.0)
            r = 0.5 * math.hypot(w, d)
            for _ in range(200):
                x, y = rng.uniform(-yw / 2, yw / 2), rng.uniform(-yd / 2, yd / 2)
                if all(math.hypot(x - px, y - py) > 0.8 * (r + pr) + 1.0 for px, py, pr in placed):
                    break
            else:  # no room left: the group has its buildings
                continue
            placed.append((x, y, r))
            parts += _turned(_building(rng, w, d, barn=k > 0 and rng.random() < 0.4), rng.uniform(0.0, 2 * math.pi), x, y)
        span = max(abs(px) + pr for px, _, pr in placed) + 3.0, max(abs(py) + pr for _, py, pr in placed) + 3.0
        corners = [(-span[0], -span[1]), (span[0], -span[1]), (span[0], span[1]), (-span[0], span[1])]
        fence_h = rng.uniform(1.1, 1.7)
        for k, (a, b) in enumerate(zip(corners, corners[1:] + corners[:1])):
            if k == 0:  # the front side with a gap for the drive
                parts += _fence(a[0], a[1], -2.5, a[1], fence_h) + _fence(2.5, a[1], b[0], b[1], fence_h)
            else:
                parts += _fence(a[0], a[1], b[0], b[1], fence_h)
    parts += _props(rng, -yw / 2 + 1.5, yw / 2 - 5.0, -yd / 2 + 1.5, yd / 2 - 2.0)
    lo = np.min([p.bounds[0] for p in parts], axis=0)
    hi = np.max([p.bounds[1] for p in parts], axis=0)
    for _ in range(int(rng.integers(2, 7))):  # trees around the compound
        ang = rng.uniform(0, 2 * math.pi)
        rad = rng.uniform(1.5, 4.0)  # beyond the footprint's edge, on the ellipse through its sides
        parts += _tree(rng, (0.5 * (hi[0] - lo[0]) + rad) * math.cos(ang), (0.5 * (hi[1] - lo[1]) + rad) * math.sin(ang))
    return _finished(parts, f"compound_{seed:04d}")


def write_mesh(mesh: Mesh, path) -> None:
    """Write ``mesh`` to ``path`` (format from the suffix: .obj, .ply, .stl, .off, .glb)."""
    mesh.to_trimesh().export(str(path))
