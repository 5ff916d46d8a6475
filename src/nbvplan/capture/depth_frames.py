"""Frames from depth image files whose poses are known: what every depth-file format ends with."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .depth_files import read_depth
from .frame import Frame
from .intrinsics import parse_intrinsics
from .normal_cache import NormalCache


def depth_frames(
    depth_paths: list[Path], poses: np.ndarray, colors: list[Path | None], intrinsics: str, depth_scale: float,
    base: Path, wheres: list[str], cache: NormalCache | None = None,
) -> list[Frame]:
    """One :class:`Frame` per depth image, normals estimated from its depth.

    Parameters
    ----------
    depth_paths : the depth images, in frame order.
    poses : (F, 4, 4) float64 camera-to-world matrices (OpenCV axes), one per image.
    colors : the colour image of each frame, or None.
    intrinsics : ``--intrinsics`` as given (:func:`.intrinsics.parse_intrinsics`), read with the size
        of the first depth image; every other image must have that size.
    depth_scale : integer depth units per metre.
    base : the folder a relative intrinsics file is looked for in.
    wheres : what each frame is called in messages.
    cache : where the normals are looked up and kept (:mod:`.normal_cache`); None: computed.
    """
    normals = cache or NormalCache(None)
    frames, k = [], None
    for dp, pose, cp, where in zip(depth_paths, poses, colors, wheres):
        depth = read_depth(dp, depth_scale, where)
        if k is None:
            k = parse_intrinsics(intrinsics, (depth.shape[1], depth.shape[0]), base)
        if depth.shape != (k.height, k.width):
            raise InputError(f"'{dp}' is {depth.shape[1]}x{depth.shape[0]} but the first depth image and the intrinsics are {k.width}x{k.height}; give depth at one image size")
        frames.append(Frame(depth, normals.normals(depth, pose, k), pose, k, cp))  # the colour decoded where it is read
    return frames
