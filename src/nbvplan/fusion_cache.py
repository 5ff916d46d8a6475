"""The fused state of a survey's frames, kept beside them so that ``next`` fuses only new frames.

A ``next`` call fuses every frame into the reconstruction and the planning cloud
(:class:`~nbvplan.reconstruction.Reconstruction`) and carves it into the occupancy map
(:class:`~nbvplan.occupancy.OccupancyMap`), one frame after another. Both are sequential: the state
after frames 1..n, with frame n+1 fused in, is the state after frames 1..n+1, to the bit. So the
cache keeps the state after the last call's frames in ``<frames folder>/.nbvplan-cache/fused/state.npz``
with the SHA-256 of each frame fused into it (depth, pose, intrinsics and normals in the level
frame, the colour file's bytes), each frame's box (:func:`~nbvplan.occupancy.frame_extent`) and the settings it
depends on (nbvplan's version, both grids, the map's voxel and rules). A call whose frames begin
with those frames, with the same settings, starts from that state and fuses only the others.

The map's box may have grown since: each frame updates only the voxels of its own region
(:func:`~nbvplan.occupancy.frame_region`) of a lattice fixed to the level frame
(:meth:`~nbvplan.occupancy.OccupancyMap.on_lattice`), so the kept map is the same inside any box
that holds it, and is embedded as it is. Anything else (a changed setting, a changed or removed
frame, a box that no longer holds the kept one) starts from scratch. The answer is the same
either way.

The state is written only once the command succeeded (:meth:`FusionCache.save`), atomically, over
the one before (about 90 bytes per reconstruction voxel and 5 per map voxel: some 25 MB for 20
frames of a room at 640 x 480).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .capture.frame import Frame, TurnedNormals
from .capture.normal_cache import CACHE_DIR
from .io import write_atomic
from .occupancy import OccupancyMap, frame_extent, frame_region
from .reconstruction import Reconstruction, VoxelGrid, observe_grids

_RECON = ("keys", "count", "normal_sum", "depth_sum", "visibility", "color_sum", "color_count")


def frame_digest(frame: Frame) -> str:
    """Hex SHA-256 of everything fusing ``frame`` reads: depth, pose, intrinsics, normals, colour
    (the bytes of its file where the frame has not decoded it: a kept frame never needs to)."""
    h = hashlib.sha256()
    k = frame.intrinsics
    h.update(f"{k.fx!r},{k.fy!r},{k.cx!r},{k.cy!r},{k.width},{k.height}|".encode())
    colour = frame.color_source
    if colour is not None and not isinstance(colour, np.ndarray):
        try:  # a colour not decoded yet: its file's bytes say as much (and cost no decoding)
            h.update(b"colour file|" + Path(colour).read_bytes())
        except OSError:
            h.update(b"colour file unreadable|")
        colour = ()
    else:
        colour = (colour,)
    for a in (frame.depth, frame.pose, *_normals(frame), *colour):
        if a is None:
            h.update(b"none|")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}|".encode())
        h.update(a.reshape(-1).view(np.uint8).data)  # no copy
    return h.hexdigest()


def _normals(frame: Frame) -> tuple[np.ndarray, ...]:
    """What a frame's normals are made of: normals still to be turned are their base and rotation
    (hashing those turns nothing), whether or not they were turned since."""
    src = frame.normals_source
    return (src.base, src.rotation) if isinstance(src, TurnedNormals) else (src,)


@dataclass(frozen=True)
class MapBox:
    """The occupancy map a survey builds: its box on the lattice, voxel and the camera's body."""

    lo_index: tuple[int, int, int]
    hi_index: tuple[int, int, int]
    """Lattice index range of the box (:meth:`~nbvplan.occupancy.OccupancyMap.on_lattice`), ``hi`` exclusive."""
    voxel: float
    body_radius: float | None

    def empty(self) -> OccupancyMap:
        return OccupancyMap.on_lattice(np.asarray(self.lo_index), np.asarray(self.hi_index), self.voxel, self.body_radius)

    def region(self, extent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The lattice region a frame with box ``extent`` ``(2, 3)`` updates (:func:`~nbvplan.occupancy.frame_region`)."""
        return frame_region(extent, self.voxel, self.body_radius)


@dataclass
class Fused:
    """The state after some frames: the reconstruction, the planning cloud and the map (or None)."""

    frames: int
    """How many frames (the first ones) it holds."""
    recon: Reconstruction
    score_recon: Reconstruction
    """The same object as ``recon`` where the two grids are one."""
    occupancy: OccupancyMap | None


def fuse_frames(frames: list[Frame], extents: np.ndarray | None, start: Fused, box: MapBox | None) -> Fused:
    """``start`` with ``frames[start.frames:]`` fused in, in order (in place); ``extents``
    ``(F, 2, 3)``: the frames' boxes, which place them in the map (None where there is no map)."""
    grids = [start.recon.grid, start.score_recon.grid]
    for i in range(start.frames, len(frames)):
        fine, coarse = observe_grids(frames[i], grids)
        start.recon.fuse(fine)
        if start.score_recon is not start.recon:
            start.score_recon.fuse(coarse)
        if start.occupancy is not None and box is not None:
            start.occupancy.add_frame(frames[i], box.region(extents[i]))
    start.frames = len(frames)
    return start


def _recons(state: Fused) -> list[tuple[str, Reconstruction]]:
    """The state's clouds under the prefixes their arrays are kept with (the planning cloud only where it is its own)."""
    return [("recon_", state.recon)] + ([] if state.score_recon is state.recon else [("score_", state.score_recon)])


def empty_state(grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused:
    """The state before any frame."""
    recon = Reconstruction(grid)
    score = recon if score_grid is grid else Reconstruction(score_grid)
    return Fused(0, recon, score, None if box is None else box.empty())


class FusionCache:
    """The fused state of one folder's frames (module docstring); ``folder`` None: no cache."""

    def __init__(self, folder: Path | None) -> None:
        self.path = None if folder is None else Path(folder) / CACHE_DIR / "fused" / "state.npz"
        self.reused = 0
        """Frames the last :meth:`fuse` took from the cache."""
        self._held: dict | None = None
        self._digests: list[str] = []
        self._pending: dict | None = None

    @staticmethod
    def settings_key(grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> str:
        """What a fused state depends on besides its frames (the map's box aside: a state fits any box holding its own)."""
        desc = {
            "version": __version__,
            "grids": [[[float(x).hex() for x in g.origin], float(g.size).hex()] for g in (grid, score_grid)],
            "one_grid": score_grid is grid,
            "map": None if box is None else {
                "voxel": float(box.voxel).hex(), "body": None if box.body_radius is None else float(box.body_radius).hex(),
                "rule": OccupancyMap.FRAMES_RULE,
            },
        }
        return json.dumps(desc, sort_keys=True)

    def extents(self, frames: list[Frame]) -> np.ndarray:
        """``(F, 2, 3) float64`` box of each frame's points and camera
        (:func:`~nbvplan.occupancy.frame_extent`), from the cache for the frames it holds."""
        self._read(frames)
        held = 0 if self._held is None else self._held["frames"]
        known = [] if self._held is None else list(self._held["extents"][:held])
        return np.asarray(known + [frame_extent(f) for f in frames[held:]], dtype=np.float64).reshape(len(frames), 2, 3)

    def _read(self, frames: list[Frame]) -> None:
        """Load the kept state's header, if its frames begin the current ones."""
        if self.path is None or self._digests:
            return
        self._digests = [frame_digest(f) for f in frames]
        try:
            z = np.load(self.path, allow_pickle=False)
            held = [str(d) for d in z["frames"]]
            if held and held == self._digests[: len(held)]:
                self._held = {"npz": z, "frames": len(held), "extents": z["extents"], "settings": str(z["settings"])}
            else:
                z.close()
        except (OSError, ValueError, KeyError):
            self._held = None

    def fuse(self, frames: list[Frame], extents: np.ndarray | None, grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused:
        """The state after all ``frames`` (boxes ``extents``, None without a map): the kept state of their first frames,
        if it has the same settings and its map fits ``box``, with the others fused in; kept for :meth:`save`."""
        self._read(frames)
        key = self.settings_key(grid, score_grid, box)
        state = self._restore(key, grid, score_grid, box) or empty_state(grid, score_grid, box)
        self.reused = state.frames
        fuse_frames(frames, extents, state, box)
        if self.path is not None and self.reused < len(frames):
            self._pending = {"settings": key, "digests": self._digests, "extents": self.extents(frames) if extents is None else extents, "state": state}
        return state

    def _restore(self, key: str, grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused | None:
        held = self._held
        if held is None or held["settings"] != key:
            return None
        z = held["npz"]
        try:
            state = empty_state(grid, score_grid, box)
            for prefix, recon in _recons(state):
                for name in _RECON:
                    setattr(recon, name, z[prefix + name])
                recon.views = held["frames"]
            if box is not None:
                kept = OccupancyMap.on_lattice(z["map_lo"], z["map_hi"], box.voxel, box.body_radius)
                kept.logodds, kept.updated, kept.images = z["map_logodds"], z["map_updated"], held["frames"]
                state.occupancy.embed(kept)  # ValueError where the box no longer holds it
            state.frames = held["frames"]
            return state
        except (OSError, ValueError, KeyError):
            return None

    def save(self) -> None:
        """Write the state of the last :meth:`fuse` (replacing the kept one). Called once the
        command succeeded; a folder that cannot be written is left without a cache."""
        if self.path is None or self._pending is None:
            return
        pending, state = self._pending, self._pending["state"]
        arrays = {"settings": np.asarray(pending["settings"]), "frames": np.asarray(pending["digests"]), "extents": pending["extents"]}
        for prefix, recon in _recons(state):
            arrays.update({prefix + name: getattr(recon, name) for name in _RECON})
        occ = state.occupancy
        if occ is not None:
            arrays.update(map_lo=occ.lattice, map_hi=occ.lattice + np.asarray(occ.shape), map_logodds=occ.logodds, map_updated=occ.updated)
        if self._held is not None:
            self._held["npz"].close()
        try:
            write_atomic(self.path, lambda tmp: _save(tmp, arrays))
        except OSError:
            pass
        self._pending = None


def _save(path: str | Path, arrays: dict) -> None:
    with open(path, "wb") as f:
        np.savez(f, **arrays)
