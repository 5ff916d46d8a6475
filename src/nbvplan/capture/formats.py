"""The recorded frame formats nbvplan reads, and ``read_frames``, which picks one by what a path holds.

A new format is one module with ``find(path) -> Path | None`` and ``read(found, options) ->
FrameSet``, and one line in :data:`FORMATS`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from .folder import find_plain, find_redwood, read_plain, read_redwood
from .frame import FrameSet, ReadOptions
from .transforms import find_transforms, read_transforms
from .tum import find_tum, read_tum

FORMATS: dict[str, tuple[str, Callable[[Path], Path | None], Callable[[Path, ReadOptions], FrameSet]]] = {
    "nerfstudio": ("nerfstudio transforms.json", find_transforms, read_transforms),
    "tum": ("TUM RGB-D sequence", find_tum, read_tum),
    "redwood": ("Open3D/Redwood folder", find_redwood, read_redwood),
    "folder": ("folder of depth images with --poses and --intrinsics", find_plain, read_plain),
}
"""``name: (description, find, read)`` per format, tried in this order when ``--format`` is not given."""


def read_frames(path: str | Path, options: ReadOptions | None = None) -> FrameSet:
    """Frames of a recorded capture in any of :data:`FORMATS` (``options.format``, else the first that finds it)."""
    path = Path(path)
    opts = options or ReadOptions()
    if opts.depth_scale is not None and (not np.isfinite(opts.depth_scale) or opts.depth_scale <= 0):
        raise InputError(f"--depth-scale {opts.depth_scale} is not positive; give depth units per metre, e.g. 1000")
    if not path.exists():
        raise InputError(f"frames '{path}' do not exist; give a transforms.json or a folder of frames")
    if opts.format is not None:
        if opts.format not in FORMATS:
            raise InputError(f"unknown --format '{opts.format}'; choose one of: {', '.join(FORMATS)}")
        name, find, read = FORMATS[opts.format]
        found = find(path)
        if found is None:
            raise InputError(f"'{path}' is not a {name}; give another --format or leave it out")
        fs = read(found, opts)
        fs.format = opts.format
        return fs
    for key, (_, find, read) in FORMATS.items():
        found = find(path)
        if found is not None:
            fs = read(found, opts)
            fs.format = key
            return fs
    raise InputError(
        f"'{path}' holds no frames nbvplan reads (a transforms.json, a TUM depth.txt, a .log with depth/, or depth images); "
        "see docs/real-captures.md"
    )
