"""Depth and colour image files: 16-bit PNG, PGM/PPM and TIFF, float EXR, TIFF and NPY depth; PNG/JPEG colour.

Depth files: integer images (16-bit PNG, binary PGM/PPM as Kinect tools and SLAM books write
them, 16-bit TIFF; ``depth_scale`` units per metre, default 1000: millimetres), float images (EXR
channel ``Z``, ``Y``, ``R`` or ``depth``; 32-bit float TIFF: metres) or ``.npy`` (float: metres;
integer: scaled like PNG). Zero or non-finite depth means no return.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError

# PIL and OpenEXR are imported inside the readers and writers that use them.

DEPTH_FORMATS = ("npy", "png", "exr")
"""The depth file formats nbvplan writes (``--depth-format``)."""

DEPTH_SUFFIXES = (".png", ".pgm", ".ppm", ".tif", ".tiff", ".exr", ".npy")
"""The depth file suffixes nbvplan reads."""

_PIL_SUFFIXES = (".png", ".pgm", ".ppm", ".tif", ".tiff")


def natural_key(name: str) -> list:
    """Sort key putting ``2.png`` before ``10.png``: digit runs compare as numbers."""
    return [(0, int(t), t) if t.isdigit() else (1, 0, t.lower()) for t in re.split(r"(\d+)", name) if t]


def list_images(folder: Path, suffixes=DEPTH_SUFFIXES) -> list[Path]:
    """The files of ``folder`` with one of ``suffixes``, in natural order of their names."""
    if not folder.is_dir():
        return []
    return sorted((p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in suffixes), key=lambda p: natural_key(p.name))


def read_depth(path: Path, depth_scale: float, where: str, float_scale: float = 1.0) -> np.ndarray:
    """``(H, W) float32`` depth in metres (0: no return) from a depth image file (module docstring).

    Integer values (PNG, PGM, TIFF, integer NPY) are divided by ``depth_scale``; float values (NPY,
    TIFF) are multiplied by ``float_scale`` (1: metres); EXR holds metres.
    """
    if not path.is_file():
        raise InputError(f"{where}: depth file '{path}' does not exist; check the path")
    suffix = path.suffix.lower()
    try:
        if suffix in _PIL_SUFFIXES:
            from PIL import Image

            with Image.open(path) as im:
                arr = np.array(im)
            kind = suffix.lstrip(".").upper()
            if arr.dtype == np.uint8 or arr.dtype == bool or arr.ndim != 2:
                raise InputError(f"{where}: depth {kind} '{path}' is not a 16-bit single-channel image (it is {arr.dtype}, shape {arr.shape}); give 16-bit depth")
            if np.issubdtype(arr.dtype, np.floating):
                depth = arr.astype(np.float64) * float_scale
            else:
                depth = arr.astype(np.float64) / depth_scale
        elif suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
            if arr.ndim != 2 or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
                raise InputError(f"{where}: depth file '{path}' holds a {arr.dtype} array of shape {arr.shape}; give an (H, W) array of metres")
            depth = arr.astype(np.float64) * float_scale if np.issubdtype(arr.dtype, np.floating) else arr.astype(np.float64) / depth_scale
        elif suffix == ".exr":
            import OpenEXR

            with OpenEXR.File(str(path)) as f:
                channels = f.channels()
                name = next((c for c in ("Z", "Y", "R", "depth", "Z.Z", "RGB", "RGBA") if c in channels), None)
                if name is None:
                    raise InputError(f"{where}: EXR '{path}' has no depth channel (Z, Y, R or depth); it has {', '.join(channels)}")
                arr = np.array(channels[name].pixels)
            depth = (arr if arr.ndim == 2 else arr[..., 0]).astype(np.float64)
        else:
            raise InputError(f"{where}: unknown depth format '{path.suffix}' of '{path}'; give one of {', '.join(DEPTH_SUFFIXES)}")
    except InputError:
        raise
    except Exception as exc:  # a truncated or foreign file: PIL, NumPy and OpenEXR raise their own types
        raise InputError(f"{where}: depth file '{path}' cannot be read ({exc}); give a 16-bit PNG/PGM/TIFF, float EXR/TIFF or .npy") from None
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth.astype(np.float32)


def write_depth(path: Path, depth: np.ndarray, depth_scale: float = 1000.0) -> None:
    """Write ``(H, W)`` metres as ``.npy`` (float32, exact), 16-bit ``.png`` or float ``.exr``."""
    depth = np.asarray(depth, dtype=np.float32)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        np.save(path, depth, allow_pickle=False)
    elif suffix == ".png":
        from PIL import Image

        scaled = np.rint(depth.astype(np.float64) * depth_scale)
        if scaled.max(initial=0) > 65535:
            raise InputError(
                f"depth up to {depth.max():.2f} m does not fit a 16-bit PNG at --depth-scale {depth_scale:g}; "
                "use a smaller --depth-scale or --depth-format npy"
            )
        Image.fromarray(scaled.astype(np.uint16)).save(path)
    elif suffix == ".exr":
        import OpenEXR

        OpenEXR.File({"type": OpenEXR.scanlineimage, "compression": OpenEXR.ZIP_COMPRESSION}, {"Z": depth}).write(str(path))
    else:
        raise InputError(f"unknown depth format '{suffix}'; choose one of: {', '.join(DEPTH_FORMATS)}")


def read_color(path: Path, shape: tuple[int, int]) -> np.ndarray | None:
    """``(H, W, 3) uint8`` colour image, or None when missing, unreadable or of another size."""
    if not path.is_file():
        return None
    try:
        from PIL import Image

        with Image.open(path) as im:
            arr = np.array(im.convert("RGB"))
    except Exception:
        return None
    return arr if arr.shape[:2] == shape else None
