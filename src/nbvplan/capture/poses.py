"""Camera pose files as SLAM, odometry and datasets write them, read into nbvplan's convention.

Layouts, told apart by what the file holds:

- ``tum``: one line per frame, ``[t] tx ty tz qx qy qz qw`` (TUM RGB-D's trajectory order; the
  leading timestamp optional), translation in metres and a unit quaternion, scalar last;
- ``kitti``: one line per frame, the 12 values of a row-major 3x4 matrix ``[R | t]`` (KITTI
  odometry's ``poses/NN.txt``; a leading frame index or timestamp, 13 values, is allowed);
- ``matrix``: one 4x4 matrix per frame, as 4 lines of 4 values or 1 line of 16;
- ``log``: Open3D / Redwood ``.log``, a header line ``id id index`` and 4 matrix rows per frame.

Lines starting with ``#`` and blank lines are skipped. Every pose is turned into a
``(4, 4) float64`` camera-to-world matrix with OpenCV camera axes: ``invert`` reads world-to-camera
files (KITTI's and TUM's are camera-to-world already), ``axes="opengl"`` files whose cameras look
down their -z with y up (Blender, ARKit, nerfstudio).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import GL_TO_CV, check_pose
from ..errors import InputError
from .frame import CameraAxes

POSE_LAYOUTS = ("tum", "kitti", "matrix", "log")


@dataclass(frozen=True)
class PoseFile:
    """The poses of one file, in file order."""

    poses: np.ndarray
    """(F, 4, 4) float64 camera-to-world matrices, OpenCV axes."""
    timestamps: np.ndarray | None
    """(F,) float64 timestamps (seconds) where the file has them (TUM with ``t``), else None."""
    layout: str
    """Which of :data:`POSE_LAYOUTS` the file was read as."""
    path: Path

    def __len__(self) -> int:
        return len(self.poses)


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """``(N, 3, 3) float64`` rotation matrices of unit quaternions ``q`` ``(N, 4)`` in ``x, y, z, w`` order."""
    x, y, z, w = np.asarray(q, dtype=np.float64).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _rows(path: Path) -> list[tuple[int, list[float]]]:
    """``(line number, values)`` of every line that is not blank or a comment."""
    if not path.is_file():
        raise InputError(f"pose file '{path}' does not exist; give --poses a file of camera poses")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"pose file '{path}' cannot be read as text ({exc}); give a text file of poses") from None
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            out.append((n, [float(x) for x in re.split(r"[\s,]+", line)]))
        except ValueError:
            raise InputError(f"'{path}' line {n}: '{line[:60]}' is not a row of numbers; give one pose per line (see --help)") from None
    if not out:
        raise InputError(f"pose file '{path}' holds no poses")
    return out


def _layout(path: Path, rows: list[tuple[int, list[float]]]) -> str:
    widths = {len(v) for _, v in rows}
    if path.suffix.lower() == ".log" or (widths == {3, 4} and len(rows) % 5 == 0):
        return "log"
    if widths <= {7, 8}:
        return "tum"
    if widths <= {12, 13}:
        return "kitti"
    if widths == {16} or (widths == {4} and len(rows) % 4 == 0):
        return "matrix"
    n, v = next((n, v) for n, v in rows if len(v) != len(rows[0][1])) if len(widths) > 1 else rows[0]
    raise InputError(
        f"'{path}' line {n} has {len(v)} values: not a pose layout nbvplan knows; give [t] tx ty tz qx qy qz qw (TUM), "
        "12 values of a 3x4 matrix (KITTI), 4x4 matrices or an Open3D .log"
    )


def _tum(path: Path, rows) -> tuple[np.ndarray, np.ndarray | None, list[int]]:
    widths = {len(v) for _, v in rows}
    if len(widths) > 1:
        raise InputError(f"'{path}' mixes lines of 7 and 8 values; give every pose as tx ty tz qx qy qz qw, with or without a timestamp")
    vals = np.array([v for _, v in rows])
    stamps = vals[:, 0] if vals.shape[1] == 8 else None
    t, q = vals[:, -7:-4], vals[:, -4:]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
    if len(bad):
        n = rows[bad[0]][0]
        raise InputError(f"'{path}' line {n}: quaternion norm {norm[bad[0]]:.4f} is not 1; give qx qy qz qw of a unit quaternion (TUM order: tx ty tz qx qy qz qw)")
    poses = np.tile(np.eye(4), (len(vals), 1, 1))
    poses[:, :3, :3] = quaternion_matrix(q / norm[:, None])
    poses[:, :3, 3] = t
    return poses, stamps, [n for n, _ in rows]


def _kitti(path: Path, rows) -> tuple[np.ndarray, None, list[int]]:
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    for i, (_, v) in enumerate(rows):
        poses[i, :3] = np.reshape(v[-12:], (3, 4))
    return poses, None, [n for n, _ in rows]


def _matrix(path: Path, rows) -> tuple[np.ndarray, None, list[int]]:
    if len(rows[0][1]) == 16:
        return np.array([np.reshape(v, (4, 4)) for _, v in rows]), None, [n for n, _ in rows]
    blocks = [rows[b : b + 4] for b in range(0, len(rows), 4)]
    return np.array([[v for _, v in blk] for blk in blocks]), None, [blk[0][0] for blk in blocks]


def _log(path: Path, rows) -> tuple[np.ndarray, None, list[int]]:
    if len(rows) % 5 or any(len(v) != 4 for b in range(0, len(rows), 5) for _, v in rows[b + 1 : b + 5]):
        raise InputError(f"'{path}' has {len(rows)} non-empty lines, not blocks of a header and 4 rows of 4 values; each frame of a .log is 5 lines")
    blocks = [rows[b : b + 5] for b in range(0, len(rows), 5)]
    index = [int(blk[0][1][-1]) for blk in blocks]
    if index != list(range(index[0], index[0] + len(index))):
        k = next(i for i in range(1, len(index)) if index[i] != index[0] + i)
        raise InputError(
            f"'{path}' line {blocks[k][0][0]}: frame index {index[k]} follows {index[k - 1]}; "
            "the .log must list consecutive frames (is it the log of another sequence?)"
        )
    return np.array([[v for _, v in blk[1:]] for blk in blocks]), None, [blk[0][0] for blk in blocks]


_READERS = {"tum": _tum, "kitti": _kitti, "matrix": _matrix, "log": _log}


def read_pose_file(path: Path, invert: bool = False, axes: CameraAxes = "opencv", layout: str | None = None) -> PoseFile:
    """Read a pose file (module docstring) into camera-to-world OpenCV poses.

    Parameters
    ----------
    invert : the file holds world-to-camera matrices (``--poses-invert``).
    axes : the camera axes of the file's poses (``--camera-axes``).
    layout : one of :data:`POSE_LAYOUTS`, or None to tell it from the file.
    """
    path = Path(path)
    rows = _rows(path)
    layout = layout or _layout(path, rows)
    raw, stamps, lines = _READERS[layout](path, rows)
    poses = np.empty_like(raw)
    for i, (m, n) in enumerate(zip(raw, lines)):
        if invert:
            m = check_pose(m, f"'{path}' line {n}")
            m = np.linalg.inv(m)
        if axes == "opengl":
            m = m @ GL_TO_CV
        poses[i] = check_pose(m, f"'{path}' line {n} ({layout} pose)")
    return PoseFile(poses, stamps, layout, path)


def associate(frame_t: np.ndarray, pose_t: np.ndarray, max_dt: float) -> np.ndarray:
    """``(F,) int64`` index of the pose nearest in time to each frame, -1 where none is within ``max_dt`` s."""
    order = np.argsort(pose_t, kind="stable")
    st = pose_t[order]
    j = np.clip(np.searchsorted(st, frame_t), 1, len(st) - 1) if len(st) > 1 else np.zeros(len(frame_t), dtype=np.int64)
    prev = np.maximum(j - 1, 0)
    pick = np.where(np.abs(st[prev] - frame_t) <= np.abs(st[j] - frame_t), prev, j)
    return np.where(np.abs(st[pick] - frame_t) <= max_dt, order[pick], -1).astype(np.int64)


def check_distinct(poses: np.ndarray, names: list[str], where: str) -> None:
    """Refuse the same pose twice in a row (a frame recorded twice, or poses paired with the wrong frames)."""
    for i in range(1, len(poses)):
        if np.allclose(poses[i], poses[i - 1], atol=1e-9):
            raise InputError(f"{where}: frames {names[i - 1]} and {names[i]} have the same pose; remove the duplicated frame or fix the pose file")
