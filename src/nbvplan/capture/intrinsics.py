"""Camera intrinsics as captures publish them: four numbers, a named calibration, or a file.

``--intrinsics`` takes

- ``fx,fy,cx,cy`` in pixels (OpenCV: pixel centres at integers), the image size read from the
  first depth image (or ``fx,fy,cx,cy,w,h``; with no images and no size, the image is taken to be
  centred on the principal point);
- a name of TUM RGB-D's published Kinect calibrations: ``freiburg1``, ``freiburg2``,
  ``freiburg3`` (also ``fr1`` ...) or ``tum-default`` (ROS's 525, 525, 319.5, 239.5). Freiburg 1
  and 2 publish lens distortion as well, which nbvplan does not model (their depth is registered
  to the colour camera; the distortion shifts points by up to a few pixels at the image corners);
- a file: an Open3D intrinsics JSON (``width``, ``height``, column-major ``intrinsic_matrix``),
  a COLMAP ``cameras.txt`` (models ``PINHOLE``, ``SIMPLE_PINHOLE``, or ``OPENCV``/``RADIAL``/...
  with zero distortion; COLMAP puts pixel centres at half-integers, so ``cx - 0.5``), or a text
  file of the 9 values of a 3x3 K.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ..camera import Intrinsics
from ..errors import InputError

NAMED = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
    "tum-default": (525.0, 525.0, 319.5, 239.5),
}
"""TUM RGB-D's Kinect calibrations (fx, fy, cx, cy at 640x480), https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats."""
_ALIASES = {"fr1": "freiburg1", "fr2": "freiburg2", "fr3": "freiburg3"}

# COLMAP camera models whose parameters start with the focal length(s) and principal point;
# value: (number of focal lengths, index of the first distortion parameter).
_COLMAP = {
    "SIMPLE_PINHOLE": (1, 3), "PINHOLE": (2, 4), "SIMPLE_RADIAL": (1, 3), "RADIAL": (1, 3),
    "OPENCV": (2, 4), "FULL_OPENCV": (2, 4), "SIMPLE_RADIAL_FISHEYE": (1, 3), "RADIAL_FISHEYE": (1, 3),
    "OPENCV_FISHEYE": (2, 4),
}


def check_intrinsics(k: Intrinsics, where: str) -> Intrinsics:
    """Refuse a non-positive focal length or a principal point outside the image."""
    if not all(math.isfinite(v) for v in (k.fx, k.fy, k.cx, k.cy)):
        raise InputError(f"{where}: intrinsics hold non-finite values; give fx, fy, cx, cy in pixels")
    for name, f in (("fx", k.fx), ("fy", k.fy)):
        if f <= 0:
            flip = " (a negative focal length flips the image: flip the images or the poses' camera axes instead)" if f < 0 else ""
            raise InputError(f"{where}: focal length {name} = {f:g} is not positive{flip}; give positive fx, fy in pixels")
    if not (-0.5 <= k.cx <= k.width - 0.5 and -0.5 <= k.cy <= k.height - 0.5):
        raise InputError(
            f"{where}: principal point ({k.cx:g}, {k.cy:g}) lies outside the {k.width}x{k.height} image; "
            "give cx, cy in pixels of this image (is the calibration for another resolution?)"
        )
    return k


def _numbers(text: str) -> list[float] | None:
    try:
        return [float(x) for x in re.split(r"[\s,]+", text.strip()) if x]
    except ValueError:
        return None


def _open3d_json(path: Path) -> Intrinsics:
    try:
        d = json.loads(path.read_text())
        km = np.asarray(d["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T  # Open3D stores column-major
        return Intrinsics(km[0, 0], km[1, 1], km[0, 2], km[1, 2], int(d["width"]), int(d["height"]))
    except (ValueError, KeyError, TypeError):
        raise InputError(f"'{path}' is not an Open3D intrinsics JSON; give width, height and a 9-value intrinsic_matrix") from None


def _colmap_cameras(path: Path) -> Intrinsics:
    cams = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not cams:
        raise InputError(f"'{path}' lists no camera; give a COLMAP cameras.txt with one camera")
    if len({tuple(c[1:]) for c in cams}) > 1:
        raise InputError(f"'{path}' lists {len(cams)} different cameras; nbvplan needs one camera for all frames")
    c = cams[0]
    model = c[1] if len(c) > 1 else ""
    if model not in _COLMAP:
        raise InputError(f"'{path}': COLMAP camera model '{model}' is not a pinhole model nbvplan reads; undistort the images (colmap image_undistorter) first")
    try:
        w, h, params = int(c[2]), int(c[3]), [float(x) for x in c[4:]]
    except (ValueError, IndexError):
        raise InputError(f"'{path}': the camera line '{' '.join(c)}' is not CAMERA_ID MODEL WIDTH HEIGHT PARAMS...") from None
    nf, first = _COLMAP[model]
    if len(params) < first:
        raise InputError(f"'{path}': camera model {model} needs at least {first} parameters, the line has {len(params)}")
    if any(p != 0.0 for p in params[first:]):
        raise InputError(f"'{path}': camera model {model} has non-zero distortion; undistort the images (colmap image_undistorter) first")
    fx = params[0]
    fy = params[1] if nf == 2 else fx
    cx, cy = params[nf], params[nf + 1]
    return Intrinsics(fx, fy, cx - 0.5, cy - 0.5, w, h)


def _read_file(path: Path, size: tuple[int, int] | None) -> Intrinsics:
    if path.suffix.lower() == ".json":
        return _open3d_json(path)
    text = path.read_text()
    if re.search(r"^\s*\d+\s+[A-Z_]+\s", text, flags=re.M):
        return _colmap_cameras(path)
    vals = _numbers(re.sub(r"#.*", "", text))
    if vals is None or len(vals) not in (4, 9):
        raise InputError(f"'{path}' is neither an Open3D JSON, a COLMAP cameras.txt, a 3x3 K nor fx fy cx cy; give one of those")
    if len(vals) == 9:
        km = np.reshape(vals, (3, 3))
        if not np.allclose(km[2], [0, 0, 1]) or km[1, 0] != 0 or km[0, 1] != 0:
            raise InputError(f"'{path}': the 3x3 K is not [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; give a pinhole K without skew")
        vals = [km[0, 0], km[1, 1], km[0, 2], km[1, 2]]
    return _with_size(vals, size, f"'{path}'")


def _with_size(vals, size: tuple[int, int] | None, where: str) -> Intrinsics:
    """Intrinsics of ``fx, fy, cx, cy[, w, h]``; the size from ``vals``, else ``size``, else the principal point."""
    if len(vals) == 6:
        w, h = int(vals[4]), int(vals[5])
        if size is not None and (w, h) != tuple(size):
            raise InputError(f"{where} says {w}x{h} but the depth images are {size[0]}x{size[1]}; give the calibration of these images")
    elif size is not None:
        w, h = int(size[0]), int(size[1])
    else:  # no images to measure: the principal point at the image centre
        w, h = int(round(2 * float(vals[2]) + 1)), int(round(2 * float(vals[3]) + 1))
    return Intrinsics(float(vals[0]), float(vals[1]), float(vals[2]), float(vals[3]), w, h)


def parse_intrinsics(spec: str, size: tuple[int, int] | None, base: Path | None = None) -> Intrinsics:
    """The intrinsics ``spec`` names (module docstring), checked.

    ``size``: ``(width, height)`` of the images, for the forms that do not state it; ``base``: a
    folder to look for a relative intrinsics file in when it is not found from the working directory.
    """
    key = _ALIASES.get(spec.strip().lower(), spec.strip().lower())
    where = f"--intrinsics '{spec}'"
    if key in NAMED:
        k = _with_size(NAMED[key], size, where)
    else:
        vals = _numbers(spec) if "," in spec else None
        if vals is not None:
            if len(vals) not in (4, 6):
                raise InputError(f"{where}: give fx,fy,cx,cy (or fx,fy,cx,cy,w,h) in pixels, a calibration name ({', '.join(NAMED)}) or a file")
            k = _with_size(vals, size, where)
        else:
            path = resolve(spec, base, "intrinsics file", "--intrinsics")
            k = _read_file(path, size)
            where = f"intrinsics file '{path}'"
            if size is not None and (k.width, k.height) != tuple(size):
                raise InputError(f"{where} is for {k.width}x{k.height} images but the depth images are {size[0]}x{size[1]}; give the calibration of these images")
    return check_intrinsics(k, where)


def resolve(name: str | Path, base: Path | None, what: str, flag: str) -> Path:
    """A file given on the command line: from the working directory, else relative to ``base``."""
    path = Path(name)
    if path.is_file():
        return path
    if base is not None and not path.is_absolute() and (base / path).is_file():
        return base / path
    where = f" (nor in '{base}')" if base is not None and not path.is_absolute() else ""
    raise InputError(f"{flag}: {what} '{name}' does not exist{where}; check the path")
