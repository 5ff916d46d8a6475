"""Partial scans without depth: a point cloud (or mesh) and the camera poses that made it.

COLMAP's fused or sparse cloud, a phone LiDAR export, nerfstudio's ``ply_file_path``: the scan is
the cloud itself, and the cameras are given by ``--poses`` (any layout of :mod:`.poses`) and
``--intrinsics`` (a file, or ``fx,fy,cx,cy[,w,h]``; without ``w,h`` the image is taken to be
centred on the principal point), or by the transforms.json that names the cloud.

The frames of such a scan hold no depth (an all-zero, read-only array each); the cloud travels
in :attr:`FrameSet.cloud`, and the reconstruction is built from it directly
(:meth:`nbvplan.reconstruction.Reconstruction.from_cloud`). Normals are read from the file where it
has them, else estimated with Open3D from each point's neighbours and turned towards the nearest camera.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .frame import FrameSet, ReadOptions
from .intrinsics import parse_intrinsics, resolve
from .point_files import CLOUD_SUFFIXES, cloud_frames, load_cloud
from .poses import read_pose_file


def find_cloud(path: Path) -> Path | None:
    """``path`` if it is a point cloud or mesh file."""
    return path if path.is_file() and path.suffix.lower() in CLOUD_SUFFIXES else None


def read_cloud(path: Path, opts: ReadOptions) -> FrameSet:
    """A partial scan: the cloud file ``path`` with ``--poses`` and ``--intrinsics`` (module docstring)."""
    if opts.poses is None or opts.intrinsics is None:
        missing = " and ".join(f for f, v in (("--poses FILE", opts.poses), ("--intrinsics", opts.intrinsics)) if v is None)
        raise InputError(f"'{path}' is a point cloud; give the cameras that made it with {missing}")
    pf = read_pose_file(resolve(opts.poses, path.parent, "pose file", "--poses"), opts.poses_invert, opts.camera_axes)
    k = parse_intrinsics(opts.intrinsics, None, path.parent)
    cloud = load_cloud(path, pf.poses[:, :3, 3])
    return FrameSet(cloud_frames(pf.poses, k), path, [f"camera {i}" for i in range(len(pf))], {}, cloud=cloud)
