"""Depth and colour image files: 16-bit PNG, float EXR and NPY depth; PNG/JPEG colour.

Depth files: 16-bit PNG (``depth_scale`` units per metre, default 1000: millimetres), float EXR
(metres, channel ``Z``, ``Y``, ``R`` or ``depth``) or ``.npy`` (float: metres; integer: scaled
like PNG). Zero or non-finite depth means no return.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError

# PIL and OpenEXR are imported inside the readers and writers that use them.

DEPTH_FORMATS = ("npy", "png", "exr")
"""The depth file formats nbvplan writes (``--depth-format``)."""


def read_depth(path: Path, depth_scale: float, where: str, float_scale: float = 1.0) -> np.ndarray:
    """``(H, W) float32`` depth in metres (0: no return) from a PNG, EXR or NPY file.

    Integer values (PNG, integer NPY) are divided by ``depth_scale``; float NPY values are
    multiplied by ``float_scale`` (1: metres); EXR holds metres.
    """
    if not path.is_file():
        raise InputError(f"{where}: depth file '{path}' does not exist; check the path (relative to the transforms.json)")
    suffix = path.suffix.lower()
    try:
        if suffix == ".png":
            from PIL import Image

            with Image.open(path) as im:
                arr = np.array(im)
            if arr.dtype == np.uint8 or arr.ndim != 2:
                raise InputError(f"{where}: depth PNG '{path}' is not a 16-bit single-channel image; write depth as 16-bit PNG")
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
            raise InputError(f"{where}: unknown depth format '{path.suffix}' of '{path}'; give 16-bit .png, .exr or .npy")
    except InputError:
        raise
    except Exception as exc:  # a truncated or foreign file: PIL, NumPy and OpenEXR raise their own types
        raise InputError(f"{where}: depth file '{path}' cannot be read ({exc}); give a 16-bit PNG, float EXR or .npy") from None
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
