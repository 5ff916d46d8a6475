"""nerfstudio ``transforms.json`` frame folders: read what users have, write what nerfstudio reads.

Intrinsics ``fl_x, fl_y, cx, cy, w, h`` (top level, or per frame; ``camera_angle_x`` or
``camera_angle_y`` for the focal length, as the original NeRF files give it, with the image size then
read from the first frame's image), and per frame ``file_path`` (colour, optional), ``depth_file_path`` and
``transform_matrix``, a camera-to-world matrix in the OpenGL/Blender camera convention (x right,
y up, z backwards). It is turned into nbvplan's OpenCV axes on read (``T_cv = T_gl @ diag(1, -1,
-1, 1)``). nerfstudio puts pixel centres at half-integers (``cx = W / 2`` for a centred principal
point); nbvplan at integers, so ``cx_nbvplan = cx_nerfstudio - 0.5`` (same for cy).

A file whose frames have no depth but whose top level names ``ply_file_path`` (nerfstudio's
``ns-process-data`` output: COLMAP poses and their point cloud) is read as a partial scan: the
cloud with the frames' cameras (:mod:`.point_files`).

nbvplan writes this layout with two additions nerfstudio ignores: per-frame ``normal_file_path``
(``.npy`` world normals, so a simulated run replays exactly; real frames get normals estimated from
depth) and a top-level ``nbvplan`` block recording the simulated scene's grid and candidate shells.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..camera import Intrinsics, check_pose, opengl_to_opencv
from ..errors import InputError
from ..io import read_json, write_json_atomic
from .depth_files import DEPTH_FORMATS, read_depth, write_depth
from .frame import Frame, FrameSet, ReadOptions
from .intrinsics import check_intrinsics
from .normal_cache import NormalCache
from .point_files import cloud_frames, load_cloud
from .poses import check_distinct

TRANSFORMS = "transforms.json"
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")


def _intrinsics(d: dict, where: str, fallback: Intrinsics | None, size: tuple[int, int] | None = None) -> Intrinsics:
    """The intrinsics of a transforms.json's top level or one frame (``fallback``: the top level's;
    ``size``: ``(w, h)`` of the images, for files that give only ``camera_angle_x``)."""
    keys = ("fl_x", "fl_y", "cx", "cy", "w", "h")
    if not any(k in d for k in keys + ("camera_angle_x", "camera_angle_y")):
        if fallback is None:
            raise InputError(f"{where}: no intrinsics; give fl_x, fl_y, cx, cy, w, h (or camera_angle_x)")
        return fallback
    try:
        base = (fallback.width, fallback.height) if fallback else size
        w = int(d["w"]) if "w" in d else (base[0] if base else None)
        h = int(d["h"]) if "h" in d else (base[1] if base else None)
        if w is None or h is None:
            raise InputError(f"{where}: no image size; give w and h")
        if "fl_x" in d:
            fx = float(d["fl_x"])
        elif "camera_angle_x" in d:
            fx = 0.5 * w / math.tan(0.5 * float(d["camera_angle_x"]))
        elif "camera_angle_y" in d:
            fx = 0.5 * h / math.tan(0.5 * float(d["camera_angle_y"]))
        else:
            fx = fallback.fx
        if "fl_y" in d:
            fy = float(d["fl_y"])
        elif "camera_angle_y" in d and "fl_x" not in d:
            fy = 0.5 * h / math.tan(0.5 * float(d["camera_angle_y"]))
        else:
            fy = fx if ("fl_x" in d or "camera_angle_x" in d or fallback is None) else fallback.fy
        same = fallback is not None and (w, h) == (fallback.width, fallback.height)
        cx = float(d["cx"]) - 0.5 if "cx" in d else (fallback.cx if same else (w - 1) / 2.0)
        cy = float(d["cy"]) - 0.5 if "cy" in d else (fallback.cy if same else (h - 1) / 2.0)
    except (TypeError, ValueError, AttributeError):
        raise InputError(f"{where}: intrinsics are incomplete or not numbers; give fl_x, fl_y, cx, cy, w, h") from None
    if not (w > 0 and h > 0):
        raise InputError(f"{where}: image size w={w} h={h} is not positive; check the file")
    model = d.get("camera_model", "OPENCV")
    if model not in ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE"):
        raise InputError(f"{where}: camera_model '{model}' is not a pinhole model; undistort the frames to PINHOLE first")
    bad = [k for k in _DISTORTION if float(d.get(k, 0.0) or 0.0) != 0.0]
    if bad:
        raise InputError(f"{where}: distortion {', '.join(bad)} is not zero; undistort the frames first (ns-process-data does)")
    return check_intrinsics(Intrinsics(fx, fy, cx, cy, w, h), where)


def _image_size(doc: dict, root: Path, where: str) -> tuple[int, int] | None:
    """``(w, h)`` of the first frame's depth (else colour) image, for files without ``w``/``h``."""
    entries = doc.get("frames") or [{}]
    first = entries[0] if isinstance(entries[0], dict) else {}
    for key in ("depth_file_path", "file_path"):
        if first.get(key):
            p = root / str(first[key])
            if p.suffix.lower() in (".npy", ".exr"):
                if key == "depth_file_path":
                    d = read_depth(p, 1000.0, where)
                    return d.shape[1], d.shape[0]
                continue
            try:
                from PIL import Image

                with Image.open(p) as im:
                    return im.size
            except Exception:
                continue
    return None


def nerfstudio_intrinsics(k: Intrinsics) -> dict:
    """The nerfstudio intrinsics fields of ``k`` (pixel centres at half-integers)."""
    return {"camera_model": "OPENCV", "fl_x": k.fx, "fl_y": k.fy, "cx": k.cx + 0.5, "cy": k.cy + 0.5, "w": k.width, "h": k.height}


def find_transforms(path: Path) -> Path | None:
    """The transforms.json ``path`` is or holds, or None."""
    if path.is_file() and path.suffix.lower() == ".json":
        return path
    return path / TRANSFORMS if (path / TRANSFORMS).is_file() else None


def read_transforms(path: Path, options: ReadOptions | None = None) -> FrameSet:
    """Frames of a nerfstudio ``transforms.json`` (see the module docstring).

    ``options.depth_scale`` (units per metre) overrides the file's ``depth_unit_scale_factor``,
    which nerfstudio multiplies every depth value by; with neither, integer depth is millimetres.
    """
    depth_scale = None if options is None else options.depth_scale
    doc = read_json(path, "frames file", "a nerfstudio transforms.json")
    if not isinstance(doc, dict):
        raise InputError(f"'{path}' is not a JSON object; give a nerfstudio transforms.json")
    entries = doc.get("frames")
    if not isinstance(entries, list) or not entries:
        raise InputError(f"'{path}': 'frames' is missing or empty; at least 1 frame with depth is needed")
    root = path.parent
    float_scale = 1.0
    if depth_scale is None:
        factor = doc.get("depth_unit_scale_factor")
        try:
            factor = None if factor is None else float(factor)
        except (TypeError, ValueError):
            factor = -1.0
        if factor is not None and not (math.isfinite(factor) and factor > 0):
            raise InputError(f"'{path}': depth_unit_scale_factor {doc.get('depth_unit_scale_factor')!r} is not a positive number; fix it or pass --depth-scale")
        depth_scale, float_scale = (1000.0, 1.0) if factor is None else (1.0 / factor, factor)
    top = None
    if any(k in doc for k in ("fl_x", "w", "camera_angle_x", "camera_angle_y")):
        top = _intrinsics(doc, f"'{path}'", None, _image_size(doc, root, f"'{path}'") if "w" not in doc else None)
    cloud_path = doc.get("ply_file_path")
    scan_only = bool(cloud_path) and not any(isinstance(e, dict) and "depth_file_path" in e for e in entries)
    cache = NormalCache(root if options is not None and options.cache else None)
    frames, names = [], []
    for i, e in enumerate(entries):
        where = f"'{path}' frames[{i}]"
        if not isinstance(e, dict):
            raise InputError(f"{where} is not an object; give file_path, depth_file_path and transform_matrix")
        k = _intrinsics(e, where, top, None if top is not None or "w" in e else _image_size({"frames": [e]}, root, where))
        if scan_only:
            if "transform_matrix" not in e:
                raise InputError(f"{where} has no 'transform_matrix'; give its 4x4 camera-to-world matrix")
            pose = opengl_to_opencv(check_pose(_matrix(e, where), f"{where}.transform_matrix"))
            frames.extend(cloud_frames(pose[None], k))
            names.append(str(e.get("file_path", f"frames[{i}]")))
            continue
        if "depth_file_path" not in e:
            raise InputError(f"{where} has no 'depth_file_path'; nbvplan needs a depth image for every frame")
        if "transform_matrix" not in e:
            raise InputError(f"{where} has no 'transform_matrix'; give its 4x4 camera-to-world matrix")
        pose = opengl_to_opencv(check_pose(_matrix(e, where), f"{where}.transform_matrix"))
        dpath = root / str(e["depth_file_path"])
        depth = read_depth(dpath, depth_scale, f"{where}.depth_file_path", float_scale)
        if depth.shape != (k.height, k.width):
            raise InputError(
                f"{where}.depth_file_path: '{dpath}' is {depth.shape[1]}x{depth.shape[0]} but the intrinsics say "
                f"w={k.width} h={k.height}; give depth at the image size"
            )
        normals = None
        if e.get("normal_file_path"):
            npath = root / str(e["normal_file_path"])
            try:
                normals = np.load(npath, allow_pickle=False).astype(np.float32)
            except Exception:
                raise InputError(f"{where}.normal_file_path: '{npath}' cannot be read as an .npy array; remove the field or fix the file") from None
            if normals.shape != (k.height, k.width, 3):
                raise InputError(f"{where}.normal_file_path: '{npath}' has shape {normals.shape}, not ({k.height}, {k.width}, 3)")
        if normals is None:
            normals = cache.normals(depth, pose, k)
        frames.append(Frame(depth, normals, pose, k, root / str(e["file_path"]) if e.get("file_path") else None))  # colour decoded where read
        names.append(str(dpath))
    check_distinct(np.stack([f.pose for f in frames]), names, f"'{path}'")
    meta = doc.get("nbvplan") if isinstance(doc.get("nbvplan"), dict) else {}
    cloud = None
    if scan_only:
        cpath = root / str(cloud_path)
        if not cpath.is_file():
            raise InputError(f"'{path}': ply_file_path '{cloud_path}' does not exist; the frames have no depth, so the scan's cloud is needed")
        cloud = load_cloud(cpath, np.stack([f.pose[:3, 3] for f in frames]))
    return FrameSet(frames, path, names, meta, depth_scale=depth_scale, cloud=cloud, normal_cache=cache)


def _matrix(e: dict, where: str) -> np.ndarray:
    """``(4, 4) float64`` transform_matrix of frame entry ``e`` (a 3x4 gets the row 0 0 0 1)."""
    try:
        gl = np.asarray(e["transform_matrix"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}.transform_matrix is not a 4x4 matrix of numbers") from None
    if gl.shape == (3, 4):
        gl = np.vstack([gl, [0.0, 0.0, 0.0, 1.0]])
    return gl


def _frame_entry(folder: Path, index: int, frame: Frame, depth_format: str, depth_scale: float) -> dict:
    from PIL import Image  # deferred: Pillow is only needed when frames are written

    stem = f"frame_{index:05d}"
    for sub in ("images", "depth", "normals"):
        (folder / sub).mkdir(exist_ok=True)
    write_depth(folder / "depth" / f"{stem}.{depth_format}", frame.depth, depth_scale)
    np.save(folder / "normals" / f"{stem}.npy", frame.normals.astype(np.float32), allow_pickle=False)
    color = frame.color if frame.color is not None else frame.shaded()
    Image.fromarray(color).save(folder / "images" / f"{stem}.png")
    return {
        "file_path": f"images/{stem}.png",
        "depth_file_path": f"depth/{stem}.{depth_format}",
        "normal_file_path": f"normals/{stem}.npy",
        "transform_matrix": opengl_to_opencv(frame.pose).tolist(),
    }


def transforms_document(intrinsics: Intrinsics, entries: list[dict], meta: dict | None, depth_format: str, depth_scale: float) -> dict:
    """The transforms.json of ``entries``; ``depth_unit_scale_factor`` turns the stored depth into metres."""
    factor = 1.0 / depth_scale if depth_format == "png" else 1.0
    doc = {**nerfstudio_intrinsics(intrinsics), "depth_unit_scale_factor": factor, "frames": entries}
    if meta:
        doc["nbvplan"] = meta
    return doc


def write_frames(folder: Path, frames: list[Frame], meta: dict | None = None, depth_format: str = "npy", depth_scale: float = 1000.0) -> None:
    """Write ``frames`` into ``folder`` (which must exist and be empty of them) as a transforms.json folder."""
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"unknown depth format '{depth_format}'; choose one of: {', '.join(DEPTH_FORMATS)}")
    if not frames:
        raise InputError("no frames to write")
    entries = [_frame_entry(folder, i + 1, f, depth_format, depth_scale) for i, f in enumerate(frames)]
    write_json_atomic(folder / TRANSFORMS, transforms_document(frames[0].intrinsics, entries, meta, depth_format, depth_scale))


def frame_poses(folder: Path) -> np.ndarray:
    """``(N, 4, 4) float64`` OpenCV camera-to-world poses of the frames in ``folder``'s transforms.json (none if it has none)."""
    tpath = Path(folder) / TRANSFORMS
    if not tpath.is_file():
        return np.zeros((0, 4, 4))
    try:
        entries = json.loads(tpath.read_text())["frames"]
        return np.array([opengl_to_opencv(_matrix(e, f"'{tpath}'")) for e in entries]).reshape(-1, 4, 4)
    except (ValueError, KeyError, TypeError):
        raise InputError(f"'{tpath}' is not a transforms.json nbvplan can append to; give another --out") from None


def append_frames(folder: Path, frames: list[Frame], meta: dict | None = None, depth_format: str = "npy", depth_scale: float = 1000.0) -> int:
    """Add ``frames`` to the transforms.json folder ``folder`` (made if missing); returns the frame count.

    The image files are written first and the transforms.json is replaced last, atomically: an
    interrupted append leaves the folder as it was (with at most unreferenced files).
    """
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"unknown depth format '{depth_format}'; choose one of: {', '.join(DEPTH_FORMATS)}")
    folder.mkdir(parents=True, exist_ok=True)
    tpath = folder / TRANSFORMS
    entries: list[dict] = []
    if tpath.is_file():
        try:
            doc = json.loads(tpath.read_text())
            entries = list(doc["frames"])
        except (ValueError, KeyError, TypeError):
            raise InputError(f"'{tpath}' is not a transforms.json nbvplan can append to; give another --out") from None
        old = _intrinsics(doc, f"'{tpath}'", None)
        if old != frames[0].intrinsics:
            raise InputError(f"'{tpath}' was captured with other intrinsics ({old.width}x{old.height}, fx {old.fx:.1f}); give the same --width/--height/--fov or another --out")
        if meta and doc.get("nbvplan") and doc["nbvplan"] != meta:
            raise InputError(f"'{tpath}' was captured over another scene or settings ({doc['nbvplan'].get('mesh')}); give another --out")
        if entries:  # keep the folder's own depth format and scale
            depth_format = Path(str(entries[0].get("depth_file_path", f"x.{depth_format}"))).suffix.lstrip(".").lower()
            if depth_format not in DEPTH_FORMATS:
                raise InputError(f"'{tpath}' stores depth as '.{depth_format}', which nbvplan cannot append to; give another --out")
            if depth_format == "png":
                depth_scale = 1.0 / float(doc.get("depth_unit_scale_factor", 1.0 / depth_scale))
        meta = doc.get("nbvplan", meta)
    for f in frames:
        entries.append(_frame_entry(folder, len(entries) + 1, f, depth_format, depth_scale))
    write_json_atomic(tpath, transforms_document(frames[0].intrinsics, entries, meta, depth_format, depth_scale))
    return len(entries)
