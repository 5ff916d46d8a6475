"""The fused state of a survey's frames, kept beside them so that ``next`` fuses only new frames.

A ``next`` call fuses every frame into the reconstruction and the planning cloud
(:class:`~nbvplan.reconstruction.Reconstruction`) and carves them into the occupancy map
(:class:`~nbvplan.occupancy.OccupancyMap`), one frame after another. Both are sequential: the state
after frames 1..n plus frame n+1 is the state after frames 1..n+1, to the bit. So the cache keeps
the state after the frames of the last call in ``<frames folder>/.nbvplan-cache/fused/``, one
``.npz`` named by the SHA-256 of the settings it depends on (nbvplan's version, both grids, the
map's box, voxel and rules), holding the digests of the frames fused into it, in order. A call whose
frames begin with those frames (same depth, pose, intrinsics, normals and colour, in the level
frame) starts from that state and fuses only the rest; anything else (a changed setting, a changed
or removed frame, another level frame) starts from scratch. The answer is the same either way.

Entries are written only once the command succeeded (:meth:`FusionCache.save`), atomically, and
the entry a call did not use is then deleted, so the cache holds one state (about 90 bytes per
reconstruction voxel and 5 per map voxel: some 25 MB for a room at 640 x 480).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .capture.frame import Frame
from .capture.normal_cache import CACHE_DIR
from .io import write_atomic
from .occupancy import OccupancyMap
from .reconstruction import Reconstruction, VoxelGrid, observe_grids

_RECON = ("keys", "count", "normal_sum", "depth_sum", "visibility", "color_sum", "color_count")


def frame_digest(frame: Frame) -> str:
    """Hex SHA-256 of everything fusing ``frame`` reads: depth, pose, intrinsics, normals, colour."""
    h = hashlib.sha256()
    k = frame.intrinsics
    h.update(f"{k.fx!r},{k.fy!r},{k.cx!r},{k.cy!r},{k.width},{k.height}|".encode())
    for a in (frame.depth, frame.pose, frame.normals, frame.color):
        if a is None:
            h.update(b"none|")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class MapBox:
    """The occupancy map a survey builds: box, voxel and the space taken as the camera's body."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    voxel: float
    body_radius: float | None


@dataclass
class Fused:
    """The state after some frames: the reconstruction, the planning cloud and the map (or None)."""

    frames: int
    """How many frames (the first ones) it holds."""
    recon: Reconstruction
    score_recon: Reconstruction
    """The same object as ``recon`` where the two grids are one."""
    occupancy: OccupancyMap | None


def fuse_frames(frames: list[Frame], start: Fused) -> Fused:
    """``start`` with ``frames[start.frames:]`` fused in, in order (in place)."""
    grids = [start.recon.grid, start.score_recon.grid]
    for f in frames[start.frames:]:
        fine, coarse = observe_grids(f, grids)
        start.recon.fuse(fine)
        if start.score_recon is not start.recon:
            start.score_recon.fuse(coarse)
        if start.occupancy is not None:
            start.occupancy.add_frame(f)
    start.frames = len(frames)
    return start


def empty_state(grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused:
    """The state before any frame."""
    recon = Reconstruction(grid)
    score = recon if score_grid is grid else Reconstruction(score_grid)
    occ = None if box is None else OccupancyMap.for_frames(np.asarray(box.lo), np.asarray(box.hi), box.voxel, box.body_radius)
    return Fused(0, recon, score, occ)


class FusionCache:
    """The fused state of one folder's frames (module docstring); ``folder`` None: no cache."""

    def __init__(self, folder: Path | None) -> None:
        self.dir = None if folder is None else Path(folder) / CACHE_DIR / "fused"
        self.reused = 0
        """Frames the last :meth:`fuse` took from the cache."""
        self._pending: tuple[str, list[str], Fused] | None = None

    @staticmethod
    def settings_key(grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> str:
        """Hex SHA-256 of the settings a fused state depends on."""
        desc = {
            "version": __version__,
            "grids": [[list(map(float.hex, map(float, g.origin))), float(g.size).hex()] for g in (grid, score_grid)],
            "one_grid": score_grid is grid,
            "map": None if box is None else {
                "lo": [float(x).hex() for x in box.lo], "hi": [float(x).hex() for x in box.hi], "voxel": float(box.voxel).hex(),
                "body": None if box.body_radius is None else float(box.body_radius).hex(), "rule": OccupancyMap.FRAMES_RULE,
            },
        }
        return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()

    def fuse(self, frames: list[Frame], grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused:
        """The state after all ``frames``: the cached state of their first frames, if it is there,
        with the others fused in; kept for :meth:`save`."""
        digests = [frame_digest(f) for f in frames] if self.dir is not None else []
        key = self.settings_key(grid, score_grid, box)
        state = self._load(key, digests, grid, score_grid, box) or empty_state(grid, score_grid, box)
        self.reused = state.frames
        fuse_frames(frames, state)
        if self.dir is not None and self.reused < len(frames):
            self._pending = (key, digests, state)
        return state

    def _load(self, key: str, digests: list[str], grid: VoxelGrid, score_grid: VoxelGrid, box: MapBox | None) -> Fused | None:
        if self.dir is None:
            return None
        try:
            with np.load(self.dir / f"{key}.npz", allow_pickle=False) as z:
                held = [str(d) for d in z["frames"]]
                if not held or held != digests[: len(held)]:
                    return None
                state = empty_state(grid, score_grid, box)
                for prefix, recon in (("recon_", state.recon), ("score_", state.score_recon)):
                    if prefix == "score_" and state.score_recon is state.recon:
                        continue
                    for name in _RECON:
                        setattr(recon, name, z[prefix + name])
                    recon.views = len(held)
                if state.occupancy is not None:
                    state.occupancy.restore(z["map_logodds"], z["map_updated"], len(held))
                state.frames = len(held)
                return state
        except (OSError, ValueError, KeyError):
            return None

    def save(self) -> None:
        """Write the state of the last :meth:`fuse` and delete every other entry. Called once the
        command succeeded; a folder that cannot be written is left without a cache."""
        if self.dir is None or self._pending is None:
            return
        key, digests, state = self._pending
        arrays = {"frames": np.asarray(digests)}
        for prefix, recon in (("recon_", state.recon), ("score_", state.score_recon)):
            if prefix == "score_" and state.score_recon is state.recon:
                continue
            arrays.update({prefix + name: getattr(recon, name) for name in _RECON})
        if state.occupancy is not None:
            arrays["map_logodds"], arrays["map_updated"] = state.occupancy.logodds, state.occupancy.updated
        try:
            write_atomic(self.dir / f"{key}.npz", lambda tmp: _save(tmp, arrays))
            for p in self.dir.glob("*.npz"):
                if p.stem != key:
                    p.unlink(missing_ok=True)
        except OSError:
            pass
        self._pending = None


def _save(path: str | Path, arrays: dict) -> None:
    with open(path, "wb") as f:
        np.savez(f, **arrays)
