"""The recorded frame formats nbvplan reads, and ``read_frames``, which picks one by what a path holds.

A new format is one module with a reader ``(path, depth_scale) -> FrameSet`` and one line in
:data:`FORMATS`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import FrameSet
from .redwood import read_redwood
from .transforms import TRANSFORMS, read_transforms


def _transforms_file(path: Path) -> Path | None:
    if path.is_file():
        return path
    return path / TRANSFORMS if (path / TRANSFORMS).is_file() else None


def _redwood_folder(path: Path) -> Path | None:
    return path if (path / "trajectory.log").is_file() else None


FORMATS: tuple[tuple[str, Callable[[Path], Path | None], Callable[[Path, float | None], FrameSet]], ...] = (
    ("nerfstudio transforms.json", _transforms_file, read_transforms),
    ("Open3D/Redwood folder", _redwood_folder, read_redwood),
)
"""``(name, find, read)`` per format, tried in order: ``find(path)`` gives what ``read`` takes, or None."""


def read_frames(path: str | Path, depth_scale: float | None = None) -> FrameSet:
    """Frames from a ``transforms.json`` (or a folder holding one) or a Redwood folder.

    ``depth_scale``: integer depth units per metre (default: the file's own, else 1000).
    """
    path = Path(path)
    if depth_scale is not None and (not np.isfinite(depth_scale) or depth_scale <= 0):
        raise InputError(f"--depth-scale {depth_scale} is not positive; give depth units per metre, e.g. 1000")
    for _, find, read in FORMATS:
        found = find(path)
        if found is not None:
            return read(found, depth_scale)
    if not path.exists():
        raise InputError(f"frames '{path}' do not exist; give a transforms.json or a folder of frames")
    raise InputError(f"'{path}' holds neither a transforms.json nor a trajectory.log; give a nerfstudio or Redwood frame folder")
