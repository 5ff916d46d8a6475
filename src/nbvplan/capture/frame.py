"""A depth capture and a sequence of them: the unit every capture source gives the pipeline."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..camera import Intrinsics, backproject, pixel_directions

CameraAxes = Literal["opencv", "opengl"]
"""The camera axes of recorded poses: OpenCV (x right, y down, z forward) or OpenGL (x right, y up, z back)."""


@dataclass(frozen=True)
class ReadOptions:
    """How to read a recorded capture (the ``next`` options ``--format`` ... ``--camera-axes``)."""

    format: str | None = None
    """A name of :data:`nbvplan.capture.formats.FORMATS`, or None to tell it from the path."""
    depth_scale: float | None = None
    """Integer depth units per metre (None: the format's own, else 1000)."""
    poses: Path | None = None
    """Pose file (any layout of :mod:`.poses`); for a Redwood folder, which ``.log``."""
    intrinsics: str | None = None
    """``fx,fy,cx,cy``, a calibration name or an intrinsics file (:mod:`.intrinsics`)."""
    poses_invert: bool = False
    """The pose file holds world-to-camera matrices."""
    camera_axes: CameraAxes = "opencv"
    """The camera axes of the pose file."""
    max_dt: float = 0.02
    """Largest time difference, seconds, at which a pose is associated with a frame by timestamp."""
    cache: bool = False
    """Keep the frames' estimated normals in a cache beside them (:mod:`.normal_cache`; ``next`` does, unless ``--no-cache``)."""


@dataclass(eq=False)
class TurnedNormals:
    """A frame's normals in another world frame, turned where they are first read (a frame that
    nothing reads the normals of, as the frames a cached ``next`` does not fuse again, never
    turns them)."""

    base: np.ndarray
    """(H, W, 3) float32 normals in the first world frame."""
    rotation: np.ndarray
    """(3, 3) float64 rotation from that frame into the other."""

    def turned(self) -> np.ndarray:
        """``(H, W, 3) float32``: ``base @ rotation.T``, in float64."""
        return (self.base.astype(np.float64) @ self.rotation.T).astype(np.float32)


@dataclass
class Frame:
    """One depth capture."""

    depth: np.ndarray
    """(H, W) float32 depth (camera z) in metres; 0 where the ray hit nothing (everywhere, read-only,
    for the cameras of a partial scan given as a point cloud)."""
    normals_source: np.ndarray | TurnedNormals
    """The normals (:attr:`normals`), or normals of another world frame to be turned into this one on first use."""
    pose: np.ndarray
    """(4, 4) float64 camera-to-world matrix (OpenCV axes)."""
    intrinsics: Intrinsics
    """The camera's intrinsics."""
    color_source: np.ndarray | Path | None = None
    """The colour image (:attr:`color`), or the file it is decoded from on first use (a frame
    whose colour nothing reads, as the frames a cached ``next`` does not fuse again, never decodes
    it); None: no colour."""

    @cached_property
    def normals(self) -> np.ndarray:
        """``(H, W, 3) float32`` unit surface normals in the world frame, turned towards the camera;
        0 where the ray hit nothing."""
        src = self.normals_source
        return src.turned() if isinstance(src, TurnedNormals) else src

    @cached_property
    def color(self) -> np.ndarray | None:
        """``(H, W, 3) uint8`` colour image, when the frame has one (read from files; never
        required): None when it has none, or when its file is missing, unreadable or of another size."""
        if self.color_source is None or isinstance(self.color_source, np.ndarray):
            return self.color_source
        from .depth_files import read_color

        return read_color(Path(self.color_source), self.depth.shape)

    @cached_property
    def world_points(self) -> tuple[np.ndarray, np.ndarray]:
        """``(N, 3) float64`` world points of the pixels with a return and ``(N, 2) int64`` their
        ``(column, row)``, row-major (:func:`~nbvplan.camera.backproject`), computed once: fusion,
        the occupancy map and the world-frame estimate all read them. A frame's depth and pose are
        never changed in place (a changed frame is a new :class:`Frame`)."""
        return backproject(self.depth, self.pose, self.intrinsics)

    def shaded(self) -> np.ndarray:
        """``(H, W, 3) uint8`` grey image shaded by the normals (headlight at the camera).

        The simulator has no textures; this stands in for the colour image of saved frames.
        """
        rays = pixel_directions(self.intrinsics) @ self.pose[:3, :3].T
        rays /= np.linalg.norm(rays, axis=2, keepdims=True)
        lit = np.clip(-np.einsum("hwk,hwk->hw", self.normals.astype(np.float64), rays), 0.0, 1.0)
        grey = np.where(self.depth > 0, 40.0 + 200.0 * lit, 255.0)
        return np.repeat(grey[..., None], 3, axis=2).round().astype(np.uint8)


@dataclass
class ScanCloud:
    """A partial scan given as points (a cloud or mesh file) instead of depth images."""

    points: np.ndarray
    """(N, 3) float64 points in the world frame, metres."""
    normals: np.ndarray
    """(N, 3) float64 unit normals turned towards the cameras (read, or estimated)."""
    colors: np.ndarray | None = None
    """(N, 3) uint8 colours, when the file has them."""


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
    format: str = ""
    """The name of the format they were read as."""
    notes: list[str] = field(default_factory=list)
    """Warnings for the user (e.g. frames left out for want of a pose), one line each."""
    depth_scale: float | None = None
    """Integer depth units per metre the depth files were read with (None: not known)."""
    cloud: ScanCloud | None = None
    """A partial scan's points; then the frames hold only the cameras (their depth is all zero)."""
    normal_cache: Any = None
    """The :class:`~.normal_cache.NormalCache` the frames' normals came through (``ReadOptions.cache``):
    its new entries are written by :meth:`~.normal_cache.NormalCache.save` once the caller succeeded."""

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def simulated_noise(self) -> str:
        """The noise model of the simulated sensor that captured the frames, as nbvplan recorded it
        (``none``, ``kinect`` or ``realsense``); ``none`` for frames nbvplan did not write."""
        scene = self.meta.get("scene")
        noise = scene.get("depth_noise") if isinstance(scene, dict) else None
        return noise if isinstance(noise, str) else "none"

    @property
    def positions(self) -> np.ndarray:
        """(F, 3) float64 camera centres, metres."""
        return np.stack([f.pose[:3, 3] for f in self.frames])
