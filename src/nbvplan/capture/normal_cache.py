"""The per-frame cache of estimated normals that ``nbvplan next`` keeps beside recorded frames.

Estimating a 640 x 480 frame's normals from its depth (:func:`.noise.normals_from_depth`) costs
about 0.1 s on the 2-core machine, paid again for every frame by every ``next`` call of a survey
loop. The cache keeps each frame's normals in ``<frames folder>/.nbvplan-cache/normals/``, one
``.npy`` per frame named by the SHA-256 of everything they are computed from: the depth image as
read (float32 metres, after the depth scale), the pose, the intrinsics, the edge threshold and
nbvplan's version (another version's entries are never read). A
frame whose file, pose or intrinsics changed is therefore computed again, and the answer is the
same, bit for bit, as without the cache. New entries are written only once the command succeeded,
and entries no current frame uses are then deleted, so the cache holds one file per frame (4
bytes x 3 per pixel: 3.7 MB at 640 x 480).

A folder that cannot be written is read without a cache; ``next --no-cache`` neither reads nor
writes one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from .. import __version__
from ..camera import Intrinsics
from ..io import write_atomic
from .noise import normals_from_depth

CACHE_DIR = ".nbvplan-cache"
"""Name of the cache folder beside the frames."""


class NormalCache:
    """Normals of the frames of one folder, computed once (module docstring).

    ``folder``: the frames' folder; None: no cache (every call computes).
    """

    def __init__(self, folder: Path | None) -> None:
        self.folder = None if folder is None else Path(folder)
        """The frames' folder the cache is kept in (None: no cache)."""
        self.dir = None if folder is None else Path(folder) / CACHE_DIR / "normals"
        self.used: set[str] = set()
        self.pending: dict[str, np.ndarray] = {}
        self.hits = 0

    @staticmethod
    def key(depth: np.ndarray, pose: np.ndarray, k: Intrinsics, jump: float) -> str:
        """Hex SHA-256 of what a frame's normals are computed from."""
        h = hashlib.sha256()
        d = np.ascontiguousarray(depth)
        h.update(f"nbvplan {__version__}|{d.dtype.str}{d.shape}|{k.fx!r},{k.fy!r},{k.cx!r},{k.cy!r},{k.width},{k.height}|{jump!r}|".encode())
        h.update(d.reshape(-1).view(np.uint8).data)  # no copy
        h.update(np.ascontiguousarray(pose, dtype=np.float64).tobytes())
        return h.hexdigest()

    def normals(self, depth: np.ndarray, pose: np.ndarray, k: Intrinsics, jump: float = 0.05) -> np.ndarray:
        """``(H, W, 3) float32`` world-frame normals of a frame (:func:`.noise.normals_from_depth`),
        read from the cache when it holds them, else computed (and kept for :meth:`save`)."""
        if self.dir is None:
            return normals_from_depth(depth, pose, k, jump)
        key = self.key(depth, pose, k, jump)
        self.used.add(key)
        try:
            cached = np.load(self.dir / f"{key}.npy", allow_pickle=False)
            if cached.shape == (k.height, k.width, 3) and cached.dtype == np.float32:
                self.hits += 1
                return cached
        except (OSError, ValueError):
            pass
        out = normals_from_depth(depth, pose, k, jump)
        self.pending[key] = out
        return out

    def save(self) -> None:
        """Write the normals computed in this read and delete the entries no frame of it used
        (frames removed or changed). Called once the command succeeded: a refused input leaves
        the cache as it was. A folder that cannot be written is left without a cache."""
        if self.dir is None:
            return
        try:
            for key, normals in self.pending.items():
                write_atomic(self.dir / f"{key}.npy", lambda tmp, a=normals: _save(tmp, a))
            for p in self.dir.glob("*.npy"):
                if p.stem not in self.used:
                    p.unlink(missing_ok=True)
        except OSError:
            pass
        self.pending = {}


def _save(path: str | Path, array: np.ndarray) -> None:
    with open(path, "wb") as f:
        np.save(f, array, allow_pickle=False)
