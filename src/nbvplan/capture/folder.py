"""Folders of depth images with a pose file: Open3D/Redwood folders and any plain recording.

Layout: depth images in ``depth/`` (or the folder itself), in any format of :mod:`.depth_files`;
colour optional in ``color/``, ``rgb/``, ``image/`` or ``images/``, paired by name or by order.

- **Open3D / Redwood**: a ``.log`` of camera-to-world poses (``trajectory.log``; ``--poses``
  names one when the folder has several) and an Open3D intrinsics JSON (``intrinsic.json``,
  ``camera_intrinsic.json`` or ``intrinsics.json``).
- **Plain**: ``--poses FILE`` in any layout of :mod:`.poses` and ``--intrinsics`` in any form of
  :mod:`.intrinsics`.

Frames are paired with poses by timestamp when the pose file has timestamps and the depth files
are named by theirs (nearest within ``max_dt``), else in natural order of the file names
(``2.png`` before ``10.png``); a different count of images and poses is an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .depth_files import list_images, natural_key
from .depth_frames import depth_frames
from .frame import FrameSet, ReadOptions
from .intrinsics import resolve
from .normal_cache import NormalCache
from .poses import PoseFile, associate, check_distinct, read_pose_file

COLOR_DIRS = ("color", "rgb", "image", "images")
_OPEN3D_INTRINSICS = ("intrinsic.json", "camera_intrinsic.json", "intrinsics.json")


def depth_dir(folder: Path) -> Path:
    """Where a folder keeps its depth images: ``depth/`` if it has one, else itself."""
    return folder / "depth" if (folder / "depth").is_dir() else folder


def find_redwood(path: Path) -> Path | None:
    """``path`` if it is a folder with a ``.log`` and a ``depth/`` folder."""
    return path if path.is_dir() and (path / "depth").is_dir() and any(path.glob("*.log")) else None


def find_plain(path: Path) -> Path | None:
    """``path`` if it is a folder holding depth images (in ``depth/`` or itself)."""
    return path if path.is_dir() and list_images(depth_dir(path)) else None


def _stamp(p: Path) -> float | None:
    try:
        return float(p.stem)
    except ValueError:
        return None


def _pair(files: list[Path], pf: PoseFile, opts: ReadOptions, where: str, notes: list[str]) -> tuple[list[Path], np.ndarray]:
    stamps = [_stamp(p) for p in files]
    if pf.timestamps is not None and all(s is not None for s in stamps):
        idx = associate(np.array(stamps), pf.timestamps, opts.max_dt)
        keep = idx >= 0
        if not keep.any():
            raise InputError(f"{where}: no depth image's timestamp is within {opts.max_dt:g} s of a pose in '{pf.path}'; check that the poses belong to these frames")
        if not keep.all():
            notes.append(f"{int((~keep).sum())} of {len(files)} depth images have no pose within {opts.max_dt:g} s in '{pf.path}' and are left out")
        return [f for f, k in zip(files, keep) if k], pf.poses[idx[keep]]
    if len(files) != len(pf):
        raise InputError(
            f"{where}: {len(files)} depth images but {len(pf)} poses in '{pf.path}'; give one pose per image, in the images' order "
            "(is the pose file of another sequence?)"
        )
    return files, pf.poses


def _colors(folder: Path, files: list[Path], all_depth: list[Path]) -> list[Path | None]:
    for name in COLOR_DIRS:
        d = folder / name
        if d.is_dir() and d != depth_dir(folder):
            imgs = list_images(d, (".png", ".jpg", ".jpeg"))
            by_stem = {p.stem: p for p in imgs}
            if all(f.stem in by_stem for f in files):
                return [by_stem[f.stem] for f in files]
            if len(imgs) == len(all_depth):  # paired by order
                pos = {f: i for i, f in enumerate(all_depth)}
                return [imgs[pos[f]] for f in files]
            return [None] * len(files)
    return [None] * len(files)


def _redwood_log(folder: Path, opts: ReadOptions) -> Path:
    if opts.poses is not None:
        return resolve(opts.poses, folder, "pose file", "--poses")
    logs = sorted(folder.glob("*.log"), key=lambda p: natural_key(p.name))
    if len(logs) > 1:
        raise InputError(f"'{folder}' holds {len(logs)} .log files ({', '.join(p.name for p in logs)}); name the poses of these frames with --poses")
    return logs[0]


def _open3d_intrinsics(folder: Path) -> str | None:
    return next((str(folder / n) for n in _OPEN3D_INTRINSICS if (folder / n).is_file()), None)


def read_redwood(folder: Path, opts: ReadOptions) -> FrameSet:
    """Frames of an Open3D/Redwood folder (module docstring)."""
    log = _redwood_log(folder, opts)
    intr = opts.intrinsics or _open3d_intrinsics(folder)
    if intr is None:
        raise InputError(f"'{folder}' has no intrinsic.json (or camera_intrinsic.json); write one with Open3D's write_pinhole_camera_intrinsic or give --intrinsics")
    fs = _read(folder, log, intr, opts)
    newer = sum(1 for n in fs.names if Path(n).stat().st_mtime > log.stat().st_mtime + 1.0)
    if newer:
        fs.notes.append(f"'{log.name}' is older than {newer} of the depth images; if it is the log of another recording, give --poses")
    return fs


def read_plain(folder: Path, opts: ReadOptions) -> FrameSet:
    """Frames of a folder of depth images with ``--poses`` and ``--intrinsics`` (module docstring)."""
    if opts.poses is None or opts.intrinsics is None:
        missing = " and ".join(f for f, v in (("--poses FILE", opts.poses), ("--intrinsics fx,fy,cx,cy", opts.intrinsics)) if v is None)
        raise InputError(f"'{folder}' holds depth images but no transforms.json or .log; give {missing} (see nbvplan next --help)")
    return _read(folder, resolve(opts.poses, folder, "pose file", "--poses"), opts.intrinsics, opts)


def _read(folder: Path, pose_path: Path, intrinsics: str, opts: ReadOptions) -> FrameSet:
    ddir = depth_dir(folder)
    all_files = list_images(ddir)
    if not all_files:
        raise InputError(f"'{ddir}' holds no depth images (16-bit .png, .pgm, .tif, .exr or .npy); at least 1 frame is needed")
    pf = read_pose_file(pose_path, opts.poses_invert, opts.camera_axes)
    notes: list[str] = []
    files, poses = _pair(all_files, pf, opts, f"'{folder}'", notes)
    check_distinct(poses, [f.name for f in files], f"'{folder}'")
    depth_scale = 1000.0 if opts.depth_scale is None else opts.depth_scale
    colors = _colors(folder, files, all_files)
    cache = NormalCache(folder if opts.cache else None)
    frames = depth_frames(files, poses, colors, intrinsics, depth_scale, folder, [f"'{folder}' frame {i}" for i in range(len(files))], cache)
    return FrameSet(frames, folder, [str(p) for p in files], {}, notes=notes, depth_scale=depth_scale, normal_cache=cache)
