"""The object of interest in a recorded capture: where the candidate shells go.

A real capture holds the ground and whatever stood around the object. The object is taken to be
the connected part of the scan above the ground that lies nearest the point the cameras looked at:

1. **Look-at point.** The point nearest to all the cameras' optical axes (least squares, reweighted
   towards the axes that pass near it, so that views that looked elsewhere do not pull it); where the
   axes are close to parallel (a camera moving forwards), the mean over the cameras of the point on
   each axis at the median depth of the scan seen in the middle of its image instead.
2. **Above the ground.** Surface samples higher than :data:`GROUND_MARGIN` voxels above the ground
   plane (when one was found), so the floor does not join everything into one part; the object's
   box then reaches down to the ground it stands on.
3. **Parts.** The samples are binned into voxels of 1/100 of the diagonal of the box of the samples
   near the look-at point (within :data:`NEAR_REACH` times the cameras' median distance from it)
   and split into
   26-connected components (SciPy); the component holding at least :data:`MIN_PART_SHARE` of the
   samples with the sample nearest the look-at point is the object. Its bounding box gives the
   shells' centre and radius.
4. **Inside or outside.** The largest part is the scanned scene (a room's walls and ceiling
   join into one). When most cameras stand inside its box the capture was made from inside, and
   an interior plans over that whole box rather than the object the cameras happened to look at.

``--roi`` (a box) or ``--center``/``--radius`` replace the choice. Everything here works in the
level frame (:mod:`nbvplan.world_frame`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import bounds
from .camera import project
from .capture.frame import FrameSet

GROUND_MARGIN = 3.0
"""Samples within this many component voxels above the ground plane count as ground."""
LOOK_AT_ROUNDS = 10
"""Reweighting rounds of the look-at point's fit."""
NEAR_REACH = 2.0
"""The component voxel is set by the box of the samples within this many times the cameras'
median distance from the look-at point: a drone's frames hold ground out to the horizon."""
MIN_PART_SHARE = 0.01
"""A component must hold this share of the above-ground samples to be the object."""
PART_VOXELS = 100
"""Component voxel: the scan's box diagonal over this."""


@dataclass(frozen=True)
class Interest:
    """The object the shells are placed around (level frame)."""

    center: np.ndarray
    """(3,) float64 centre of its bounding box, metres."""
    radius: float
    """Half its box diagonal, metres."""
    method: str
    """How it was chosen: ``look-at part``, ``roi``, ``center/radius``, ``scan box``."""
    look_at: np.ndarray | None = None
    """(3,) float64 the cameras' look-at point, when it was used."""
    box: tuple[np.ndarray, np.ndarray] | None = None
    """``(3,), (3,) float64`` corners of its bounding box, when it was found in the scan."""
    scene: tuple[np.ndarray, np.ndarray] | None = None
    """``(3,), (3,) float64`` corners of the box of the scanned scene: the largest part above the
    ground, down to the ground (a room's walls and ceiling), when the parts were found."""

    def as_scene(self) -> "Interest":
        """The scanned scene as the region of interest (an interior): its box, centre and radius."""
        lo, hi = self.scene
        return Interest(0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)), "scanned scene", self.look_at, self.scene, self.scene)


def look_at_point(fs: FrameSet, points: np.ndarray) -> np.ndarray:
    """``(3,) float64`` point the cameras looked at (module docstring, step 1); ``points`` ``(N, 3)``: the scan's surface samples."""
    centres = fs.positions
    axes = np.stack([f.pose[:3, 2] for f in fs.frames])
    proj = np.eye(3)[None] - axes[:, :, None] * axes[:, None, :]
    a = proj.sum(axis=0)
    if len(fs) >= 2 and np.linalg.eigvalsh(a / len(fs))[0] > 0.05:  # axes spread by more than ~13 degrees
        point = np.linalg.solve(a, np.einsum("nij,nj->i", proj, centres))
        scale = float(np.median(np.linalg.norm(centres - point, axis=1)))
        for _ in range(LOOK_AT_ROUNDS):  # reweighted towards the axes that pass near it (an L1 fit): views
            # that looked elsewhere (an exploration step towards the unknown) do not pull it away
            off = np.einsum("nij,nj->ni", proj, point - centres)
            w = 1.0 / (np.linalg.norm(off, axis=1) + 0.05 * scale + 1e-12)
            aw = np.einsum("n,nij->ij", w, proj)
            if np.linalg.eigvalsh(aw / w.sum())[0] <= 0.05:
                break
            point = np.linalg.solve(aw, np.einsum("n,nij,nj->i", w, proj, centres))
        return point
    hits = []
    for f, c, d in zip(fs.frames, centres, axes):
        uv, z = project(points, f.pose, f.intrinsics)
        k = f.intrinsics
        central = (z > 0) & (np.abs(uv[:, 0] - k.cx) <= 0.1 * k.width) & (np.abs(uv[:, 1] - k.cy) <= 0.1 * k.height)
        if central.any():
            hits.append(c + float(np.median(z[central])) * d)
    return np.mean(hits, axis=0) if hits else centres.mean(axis=0)


def _components(points: np.ndarray, voxel: float) -> np.ndarray:
    """``(N,) int64`` 26-connected component label of each point's voxel."""
    from .grid_kernels import label_components  # deferred: Numba's import is slow

    lo = bounds(points)[0]
    ijk = np.floor((points - lo) / voxel).astype(np.int64)
    grid = np.zeros(tuple(bounds(ijk)[1] + 1), dtype=bool)
    grid[tuple(ijk.T)] = True
    labels, _ = label_components(grid)
    return labels[tuple(ijk.T)].astype(np.int64)


def object_of_interest(fs: FrameSet, points: np.ndarray, ground_z: float | None) -> Interest:
    """The part of the scan ``points`` ``(N, 3)`` (level frame) nearest the cameras' look-at point.

    ``ground_z``: height of the ground plane in the level frame, metres, or None. The object
    stands on the ground: its box reaches down to it.
    """
    lo, hi = bounds(points)
    target = look_at_point(fs, points)
    reach = NEAR_REACH * float(np.median(np.linalg.norm(fs.positions - target, axis=1)))
    near = points[np.linalg.norm(points - target, axis=1) <= reach]  # not the ground a drone sees out to the horizon
    nlo, nhi = bounds(near) if len(near) >= 10 else (lo, hi)
    voxel = max(float(np.linalg.norm(nhi - nlo)) / PART_VOXELS, 1e-6)
    keep = points if ground_z is None else points[points[:, 2] - ground_z > GROUND_MARGIN * voxel]
    if len(keep) < 10:
        return Interest(0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)), "scan box", target, (lo, hi), (lo, hi))
    labels = _components(keep, voxel)
    sizes = np.bincount(labels)
    big = sizes[labels] >= MIN_PART_SHARE * len(keep)
    d = np.linalg.norm(keep - target, axis=1)
    d[~big] = np.inf

    def part_box(label: int) -> tuple[np.ndarray, np.ndarray]:
        part = keep[labels == label]
        plo, phi = bounds(part)
        if ground_z is not None:
            plo[2] = min(plo[2], ground_z)
        return plo, phi

    plo, phi = part_box(int(labels[int(np.argmin(d))]))
    scene = part_box(int(np.argmax(sizes)))
    return Interest(0.5 * (plo + phi), max(0.5 * float(np.linalg.norm(phi - plo)), voxel), "look-at part", target, (plo, phi), scene)


def seen_from_inside(fs: FrameSet, interest: Interest) -> tuple[bool, str]:
    """Whether the capture was made from inside the scene (a room, a hall): most cameras stand
    inside the box of the scanned scene (the largest part above the ground: a room's walls and
    ceiling), below its top. Returns the decision and a sentence saying how it was made (level frame)."""
    if interest.scene is None:
        return False, "the object was given, not found: object"
    lo, hi = interest.scene
    p = fs.positions
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    n = int(inside.sum())
    kind = "interior" if 2 * n > len(p) else "object"
    return kind == "interior", f"{n} of {len(p)} cameras inside the box of the scanned scene: {kind}"
