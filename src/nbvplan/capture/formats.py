"""The recorded frame formats nbvplan reads, and ``read_frames``, which picks one by what a path holds.

A new format is one module with ``find(path) -> Path | None`` and ``read(found, options) ->
FrameSet``, and one line in :data:`FORMATS`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from .cloud import find_cloud, read_cloud
from .folder import find_plain, find_redwood, read_plain, read_redwood
from .frame import FrameSet, ReadOptions
from .transforms import find_transforms, read_transforms
from .tum import find_tum, read_tum

PLAUSIBLE_DEPTH_M = (0.2, 10.0)
"""Median depth, metres, outside which a capture's depth scale is probably wrong (RGB-D sensors' range)."""
COMMON_DEPTH_SCALES = (1000.0, 5000.0, 256.0, 100.0, 10000.0, 1.0)
"""Depth units per metre recorders use, the most common first: millimetres, TUM, KITTI depth, centimetres, 0.1 mm, metres."""


def depth_scale_note(fs: FrameSet) -> str | None:
    """A warning when the capture's median depth is implausible, naming the --depth-scale that would fix it."""
    depths = np.concatenate([f.depth[f.depth > 0][::7] for f in fs.frames])
    if not len(depths):
        return None
    median = float(np.median(depths))
    lo, hi = PLAUSIBLE_DEPTH_M
    if lo <= median <= hi:
        return None
    advice = "check the depth files' units and give --depth-scale (units per metre)"
    if fs.depth_scale is not None:
        fits = [s for s in COMMON_DEPTH_SCALES if lo <= median * fs.depth_scale / s <= hi and s != fs.depth_scale]
        if fits:
            best = fits[0]  # the most common scale that makes the depth plausible
            advice = f"if the depth is not {fs.depth_scale:g} units per metre, give --depth-scale {best:g} (median {median * fs.depth_scale / best:.2f} m)"
    return f"median depth {median:.2f} m lies outside the {lo:g}-{hi:g} m RGB-D sensors measure; {advice}"


FORMATS: dict[str, tuple[str, Callable[[Path], Path | None], Callable[[Path, ReadOptions], FrameSet]]] = {
    "nerfstudio": ("nerfstudio transforms.json", find_transforms, read_transforms),
    "tum": ("TUM RGB-D sequence", find_tum, read_tum),
    "redwood": ("Open3D/Redwood folder", find_redwood, read_redwood),
    "folder": ("folder of depth images with --poses and --intrinsics", find_plain, read_plain),
    "cloud": ("point cloud or mesh of a partial scan with --poses and --intrinsics", find_cloud, read_cloud),
}
"""``name: (description, find, read)`` per format, tried in this order when ``--format`` is not given."""


def _checked(fs: FrameSet, key: str) -> FrameSet:
    fs.format = key
    note = depth_scale_note(fs)
    if note is not None:
        fs.notes.append(note)
    return fs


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
        return _checked(read(found, opts), opts.format)
    for key, (_, find, read) in FORMATS.items():
        found = find(path)
        if found is not None:
            return _checked(read(found, opts), key)
    raise InputError(
        f"'{path}' holds no frames nbvplan reads (a transforms.json, a TUM depth.txt, a .log with depth/, or depth images); "
        "see docs/real-captures.md"
    )
