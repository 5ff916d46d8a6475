"""RGB-D frame folders: read the conventions users have, write what ``nerfstudio`` reads.

Two layouts are read:

- **nerfstudio** ``transforms.json``: intrinsics ``fl_x, fl_y, cx, cy, w, h`` (top level, or per
  frame), and per frame ``file_path`` (colour, optional), ``depth_file_path`` and
  ``transform_matrix``, a camera-to-world matrix in the OpenGL/Blender camera convention (x right,
  y up, z backwards). It is turned into nbvplan's OpenCV axes on read (``T_cv = T_gl @ diag(1, -1,
  -1, 1)``). nerfstudio puts pixel centres at half-integers (``cx = W / 2`` for a centred
  principal point); nbvplan at integers, so ``cx_nbvplan = cx_nerfstudio - 0.5`` (same for cy).
- **Open3D / Redwood** folder: ``depth/*.png``, optional ``color/`` (or ``image/``, ``rgb/``),
  ``trajectory.log`` (camera-to-world poses, OpenCV axes, one 5-line block per frame) and an
  intrinsics JSON as Open3D writes it (``width``, ``height``, column-major ``intrinsic_matrix``).

Depth files: 16-bit PNG (``depth_scale`` units per metre, default 1000: millimetres), float EXR
(metres, channel ``Z``, ``Y``, ``R`` or ``depth``) or ``.npy`` (float: metres; integer: scaled
like PNG). Zero or non-finite depth means no return.

nbvplan writes the nerfstudio layout with two additions nerfstudio ignores: per-frame
``normal_file_path`` (``.npy`` world normals, so a simulated run replays exactly; real frames
get normals estimated from depth) and a top-level ``nbvplan`` block recording the simulated
scene's grid and candidate shells.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Intrinsics, check_pose
from .capture import Frame
from .errors import InputError
from .io import read_json, write_json_atomic

GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""Right-multiplying a camera-to-world matrix by this flips its camera y and z axes (OpenGL <-> OpenCV)."""

DEPTH_FORMATS = ("npy", "png", "exr")
TRANSFORMS = "transforms.json"
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")


def opengl_to_opencv(pose: np.ndarray) -> np.ndarray:
    """``(4, 4) float64`` OpenCV camera-to-world matrix of an OpenGL one (and back: it is an involution)."""
    return np.asarray(pose, dtype=np.float64) @ GL_TO_CV


@dataclass
class FrameSet:
    """Frames read from a folder, in capture order."""

    frames: list[Frame]
    """The frames; every one has depth, normals (estimated when the folder has none) and a pose."""
    source: Path
    """The transforms.json or the Redwood folder they came from."""
    names: list[str] = field(default_factory=list)
    """The depth file of each frame (for messages)."""
    meta: dict = field(default_factory=dict)
    """The ``nbvplan`` block of a transforms.json written by nbvplan (empty otherwise)."""

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def positions(self) -> np.ndarray:
        """(F, 3) float64 camera centres, metres."""
        return np.stack([f.pose[:3, 3] for f in self.frames])


# ----------------------------------------------------------------------------------------- depth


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


def _read_color(path: Path, shape: tuple[int, int]) -> np.ndarray | None:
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


# ----------------------------------------------------------------------------------- transforms


def _intrinsics(d: dict, where: str, fallback: Intrinsics | None) -> Intrinsics:
    keys = ("fl_x", "fl_y", "cx", "cy", "w", "h")
    if not any(k in d for k in keys + ("camera_angle_x",)):
        if fallback is None:
            raise InputError(f"{where}: no intrinsics; give fl_x, fl_y, cx, cy, w, h")
        return fallback
    try:
        w, h = int(d.get("w", fallback.width if fallback else None)), int(d.get("h", fallback.height if fallback else None))
        if "fl_x" in d:
            fx = float(d["fl_x"])
        elif "camera_angle_x" in d:
            fx = 0.5 * w / math.tan(0.5 * float(d["camera_angle_x"]))
        else:
            fx = fallback.fx
        fy = float(d.get("fl_y", fx))
        same = fallback is not None and (w, h) == (fallback.width, fallback.height)
        cx = float(d["cx"]) - 0.5 if "cx" in d else (fallback.cx if same else (w - 1) / 2.0)
        cy = float(d["cy"]) - 0.5 if "cy" in d else (fallback.cy if same else (h - 1) / 2.0)
    except (TypeError, ValueError, AttributeError):
        raise InputError(f"{where}: intrinsics are incomplete or not numbers; give fl_x, fl_y, cx, cy, w, h") from None
    if not (w > 0 and h > 0 and fx > 0 and fy > 0 and all(map(math.isfinite, (fx, fy, cx, cy)))):
        raise InputError(f"{where}: intrinsics w={w} h={h} fl_x={fx} fl_y={fy} are not positive; check the file")
    model = d.get("camera_model", "OPENCV")
    if model not in ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE"):
        raise InputError(f"{where}: camera_model '{model}' is not a pinhole model; undistort the frames to PINHOLE first")
    bad = [k for k in _DISTORTION if float(d.get(k, 0.0) or 0.0) != 0.0]
    if bad:
        raise InputError(f"{where}: distortion {', '.join(bad)} is not zero; undistort the frames first (ns-process-data does)")
    return Intrinsics(fx, fy, cx, cy, w, h)


def _nerfstudio_intrinsics_dict(k: Intrinsics) -> dict:
    return {"camera_model": "OPENCV", "fl_x": k.fx, "fl_y": k.fy, "cx": k.cx + 0.5, "cy": k.cy + 0.5, "w": k.width, "h": k.height}


def read_transforms(path: Path, depth_scale: float | None = None) -> FrameSet:
    """Frames of a nerfstudio ``transforms.json`` (see the module docstring).

    ``depth_scale`` (units per metre) overrides the file's ``depth_unit_scale_factor``, which
    nerfstudio multiplies every depth value by; with neither, integer depth is millimetres.
    """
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
    top = _intrinsics(doc, f"'{path}'", None) if any(k in doc for k in ("fl_x", "w", "camera_angle_x")) else None
    frames, names = [], []
    for i, e in enumerate(entries):
        where = f"'{path}' frames[{i}]"
        if not isinstance(e, dict):
            raise InputError(f"{where} is not an object; give file_path, depth_file_path and transform_matrix")
        k = _intrinsics(e, where, top)
        if "depth_file_path" not in e:
            raise InputError(f"{where} has no 'depth_file_path'; nbvplan needs a depth image for every frame")
        if "transform_matrix" not in e:
            raise InputError(f"{where} has no 'transform_matrix'; give its 4x4 camera-to-world matrix")
        try:
            gl = np.asarray(e["transform_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{where}.transform_matrix is not a 4x4 matrix of numbers") from None
        if gl.shape == (3, 4):
            gl = np.vstack([gl, [0.0, 0.0, 0.0, 1.0]])
        pose = opengl_to_opencv(check_pose(gl, f"{where}.transform_matrix"))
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
            from .noise import normals_from_depth

            normals = normals_from_depth(depth, pose, k)
        color = _read_color(root / str(e["file_path"]), depth.shape) if e.get("file_path") else None
        frames.append(Frame(depth, normals, pose, k, color))
        names.append(str(dpath))
    meta = doc.get("nbvplan") if isinstance(doc.get("nbvplan"), dict) else {}
    return FrameSet(frames, path, names, meta)


# -------------------------------------------------------------------------------------- redwood


def _read_trajectory_log(path: Path) -> list[np.ndarray]:
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
    if len(lines) % 5:
        raise InputError(f"'{path}' has {len(lines)} non-empty lines, not a multiple of 5; each frame is a header line and 4 matrix rows")
    poses = []
    for b in range(0, len(lines), 5):
        try:
            m = np.array([[float(x) for x in row] for row in lines[b + 1 : b + 5]])
        except ValueError:
            raise InputError(f"'{path}' frame {b // 5}: the matrix rows are not numbers") from None
        if m.shape != (4, 4):
            raise InputError(f"'{path}' frame {b // 5}: the matrix is not 4x4")
        poses.append(check_pose(m, f"'{path}' frame {b // 5} pose"))
    return poses


def _read_open3d_intrinsics(folder: Path) -> Intrinsics:
    for name in ("intrinsic.json", "camera_intrinsic.json", "intrinsics.json"):
        p = folder / name
        if p.is_file():
            break
    else:
        raise InputError(f"'{folder}' has no intrinsic.json (or camera_intrinsic.json); write one with Open3D's write_pinhole_camera_intrinsic")
    try:
        d = json.loads(p.read_text())
        km = np.asarray(d["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T  # Open3D stores column-major
        return Intrinsics(km[0, 0], km[1, 1], km[0, 2], km[1, 2], int(d["width"]), int(d["height"]))
    except (ValueError, KeyError, TypeError):
        raise InputError(f"'{p}' is not an Open3D intrinsics JSON; give width, height and a 9-value intrinsic_matrix") from None


def read_redwood(folder: Path, depth_scale: float | None = None) -> FrameSet:
    """Frames of an Open3D/Redwood folder (see the module docstring)."""
    from .noise import normals_from_depth

    depth_scale = 1000.0 if depth_scale is None else depth_scale
    k = _read_open3d_intrinsics(folder)
    poses = _read_trajectory_log(folder / "trajectory.log")
    depth_dir = folder / "depth"
    depth_files = sorted(p for p in depth_dir.iterdir() if p.suffix.lower() in (".png", ".npy", ".exr")) if depth_dir.is_dir() else []
    if not depth_files:
        raise InputError(f"'{depth_dir}' holds no depth images; at least 1 frame is needed")
    if len(depth_files) != len(poses):
        raise InputError(f"'{folder}': {len(depth_files)} depth images but {len(poses)} poses in trajectory.log; give one pose per image")
    colors: list[Path] = []
    for name in ("color", "image", "rgb"):
        d = folder / name
        if d.is_dir():
            colors = sorted(p for p in d.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            break
    frames = []
    for i, (dp, pose) in enumerate(zip(depth_files, poses)):
        depth = read_depth(dp, depth_scale, f"'{folder}' frame {i}")
        if depth.shape != (k.height, k.width):
            raise InputError(f"'{dp}' is {depth.shape[1]}x{depth.shape[0]} but the intrinsics say {k.width}x{k.height}; give depth at the image size")
        color = _read_color(colors[i], depth.shape) if len(colors) == len(depth_files) else None
        frames.append(Frame(depth, normals_from_depth(depth, pose, k), pose, k, color))
    return FrameSet(frames, folder, [str(p) for p in depth_files], {})


def read_frames(path: str | Path, depth_scale: float | None = None) -> FrameSet:
    """Frames from a ``transforms.json`` (or a folder holding one) or a Redwood folder.

    ``depth_scale``: integer depth units per metre (default: the file's own, else 1000).
    """
    path = Path(path)
    if depth_scale is not None and (not np.isfinite(depth_scale) or depth_scale <= 0):
        raise InputError(f"--depth-scale {depth_scale} is not positive; give depth units per metre, e.g. 1000")
    if path.is_file():
        return read_transforms(path, depth_scale)
    if (path / TRANSFORMS).is_file():
        return read_transforms(path / TRANSFORMS, depth_scale)
    if (path / "trajectory.log").is_file():
        return read_redwood(path, depth_scale)
    if not path.exists():
        raise InputError(f"frames '{path}' do not exist; give a transforms.json or a folder of frames")
    raise InputError(f"'{path}' holds neither a transforms.json nor a trajectory.log; give a nerfstudio or Redwood frame folder")


# -------------------------------------------------------------------------------------- writing


def _frame_entry(folder: Path, index: int, frame: Frame, depth_format: str, depth_scale: float) -> dict:
    from PIL import Image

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
    doc = {**_nerfstudio_intrinsics_dict(intrinsics), "depth_unit_scale_factor": factor, "frames": entries}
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
