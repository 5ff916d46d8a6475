"""An occupancy map of the scene: which space the depth has shown free, which occupied, which unknown.

The map is a dense voxel grid over a box of the level frame (Z up, metres). Every depth image
updates it as OctoMap does (Hornung et al., 2013): a voxel holding a measured surface point gets a
*hit*, a voxel the rays crossed before reaching the surface gets a *miss*, once per image each,
added as clamped log-odds; a voxel no image has updated is *unknown*. A voxel is free when its
log-odds are below 0 and occupied when above.

The free voxels of one image are found by projection rather than by marching rays, by one of two
rules. OctoMap's (simulated plans): a voxel is free when some ray of the image crosses it whole
before reaching its measured surface, and no ray of the image ends in it; the rays tested are those
through a window of pixels about its centre's projection that stays inside the voxel's image (the
depth max-pooled over windows of a few fixed sizes). The strict one (recorded frames): every
measured ray through a window holding the voxel's whole image must cross it (the depth min-pooled
over the pixels with a return), and at least half of the window's pixels must have measured one,
so every point of a free voxel lies in front of the surface measured about it. Either way a pixel
without a return frees nothing. With a ``body_radius``, the camera's own position is taken as
free: a ball of that radius about it is marked so (the vehicle was there), except where a surface
was measured. Simulated plans use twice the clearance plus three voxels; recorded frames
0.2 m plus one voxel, the space a hand-held camera or a small drone takes up.

Safety queries (:meth:`OccupancyMap.clearance`, :meth:`OccupancyMap.segment_clear`,
:class:`Routes`) count occupied *and* unknown voxels as obstacles: a vehicle flying by
the map goes only where the depth has shown space to be free.
"""

from __future__ import annotations

import math

import numpy as np

from .arrays import bounds
from .camera import Intrinsics, backproject
from .errors import PlanningError

# SciPy and scikit-image are imported inside the functions that use them: importing this module stays fast.

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
"""Voxel states of :meth:`OccupancyMap.states`."""

HIT, MISS = 0.85, -0.4
"""Log-odds added by one image's hit and miss (OctoMap's defaults: p 0.7 and 0.4)."""

CLAMP = (-2.0, 3.5)
"""Log-odds clamping bounds (OctoMap's defaults: p 0.12 and 0.97)."""

POOL_RADII = (0, 1, 2, 3, 4, 6, 8, 11, 16, 22, 32, 45, 64)
"""Half-widths, pixels, of the pooled depth images a voxel's rays are looked up in."""

TIGHT_COST = 4.0
"""Cost per metre of a route step through a voxel that keeps the margin with less than a voxel
diagonal to spare (a wider corridor costs 1)."""

ESCAPE_MIN_VOXELS = 0.0
"""Within the escape, a leg keeps at least this many map voxels from space not known free: 0, its
samples (every half voxel) lie inside free voxels."""
ESCAPE_MARGINS = 16.0
"""A leg from where the vehicle stands nearer the unknown than the clearance must gain it within
this many clearances, inside known-free voxels on the way (:meth:`OccupancyMap.segment_clear`):
a camera at the apex of the cone its depth carved free gains it in 2 where the object fills the
frame (half-angle 30 degrees), in about 10 where it fills a sixth of it (a house seen by a drone
from 30 m, its map voxels 0.3 m, the rest of the frame sky that frees nothing)."""

NEAR_SHARE = 0.1
"""The near-field rule frees a voxel where at least this share of its image measured a depth, all
beyond it: near the camera a voxel's image is much of the frame, and a drone's frame is mostly sky
(no return: out of range); a surface nearer than the voxel anywhere in it keeps it unknown."""

NEAR_FIELD_VOXELS = 2.0
"""The near-field rule (:meth:`OccupancyMap._near_field`) is tried on voxels this many voxel
images' worth nearer the camera than where the largest pooled window still holds one."""

STRICT_SHARE = 0.5
"""The strict rule frees a voxel only where at least this share of the pixels of its image measured a depth."""


def map_voxel_size(lo: np.ndarray, hi: np.ndarray, finest: float, max_voxels: int = 3_000_000) -> float:
    """The voxel edge, metres, for a map of the box ``lo``..``hi`` ``(3,)``: ``finest``, or coarser
    where the box would need more than ``max_voxels`` voxels."""
    volume = float(np.prod(np.maximum(np.asarray(hi, float) - np.asarray(lo, float), 1e-9)))
    return max(float(finest), (volume / max_voxels) ** (1.0 / 3.0))


def pooled_depth(depth: np.ndarray, k: Intrinsics) -> tuple[np.ndarray, Intrinsics]:
    """``depth (H, W)`` min-pooled over 2 x 2 blocks, a block with a pixel without return giving 0,
    and the intrinsics of the pooled image (pixel centres at integers: ``c' = (c - 0.5) / 2``)."""
    h, w = (depth.shape[0] // 2) * 2, (depth.shape[1] // 2) * 2
    d = np.asarray(depth[:h, :w], dtype=np.float32).reshape(h // 2, 2, w // 2, 2)
    valid = (d > 0).all(axis=(1, 3))
    pooled = np.where(valid, d.min(axis=(1, 3)), 0.0).astype(np.float32)
    return pooled, Intrinsics(k.fx / 2, k.fy / 2, (k.cx - 0.5) / 2, (k.cy - 0.5) / 2, w // 2, h // 2)


def _dilate_box(mask: np.ndarray) -> np.ndarray:
    """``(X, Y, Z) bool``: ``mask`` grown by its 26 neighbours (a 3 x 3 x 3 box, axis by axis)."""
    out = mask.copy()
    for axis in range(3):
        cur = out.copy()
        lo = tuple(slice(1, None) if a == axis else slice(None) for a in range(3))
        hi = tuple(slice(None, -1) if a == axis else slice(None) for a in range(3))
        out[lo] |= cur[hi]
        out[hi] |= cur[lo]
    return out


def window_count(mask: np.ndarray, radius: int) -> np.ndarray:
    """``(H, W) int64``: how many pixels of each ``(2 radius + 1)``-square window of ``mask``
    ``(H, W) bool`` are True (none beyond the border), from a summed-area table."""
    size = 2 * radius + 1
    table = np.zeros((mask.shape[0] + size, mask.shape[1] + size), dtype=np.int64)
    table[1:, 1:] = np.pad(mask, radius).astype(np.int64).cumsum(axis=0).cumsum(axis=1)
    return table[size:, size:] - table[:-size, size:] - table[size:, :-size] + table[:-size, :-size]


def frame_extent(frame) -> np.ndarray:
    """``(2, 3) float64`` box (min, max) of a recorded frame's measured points and its camera centre."""
    pts = np.concatenate([frame.world_points[0], frame.pose[None, :3, 3]])
    return np.stack(bounds(pts))


def frame_region(extent: np.ndarray, voxel: float, body_radius: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The lattice index range ``lo``, ``hi`` (exclusive) ``(3,) int64`` a frame with box
    ``extent`` ``(2, 3)`` may update: the box grown by :data:`REGION_PAD` voxels and the camera's
    body, which holds every voxel its rays can carve or hit (the strict rule frees only what lies
    before a finite measured depth: a pixel with ``inf`` frees nothing)."""
    pad = REGION_PAD + (0 if body_radius is None else int(math.ceil(body_radius / voxel)))
    return np.floor(extent[0] / voxel).astype(np.int64) - pad, np.floor(extent[1] / voxel).astype(np.int64) + 1 + pad


REGION_PAD = 3
"""Voxels by which a frame's region exceeds the box of its points and camera (its carve windows
reach a fraction of a voxel past its rays; the body ball one voxel past its radius)."""


def _samples(k: int) -> np.ndarray:
    """``(k,) or (k + 1,) float64`` parameters along a piece: its ends and the midpoints of an even
    number (``k - 2`` or one more) of equal parts between (no sample at the middle of a piece between two voxel centres, which is a corner
    the piece only touches, assigned to a third voxel)."""
    if k <= 2:
        return np.array([0.0, 1.0])
    parts = k - 2 + (k % 2)  # an even number of parts: none has its midpoint at the middle
    return np.concatenate([[0.0], (np.arange(parts) + 0.5) / parts, [1.0]])


class OccupancyMap:
    """A dense occupancy grid.

    Parameters
    ----------
    lo, hi : (3,) float
        Corners of the mapped box, level frame, metres. Space outside it is unknown.
    voxel : float
        Voxel edge, metres. Voxel ``(i, j, k)`` spans ``lo + voxel * [i, i+1) x ...``.
    body_radius : float, optional
        Radius of the ball about each camera position that is marked free, metres (plus
        ``body_pad`` voxels); None: none is.
    body_pad : float
        Voxels added to ``body_radius`` (3 in simulated plans, 1 for recorded frames).
    strict : bool
        Free only what every ray through a voxel's image shows free (recorded frames), instead of
        OctoMap's rule (some ray crosses it; simulated plans).
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray, voxel: float, body_radius: float | None = None, strict: bool = False, body_pad: float = 3.0) -> None:
        if not np.isfinite(voxel) or voxel <= 0:
            raise PlanningError(f"occupancy voxel {voxel} is not a positive length")
        self.origin = np.asarray(lo, dtype=np.float64).reshape(3)
        self.voxel = float(voxel)
        self.shape = tuple(int(n) for n in np.maximum(np.ceil((np.asarray(hi, float) - self.origin) / voxel), 1).astype(int))
        self.body_radius = body_radius
        self.body_pad = float(body_pad)
        self.strict = strict
        self.logodds = np.zeros(self.shape, dtype=np.float32)
        """(X, Y, Z) float32 log-odds of occupancy; 0 where no image has updated the voxel."""
        self.updated = np.zeros(self.shape, dtype=bool)
        """(X, Y, Z) bool: some image updated the voxel (else it is unknown)."""
        self.images = 0
        """Depth images integrated so far."""
        self.lattice: np.ndarray | None = None
        """(3,) int64 lattice index of voxel (0, 0, 0) for a map on the level frame's lattice
        (:meth:`on_lattice`); None: the voxels are placed from ``lo``."""
        self._centres: np.ndarray | None = None
        self._free: np.ndarray | None = None
        self._border = None
        self._distance: np.ndarray | None = None

    # ----------------------------------------------------------------------------------- layout
    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def centres(self) -> np.ndarray:
        """``(X*Y*Z, 3) float32`` voxel centres, C order, metres (made once)."""
        if self._centres is None:
            if self.lattice is not None:  # from the lattice index alone: the same value in a map of any box
                axes = [(self.lattice[a] + np.arange(self.shape[a]) + 0.5) * self.voxel for a in range(3)]
            else:
                axes = [self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.voxel for a in range(3)]
            g = np.meshgrid(*axes, indexing="ij")
            self._centres = np.stack([x.ravel() for x in g], axis=1).astype(np.float32)
        return self._centres

    def index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(N, 3) int64`` voxel index of each point ``(N, 3)`` and ``(N,) bool`` whether it is inside the box."""
        if self.lattice is not None:
            idx = np.floor(np.asarray(points, dtype=np.float64) / self.voxel).astype(np.int64) - self.lattice
        else:
            idx = np.floor((np.asarray(points, dtype=np.float64) - self.origin) / self.voxel).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.asarray(self.shape)), axis=1)
        return idx, inside

    def states(self) -> np.ndarray:
        """``(X, Y, Z) uint8``: :data:`UNKNOWN`, :data:`FREE` or :data:`OCCUPIED` per voxel."""
        out = np.zeros(self.shape, dtype=np.uint8)
        out[self.free_mask()] = FREE
        out[self.updated & (self.logodds > 0)] = OCCUPIED
        return out

    def state_at(self, points: np.ndarray) -> np.ndarray:
        """``(N,) uint8`` state of the voxel holding each point ``(N, 3)`` (outside the box: unknown)."""
        idx, inside = self.index(points)
        out = np.zeros(len(idx), dtype=np.uint8)
        s = self.states()
        out[inside] = s[tuple(idx[inside].T)]
        return out

    # ------------------------------------------------------------------------------ integration
    def integrate(self, depth: np.ndarray, pose: np.ndarray, intrinsics: Intrinsics, hits: np.ndarray | None = None,
                  region: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Add one depth image.

        Parameters
        ----------
        depth : (H, W) float
            Camera-z depth, metres; 0 or nan: no return (frees nothing); inf: the ray met no
            surface at any range (a simulated sensor's miss: frees the whole ray).
        pose : (4, 4) float
            Camera-to-world matrix (OpenCV axes), level frame.
        intrinsics : Intrinsics
            Of ``depth``.
        hits : (M, 3) float, optional
            The measured surface points (default: ``depth`` back-projected).
        region : ((3,), (3,)) int, optional
            Voxel index range ``lo`` (inclusive) to ``hi`` (exclusive), inside the map: only
            these voxels are carved, hit or freed (default: the whole map).
        """
        depth = np.where(depth > 0, depth, 0.0).astype(np.float32)  # nan -> 0
        if hits is None:
            hits = backproject(depth, pose, intrinsics)[0]
        hit = np.zeros(self.size, dtype=bool)
        idx, inside = self.index(hits)
        hit[np.ravel_multi_index(tuple(idx[inside].T), self.shape)] = True
        if region is None:
            free = self._carve(depth, pose, intrinsics, self.centres())
            if self.body_radius is not None:
                free |= self._body(pose[:3, 3])
        else:
            sub = np.ravel_multi_index(np.ix_(*(np.arange(a, b) for a, b in zip(*region))), self.shape).ravel()
            free = np.zeros(self.size, dtype=bool)
            free[sub] = self._carve(depth, pose, intrinsics, self.centres()[sub])
            if self.body_radius is not None:
                free |= self._body(pose[:3, 3])
            keep = np.zeros(self.size, dtype=bool)
            keep[sub] = True
            free &= keep
            hit &= keep
        free &= ~hit
        lo = self.logodds.reshape(-1)
        lo[free] += MISS
        lo[hit] += HIT
        np.clip(lo, *CLAMP, out=lo)
        upd = self.updated.reshape(-1)
        upd |= free | hit
        self.images += 1
        self._changed()

    def _carve(self, depth: np.ndarray, pose: np.ndarray, k: Intrinsics, c: np.ndarray) -> np.ndarray:
        """``(M,) bool``: which of the voxels with centres ``c`` ``(M, 3) float32`` this image shows
        free (OctoMap's rule, or the strict one)."""
        from .grid_kernels import window_max, window_min  # deferred: Numba's import is slow

        rot = pose[:3, :3].astype(np.float32)
        cam = (c - pose[:3, 3].astype(np.float32)) @ rot
        z = cam[:, 2]
        half = 0.5 * math.sqrt(3.0) * self.voxel
        out = np.zeros(len(c), dtype=bool)
        sel = np.flatnonzero(z > half)
        if len(sel) == 0:
            return out
        zs = z[sel]
        u = k.fx * cam[sel, 0] / zs + k.cx
        v = k.fy * cam[sel, 1] / zs + k.cy
        radii = np.asarray(POOL_RADII, dtype=np.float32)
        if self.strict:  # a window holding the voxel's whole image: every ray through it must cross the voxel
            reach = half * max(k.fx, k.fy) / (zs - half)
            level = np.searchsorted(radii, reach, side="left")
        else:  # a window inside the voxel's image: some ray through it crosses the voxel
            inscribed = 0.5 * self.voxel * min(k.fx, k.fy) / (zs + half)
            level = np.searchsorted(radii, inscribed, side="right") - 1
        ui, vi = np.rint(u).astype(np.int64), np.rint(v).astype(np.int64)
        rad = np.asarray(POOL_RADII + (10**9,), dtype=np.int64)[level]
        inside = (ui - rad >= 0) & (vi - rad >= 0) & (ui + rad < k.width) & (vi + rad < k.height)
        valid = depth > 0
        measured = np.where(valid, depth, np.inf)  # strict: a pixel without a return neither frees nor blocks
        for lv, radius in enumerate(POOL_RADII):
            m = inside & (level == lv)
            if not m.any():
                continue
            if not self.strict:
                pooled = depth if radius == 0 else window_max(depth, radius, 0.0)
                d = pooled[vi[m], ui[m]]
                out[sel[m]] = (d > 0) & (zs[m] + half < d)
                continue
            pooled = measured if radius == 0 else window_min(measured, radius, 0.0)
            enough = valid if radius == 0 else window_count(valid, radius) >= STRICT_SHARE * (2 * radius + 1) ** 2
            d = pooled[vi[m], ui[m]]
            out[sel[m]] = enough[vi[m], ui[m]] & np.isfinite(d) & (zs[m] + half < d)
        if self.strict:
            near = sel[~inside]
            near = near[z[near] - half < NEAR_FIELD_VOXELS * self.voxel * max(k.fx, k.fy) / max(POOL_RADII)]
            if len(near):
                out[near] = self._near_field(depth, pose, k, c[near])
        return out

    def _near_field(self, depth: np.ndarray, pose: np.ndarray, k: Intrinsics, c: np.ndarray) -> np.ndarray:
        """The strict rule for voxels near the camera whose image is wider than the largest pooled
        window: a voxel lying wholly inside the image's frustum is free where at least
        :data:`NEAR_SHARE` of the pixels of its image's bounding box measured a depth and every
        one of them lies beyond it (the space between a camera and what it sees is free, down to
        the body ball about it)."""
        half = 0.5 * self.voxel
        corners = np.array([[x, y, zz] for x in (-half, half) for y in (-half, half) for zz in (-half, half)], dtype=np.float32)
        rot = pose[:3, :3].astype(np.float32)
        cam = ((c[:, None, :] + corners[None]) - pose[:3, 3].astype(np.float32)) @ rot  # (M, 8, 3)
        z = cam[..., 2]
        out = np.zeros(len(c), dtype=bool)
        ok = np.all(z > 1e-3, axis=1)
        u = k.fx * cam[..., 0] / np.where(ok[:, None], z, 1.0) + k.cx
        v = k.fy * cam[..., 1] / np.where(ok[:, None], z, 1.0) + k.cy
        u0, u1 = np.floor(u.min(axis=1)).astype(np.int64), np.ceil(u.max(axis=1)).astype(np.int64)
        v0, v1 = np.floor(v.min(axis=1)).astype(np.int64), np.ceil(v.max(axis=1)).astype(np.int64)
        ok &= (u0 >= 0) & (v0 >= 0) & (u1 < k.width) & (v1 < k.height)  # wholly inside the frustum
        far = z.max(axis=1)
        for i in np.flatnonzero(ok):
            win = depth[v0[i]: v1[i] + 1, u0[i]: u1[i] + 1]
            got = win[win > 0]
            out[i] = got.size >= NEAR_SHARE * win.size and float(got.min()) > far[i]
        return out

    def _changed(self) -> None:
        """Forget what is derived from the state (free mask, border tree, distance transform): it changed."""
        self._free = None
        self._border = None
        self._distance = None

    def _box_voxels(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``(M,) int64`` flat indices (C order) of the voxels of the box from the one holding the
        point ``lo`` to the one holding ``hi`` ``(3,)``, clipped to the map (empty: none)."""
        a, _ = self.index(np.asarray(lo, dtype=np.float64)[None])
        b, _ = self.index(np.asarray(hi, dtype=np.float64)[None])
        a, b = np.clip(a[0], 0, self.shape), np.clip(b[0] + 1, 0, self.shape)
        if np.any(b <= a):
            return np.zeros(0, dtype=np.int64)
        return np.ravel_multi_index(np.ix_(*(np.arange(i, j) for i, j in zip(a, b))), self.shape).ravel()

    def _body(self, position: np.ndarray) -> np.ndarray:
        """``(X*Y*Z,) bool``: voxels within ``body_radius`` plus ``body_pad`` voxels of a camera position (and the one holding it)."""
        out = np.zeros(self.size, dtype=bool)
        idx, inside = self.index(np.asarray(position, dtype=np.float64)[None])
        if inside[0]:
            out[np.ravel_multi_index(tuple(idx[0]), self.shape)] = True
        reach = self.body_radius + self.body_pad * self.voxel
        position = np.asarray(position, dtype=np.float64)
        near = self._box_voxels(position - reach - self.voxel, position + reach + self.voxel)  # the box about it
        d = np.linalg.norm(self.centres()[near] - np.asarray(position, dtype=np.float32), axis=1)
        out[near[d <= reach]] = True
        return out

    FRAMES_RULE = "strict, 2x2 min-pooled depth, near field, body pad 1, lattice, frame regions"
    """How :meth:`add_frame` carves (part of the key of a cached map, :mod:`nbvplan.fusion_cache`)."""

    @classmethod
    def on_lattice(cls, lo_index: np.ndarray, hi_index: np.ndarray, voxel: float, body_radius: float | None = None) -> "OccupancyMap":
        """An empty map for recorded frames (:meth:`add_frame`) whose voxel ``(i, j, k)`` is voxel
        ``lo_index + (i, j, k)`` ``(3,) int`` of the lattice of edge ``voxel`` anchored at the origin,
        up to ``hi_index`` (exclusive). Voxel centres and the voxel of each point depend on the
        lattice only, and each frame updates only the voxels of its own region
        (:func:`frame_region`), so the state after some frames is the same in a map of any box
        that holds their regions: a bigger box holds a smaller one's state as it is (:meth:`embed`)."""
        lo_index, hi_index = np.asarray(lo_index, dtype=np.int64), np.asarray(hi_index, dtype=np.int64)
        occ = cls(lo_index * voxel, hi_index * voxel, voxel, body_radius, strict=True, body_pad=1.0)
        occ.lattice = lo_index
        occ.shape = tuple(int(n) for n in np.maximum(hi_index - lo_index, 1))
        occ.logodds = np.zeros(occ.shape, dtype=np.float32)
        occ.updated = np.zeros(occ.shape, dtype=bool)
        return occ

    def add_frame(self, frame, region: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Integrate one recorded :class:`~nbvplan.capture.frame.Frame` (level frame) within its
        ``region`` (:func:`frame_region`, lattice indices, inside the map's box; None: the whole
        map) by the strict rule."""
        if region is None:
            lo, hi = np.zeros(3, dtype=np.int64), np.asarray(self.shape)
        else:
            lo, hi = np.asarray(region[0]) - self.lattice, np.asarray(region[1]) - self.lattice
        if np.any(lo < 0) or np.any(hi > np.asarray(self.shape)):
            raise PlanningError(f"a frame's region {region} is not inside the map's box")
        depth, k = pooled_depth(np.where(frame.depth > 0, frame.depth, 0.0), frame.intrinsics)
        self.integrate(depth, frame.pose, k, frame.world_points[0], (lo, hi))

    def embed(self, other: "OccupancyMap") -> None:
        """Take the state of ``other``, a map on the same lattice (same voxel) whose box lies inside
        this one's; :class:`ValueError` otherwise."""
        if self.lattice is None or other.lattice is None or other.voxel != self.voxel:
            raise ValueError("only maps on the same lattice can be embedded")
        at = other.lattice - self.lattice
        end = at + np.asarray(other.shape)
        if np.any(at < 0) or np.any(end > np.asarray(self.shape)):
            raise ValueError("the embedded map's box is not inside this one's")
        box = tuple(slice(int(a), int(b)) for a, b in zip(at, end))
        self.logodds[box] = other.logodds
        self.updated[box] = other.updated
        self.images = other.images
        self._changed()

    def copy(self) -> "OccupancyMap":
        """A map with the same state, whose updates leave this one as it is."""
        out = OccupancyMap.__new__(OccupancyMap)
        out.__dict__.update(self.__dict__)
        out.logodds, out.updated = self.logodds.copy(), self.updated.copy()
        return out

    def declare_free(self, mask: np.ndarray) -> int:
        """Take the voxels of ``mask`` ``(X, Y, Z) bool`` as free, except where a surface was
        measured (space the user or the vehicle's own path vouches for); returns how many were not
        free before."""
        mask = np.asarray(mask, dtype=bool) & ~(self.updated & (self.logodds > 0))
        new = int((mask & ~self.free_mask()).sum())
        self.logodds[mask] = np.minimum(self.logodds[mask], MISS)
        self.updated |= mask
        self._changed()
        return new

    def capsule_mask(self, start: np.ndarray, end: np.ndarray, radius: float) -> np.ndarray:
        """``(X, Y, Z) bool``: voxels whose centre lies within ``radius`` of the segment ``start -> end`` ``(3,)``."""
        start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
        out = np.zeros(self.shape, dtype=bool)
        near = self._box_voxels(np.minimum(start, end) - radius - self.voxel, np.maximum(start, end) + radius + self.voxel)
        c = self.centres()[near].astype(np.float64)
        seg = end - start
        t = np.clip(((c - start) @ seg) / max(float(seg @ seg), 1e-18), 0.0, 1.0)
        d = np.linalg.norm(c - (start + t[:, None] * seg), axis=1)
        out.reshape(-1)[near[d <= radius]] = True
        return out

    def frontier(self) -> np.ndarray:
        """``(N, 3) float64`` centres of the free voxels with an unknown voxel among their 26 neighbours, metres."""
        unknown = ~self.updated
        at = np.argwhere(self.free_mask() & _dilate_box(unknown))
        return self.centres()[np.ravel_multi_index(tuple(at.T), self.shape)].astype(np.float64) if len(at) else np.zeros((0, 3))

    def counts(self) -> dict:
        """How many voxels are ``free``, ``occupied`` and ``unknown``."""
        s = self.states()
        return {"free": int((s == FREE).sum()), "occupied": int((s == OCCUPIED).sum()), "unknown": int((s == UNKNOWN).sum())}

    # ---------------------------------------------------------------------------------- safety
    def free_mask(self) -> np.ndarray:
        """``(X, Y, Z) bool``: the free voxels (made once per update)."""
        if self._free is None:
            self._free = self.updated & (self.logodds < 0)
        return self._free

    def free_distance(self) -> np.ndarray:
        """``(X, Y, Z) float64``: distance from each voxel's centre to the nearest centre of a voxel
        not known free (the layer just outside the box counts as one), metres; 0 where the voxel is
        not free. A Euclidean distance transform, made once per update."""
        if self._distance is None:
            from .grid_kernels import distance_transform  # deferred: Numba's import is slow

            padded = np.pad(self.free_mask(), 1, constant_values=False)
            self._distance = distance_transform(padded, self.voxel)[1:-1, 1:-1, 1:-1]
        return self._distance

    def centres_clear(self, index: np.ndarray, margin: float) -> np.ndarray:
        """``(N,) bool``: ``clearance(c) >= margin`` for the centre ``c`` of each voxel ``index``
        ``(N, 3)`` (inside the box), the same answer as :meth:`clearance` gives, faster.

        The nearest voxel not known free has its centre at :meth:`free_distance` ``d`` from ``c``;
        the distance to its cube lies between ``d`` less half a voxel diagonal and ``d`` less half
        a voxel, so only voxels with the margin between those two bounds need :meth:`clearance`."""
        index = np.asarray(index, dtype=np.int64).reshape(-1, 3)
        at = tuple(index.T)
        d, free = self.free_distance()[at], self.free_mask()[at]
        half, slack = 0.5 * self.voxel, 1e-9 * max(1.0, abs(margin))
        out = free & (d - math.sqrt(3.0) * half >= margin + slack)
        unsure = ~out & free & (d - half >= margin - slack)
        if unsure.any():
            out[unsure] = self.clearance(self.origin + (index[unsure] + 0.5) * self.voxel) >= margin
        return out

    def _border_tree(self):
        """A KD-tree of the centres of the voxels not known free that touch a free one (26-neighbours),
        the box's outer layer included: the nearest space not known free to any free point is in one."""
        if self._border is None:
            from pykdtree.kdtree import KDTree  # a k-d tree that imports in milliseconds (SciPy's takes 0.5 s)

            free = np.pad(self.free_mask(), 1, constant_values=False)
            border = _dilate_box(free) & ~free
            centres = self.origin + (np.argwhere(border) - 1 + 0.5) * self.voxel  # padded layer: outside the box
            self._border = (KDTree(centres) if len(centres) else None, centres)
        return self._border

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """``(N,) float64`` lower bound on the distance from each point ``(N, 3)`` to the nearest
        voxel (a cube) not known free, metres; -1 for a point not in a free voxel.

        Exact point-to-cube distances to the 16 nearest border voxels (by centre); any other cube is
        no nearer than the 16th centre less half a voxel diagonal, so the bound is the smaller of
        the two (exact wherever the nearest cube is among the 16)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        idx, inside = self.index(points)
        out = np.full(len(points), -1.0)
        ok = np.zeros(len(points), dtype=bool)
        ok[inside] = self.free_mask()[tuple(idx[inside].T)]
        if not ok.any():
            return out
        tree, centres = self._border_tree()
        if len(centres) == 0:
            out[ok] = np.inf
            return out
        p = points[ok]
        half = 0.5 * self.voxel
        k = min(16, len(centres))
        dist, near = tree.query(p, k=k)
        dist, near = dist.reshape(len(p), k), near.reshape(len(p), k)
        gap = np.maximum(np.abs(centres[near] - p[:, None]) - half, 0.0)  # (N, k, 3)
        best = np.sqrt((gap * gap).sum(axis=2)).min(axis=1)
        if k < len(centres):
            best = np.minimum(best, dist[:, -1] - math.sqrt(3.0) * half)
        out[ok] = best
        return out

    def piece_clearance(self, start: np.ndarray, end: np.ndarray) -> float:
        """Least :meth:`clearance` along the straight piece ``start -> end``, sampled every half voxel
        as :meth:`segment_clear` samples it, metres."""
        start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
        n = max(2, int(np.ceil(float(np.linalg.norm(end - start)) / (0.5 * self.voxel))) + 1)
        return float(self.clearance(start + _samples(n)[:, None] * (end - start)).min())

    def segment_clear(self, start: np.ndarray, ends: np.ndarray, margin: float, from_vehicle: bool = False,
                      flown: float = 0.0, here: float | None = None) -> np.ndarray:
        """``(C,) bool``: the straight leg ``start -> ends[i]`` stays in known-free space with at
        least ``margin`` metres to anything not known free (:meth:`clearance`), sampled every
        half voxel (and, between samples, by the margin's slack).

        ``from_vehicle``: ``start`` is where the vehicle is. If it stands closer than ``margin`` to
        the unknown (a camera at the apex of the narrow cone its depth carved free), the first
        :data:`ESCAPE_MARGINS` margins of the leg need only stay inside known-free voxels, at least
        :data:`ESCAPE_MIN_VOXELS` voxels (or the clearance it has where it stands, if less) from
        anything not known free; beyond, the full margin. For a later piece of a route, ``flown`` is
        the length flown before ``start`` and ``here`` the clearance where the vehicle stands."""
        start = np.asarray(start, dtype=np.float64)
        ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
        if len(ends) == 0:
            return np.zeros(0, dtype=bool)
        length = np.linalg.norm(ends - start, axis=1)
        n = np.maximum(2, np.ceil(length / (0.5 * self.voxel)).astype(int) + 1)
        parts = [_samples(k) for k in n]
        owner = np.repeat(np.arange(len(ends)), [len(p) for p in parts])
        t = np.concatenate(parts)
        pts = start + t[:, None] * (ends[owner] - start)
        q = 0.25 * self.voxel  # between samples, the clearance drops by a quarter voxel at most
        need = np.full(len(pts), margin + q)
        clear = self.clearance(pts)
        if from_vehicle:
            here = float(self.clearance(start[None])[0]) if here is None else here
            if 0.0 <= here < margin + q:
                # Leaving a spot nearer the unknown than the margin: within ESCAPE_MARGINS margins the leg must
                # stay inside known-free voxels (the cone the vehicle's own depth carved); beyond, the margin.
                near = flown + t * length[owner] <= ESCAPE_MARGINS * margin
                need[near] = np.minimum(min(here, margin), ESCAPE_MIN_VOXELS * self.voxel)
        good = clear >= need
        return np.bincount(owner, weights=~good, minlength=len(ends)) == 0

    def routes(self, start: np.ndarray, margin: float, max_length: float = np.inf) -> "Routes":
        """Shortest paths through known-free space from ``start`` (:class:`Routes`)."""
        return Routes(self, np.asarray(start, dtype=np.float64), margin, max_length)


class Routes:
    """Paths from one start through known-free space, keeping ``margin`` to anything not known free.

    One Dijkstra (scikit-image's ``MCP_Geometric``, 26-connected, geometric step lengths) runs over
    the voxels whose centre is at least ``margin`` (and half a voxel) from every voxel not free (a
    distance transform, less half a voxel diagonal), steps through voxels with less than another
    voxel diagonal to spare costing :data:`TIGHT_COST` times their length; it gives every goal's
    path cost at once (:meth:`lengths`, an upper bound on the flown length). A
    goal's path (:meth:`path`) is traced back, pulled straight wherever a straight piece keeps the
    margin, and checked piece by piece (:meth:`OccupancyMap.segment_clear`). Paths are traced only
    to goals given to :meth:`lengths` first (the search stops once those are settled), or alone.
    """

    def __init__(self, occ: OccupancyMap, start: np.ndarray, margin: float, max_length: float) -> None:
        from skimage.graph import MCP_Geometric

        self.occ, self.start, self.margin, self.max_length = occ, start, float(margin), float(max_length)
        self.cell = occ.voxel
        free = occ.free_mask()
        d = occ.free_distance()
        # Safe cells keep margin + a quarter voxel + half a diagonal at their centre, so every straight step
        # between neighbours passes segment_clear; tight cells keep only the margin (and half a voxel) at their
        # centre and cost TIGHT_COST per step, so that routes use them only where nothing wider leads on
        # (a step through them may fail the piece-by-piece check of the route afterwards).
        clear = d - 0.5 * math.sqrt(3.0) * self.cell
        ok = free & (clear >= max(margin, 0.5 * self.cell))
        safe = free & (clear >= margin + (0.25 + 0.5 * math.sqrt(3.0)) * self.cell)
        self.cshape = ok.shape
        self.s_cell = self._cell(start[None])[0]
        self.found = self.s_cell is not None
        if not self.found:
            return
        here = float(occ.clearance(start[None])[0])
        self.here = here
        if 0.0 <= here < margin + 0.25 * self.cell:
            # As for a straight leg (segment_clear's from_vehicle): within ESCAPE_MARGINS margins a route
            # need only keep inside known-free voxels.
            r = int(math.ceil(ESCAPE_MARGINS * margin / self.cell)) + 1
            box = tuple(slice(max(c - r, 0), min(c + r + 1, n)) for c, n in zip(self.s_cell, ok.shape))
            idx = np.stack(np.meshgrid(*(np.arange(b.start, b.stop) for b in box), indexing="ij"), axis=-1)
            near = np.linalg.norm((idx + 0.5) * self.cell + occ.origin - start, axis=-1) <= ESCAPE_MARGINS * margin
            ok[box] |= near & free[box] & (clear[box] >= ESCAPE_MIN_VOXELS * self.cell)
        ok[self.s_cell] = safe[self.s_cell] = True  # the vehicle is where it is
        # The search runs in the box of the passable cells: everything outside it is impassable anyway.
        lo, last = bounds(np.argwhere(ok))
        self.lo, self.hi = lo, last + 1
        crop = tuple(slice(a, b) for a, b in zip(self.lo, self.hi))
        self.mcp = MCP_Geometric(np.where(safe[crop], 1.0, np.where(ok[crop], TIGHT_COST, np.inf)), fully_connected=True)
        kwargs = {"max_cost": max_length / self.cell + 2.0} if np.isfinite(max_length) else {}
        self.costs = None
        self._kwargs = kwargs

    def _local(self, cell: tuple | None) -> tuple | None:
        """A cell's index in the searched box (None: outside it, so not reachable)."""
        if cell is None or any(c < a or c >= b for c, a, b in zip(cell, self.lo, self.hi)):
            return None
        return tuple(int(c - a) for c, a in zip(cell, self.lo))

    def _cost(self, cell: tuple | None) -> float:
        """The settled path cost to a cell, in voxel edges (inf: not reached)."""
        local = self._local(cell)
        return np.inf if local is None else float(self.costs[local])

    def _search(self, cells: list) -> None:
        """Run the Dijkstra until every reachable one of ``cells`` is settled (once)."""
        if self.costs is None:
            start = self._local(self.s_cell)
            ends = [c for c in map(self._local, cells) if c is not None] or [start]
            self.costs, _ = self.mcp.find_costs([start], ends, find_all_ends=True, **self._kwargs)

    def _cell(self, points: np.ndarray) -> list:
        """The voxel holding each point ``(N, 3)``, as an index tuple (None: outside)."""
        idx = np.floor((points - self.occ.origin) / self.cell).astype(np.int64)
        shape = np.asarray(self.cshape)
        return [tuple(int(v) for v in i) if np.all((i >= 0) & (i < shape)) else None for i in idx]

    def lengths(self, goals: np.ndarray) -> np.ndarray:
        """``(C,) float64`` length, metres, of the grid path to each goal ``(C, 3)``: its cells'
        centre-to-centre steps plus the pieces from the start and to the goal (inf: none)."""
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(goals), np.inf)
        if not self.found:
            return out
        cells = self._cell(goals)
        self._search(cells)
        for i, (g, c) in enumerate(zip(goals, cells)):
            cost = self._cost(c)
            if not np.isfinite(cost):
                continue
            centre = self.occ.origin + (np.asarray(c) + 0.5) * self.cell
            out[i] = cost * self.cell + float(np.linalg.norm(g - centre)) + np.sqrt(3.0) * self.cell
        out[out > self.max_length + 1e-9] = np.inf
        return out

    def path(self, goal: np.ndarray) -> np.ndarray | None:
        """``(P, 3) float64`` waypoints from the start to ``goal`` (both included), pulled straight
        and checked to keep the margin; None when there is none."""
        goal = np.asarray(goal, dtype=np.float64)
        c = self._cell(goal[None])[0] if self.found else None
        if c is not None:
            self._search([c])
        if not np.isfinite(self._cost(c)):
            return None
        cells = np.asarray(self.mcp.traceback(self._local(c)), dtype=np.float64) + self.lo
        way = np.concatenate([self.start[None], self.occ.origin + (cells[1:-1] + 0.5) * self.cell, goal[None]])
        way = self._pull(way)
        flown = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))])
        if not all(self.occ.segment_clear(a, b[None], self.margin, True, flown[n], self.here)[0] for n, (a, b) in enumerate(zip(way[:-1], way[1:]))):
            return None  # a piece between cell centres does not keep the margin at the map's resolution
        if float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum()) > self.max_length + 1e-9:
            return None
        return way

    def _pull(self, way: np.ndarray) -> np.ndarray:
        """Drop waypoints where the straight piece between their neighbours keeps the margin."""
        out = [way[0]]
        i, flown = 0, 0.0
        while i < len(way) - 1:
            j = i + 1  # the farthest waypoint the straight piece from way[i] reaches with the margin, else the next
            far = np.arange(i + 2, len(way))
            if len(far):  # every candidate piece checked at once (each one's answer is its own)
                ok = np.flatnonzero(self.occ.segment_clear(way[i], way[far], self.margin, True, flown, self.here))
                if len(ok):
                    j = int(far[ok[-1]])
            flown += float(np.linalg.norm(way[j] - way[i]))
            out.append(way[j])
            i = j
        return np.stack(out)
