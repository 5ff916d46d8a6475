"""Batched point splatting into many cameras at once (torch; CUDA when available).

Each reconstruction point is a voxel of edge ``voxel_size``; it covers the square of pixels its
voxel spans in the image (half-width ``0.5 * voxel_size * f / z`` pixels, at least half a pixel),
so a surface that was seen densely projects without false holes. A pixel ``(i, j)`` (centre at
``u = i, v = j``, OpenCV) is covered by a point at ``(u, v)`` with half-width ``s`` when
``|i - u| <= s`` and ``|j - v| <= s``.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .camera import Intrinsics

# torch is imported inside the functions that use it: importing this module (as the CLI does) stays fast.


def default_device():
    import torch

    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _footprints(points, voxel_size: float, poses, intrinsics: Intrinsics, device, max_pairs: int = 4_000_000, max_cams: int | None = None, near: float = 1e-3):
    """Per chunk of cameras, the pixel rectangle each point in front of a camera covers.

    Yields ``c0, c1, (cam, i0, i1, j0, j1, point, depth)``: tensors of one length with the camera
    index within the chunk, the inclusive column and row ranges (clipped to the image), the point
    index and its camera depth (float32, metres).
    """
    import torch

    pts = torch.as_tensor(np.asarray(points, dtype=np.float32), device=device)
    poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=device)
    step = max(1, max_pairs // max(len(pts), 1))
    if max_cams is not None:
        step = min(step, max_cams)
    for c0 in range(0, len(poses_t), step):
        c1 = min(len(poses_t), c0 + step)
        i0, i1, j0, j1, valid, z = _rectangles(pts, voxel_size, poses_t[c0:c1], intrinsics, near, with_depth=True)
        ci, pi = torch.nonzero(valid, as_tuple=True)
        yield c0, c1, (ci, i0[ci, pi], i1[ci, pi], j0[ci, pi], j1[ci, pi], pi, z[ci, pi])


def _rectangles(pts, voxel_size: float, poses_t, intrinsics: Intrinsics, near: float = 1e-3, with_depth: bool = False):
    """Inclusive pixel ranges ``(C, M) int64`` i0, i1, j0, j1 of each point's footprint in each camera,
    clipped to the image, and ``valid`` ``(C, M) bool`` (in front of the camera and overlapping it)."""
    import torch

    w, h = intrinsics.width, intrinsics.height
    fx, fy, cx, cy = intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy
    rot = poses_t[:, :3, :3]  # Cx3x3
    t = poses_t[:, :3, 3]  # Cx3
    cam = torch.bmm(pts[None, :, :].expand(len(t), -1, -1) - t[:, None, :], rot)  # CxMx3, camera frame
    z = cam[..., 2]
    zc = z.clamp_min(near)
    u = fx * cam[..., 0] / zc + cx
    v = fy * cam[..., 1] / zc + cy
    s = (0.5 * voxel_size * fx / zc).clamp_min(0.5)
    i0 = torch.ceil(u - s).clamp_(0, w).long()
    i1 = torch.floor(u + s).clamp_(-1, w - 1).long()
    j0 = torch.ceil(v - s).clamp_(0, h).long()
    j1 = torch.floor(v + s).clamp_(-1, h - 1).long()
    valid = (z > near) & (i0 <= i1) & (j0 <= j1)
    return (i0, i1, j0, j1, valid, z) if with_depth else (i0, i1, j0, j1, valid)


def splat(
    points: np.ndarray,
    voxel_size: float,
    poses: np.ndarray,
    intrinsics: Intrinsics,
    device=None,
    max_pairs: int = 4_000_000,
) -> Iterator[tuple[int, int, Iterator[tuple]]]:
    """Enumerate every (camera, pixel, point) a splatted point covers, in chunks of cameras.

    Parameters
    ----------
    points : (M, 3) float
        World points (voxel centres), metres.
    voxel_size : float
        Voxel edge, metres.
    poses : (C, 4, 4) float
        Camera-to-world matrices (OpenCV axes).
    max_pairs : int
        Bound on cameras x points handled at once (memory).

    Yields
    ------
    c0, c1 : int
        The chunk covers cameras ``c0 .. c1-1``.
    pieces : iterator of (cam, pixel, point, depth)
        Tensors of one length: camera index within the chunk (int64), flat pixel index
        ``j * W + i`` (int64), point index (int64) and the point's camera depth (float32, metres).
    """
    device = device or default_device()
    for c0, c1, fp in _footprints(points, voxel_size, poses, intrinsics, device, max_pairs):
        yield c0, c1, _pixels(fp, intrinsics.width)


def _pixels(fp, w: int):
    ci, i0, i1, j0, j1, pi, z = fp
    kx, ky = i1 - i0 + 1, j1 - j0 + 1
    for dy in range(int(ky.max()) if len(ky) else 0):
        row = ky > dy
        c_r, p_r, i_r, j_r, kx_r, d_r = ci[row], pi[row], i0[row], j0[row] + dy, kx[row], z[row]
        for dx in range(int(kx_r.max())):
            col = kx_r > dx
            yield c_r[col], j_r[col] * w + i_r[col] + dx, p_r[col], d_r[col]


class CoverageRaster:
    """Counts the pixels that splatted points cover, for many cameras at once.

    Each point's footprint is a pixel rectangle, so their union is found with a 2D difference
    array: four scatter-adds per point, two prefix sums per image, whatever the footprint sizes.
    Counts are int16 (a pixel would need 32768 overlapping footprints to overflow). The image
    buffers are allocated once and reused: fresh multi-megabyte buffers at every step cost more
    in page faults than the arithmetic.
    """

    def __init__(self, intrinsics: Intrinsics, device=None, max_cams: int = 16) -> None:
        self.intrinsics = intrinsics
        self.device = device or default_device()
        self.max_cams = max_cams
        self._buffers = None

    def _buf(self):
        import torch

        if self._buffers is None:
            k = self.intrinsics
            shape = (self.max_cams, k.height + 1, k.width + 1)
            # The difference buffer has one extra element at the end: the dump for invalid footprints.
            diff = torch.zeros(self.max_cams * shape[1] * shape[2] + 1, dtype=torch.int16, device=self.device)
            self._buffers = [diff[:-1].view(shape), diff] + [torch.zeros(shape, dtype=torch.int16, device=self.device) for _ in range(2)]
        return self._buffers

    def counts(self, points: np.ndarray, voxel_size: float, poses: np.ndarray) -> np.ndarray:
        """``(C,) int64`` number of covered pixels in each camera ``poses`` ``(C, 4, 4)``."""
        import torch

        k = self.intrinsics
        w, h = k.width, k.height
        row = w + 1
        stride = (h + 1) * row
        diff, flat, cum, grid = self._buf()
        dummy = self.max_cams * stride  # footprints outside the image land in this extra slot
        counts = np.zeros(len(poses), dtype=np.int64)
        pts = torch.as_tensor(np.asarray(points, dtype=np.float32), device=self.device)
        poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=self.device)
        for c0 in range(0, len(poses_t), self.max_cams):
            c1 = min(len(poses_t), c0 + self.max_cams)
            n = c1 - c0
            i0, i1, j0, j1, valid = _rectangles(pts, voxel_size, poses_t[c0:c1], k)
            base = (torch.arange(n, device=self.device) * stride)[:, None]
            top = torch.where(valid, base + j0 * row, dummy)
            bottom = torch.where(valid, base + (j1 + 1) * row, dummy)
            i0 = torch.where(valid, i0, 0)
            i1 = torch.where(valid, i1 + 1, 0)
            ones = torch.ones(top.numel(), dtype=torch.int16, device=self.device)
            flat.zero_()
            flat.scatter_add_(0, (top + i0).view(-1), ones)
            flat.scatter_add_(0, (top + i1).view(-1), -ones)
            flat.scatter_add_(0, (bottom + i0).view(-1), -ones)
            flat.scatter_add_(0, (bottom + i1).view(-1), ones)
            torch.cumsum(diff[:n], 1, out=cum[:n])
            torch.cumsum(cum[:n], 2, out=grid[:n])
            # Row h and column w of the prefix sums are zero, so counting the whole grid is exact.
            counts[c0:c1] = torch.count_nonzero(grid[:n].view(n, -1), dim=1).cpu().numpy()
        return counts


def coverage_counts(points: np.ndarray, voxel_size: float, poses: np.ndarray, intrinsics: Intrinsics, device=None) -> np.ndarray:
    """``(C,) int64`` number of pixels of each camera that the splatted points cover (see :class:`CoverageRaster`)."""
    return CoverageRaster(intrinsics, device).counts(points, voxel_size, poses)


def nearest_point_index(points: np.ndarray, voxel_size: float, poses: np.ndarray, intrinsics: Intrinsics, device=None, max_pairs: int = 4_000_000):
    """Z-buffer: ``(C, H, W) int64`` tensor, the index of the nearest covering point per pixel, -1 if none.

    Depth and point index are packed into one int64 (depth in micrometres above the index bits),
    so a single ``scatter_reduce(amin)`` keeps the nearest point of every pixel. The first pixel
    of every footprint is written for all points at once; only footprints wider than one pixel
    go through the per-offset loop.
    """
    import torch

    device = device or default_device()
    w, h = intrinsics.width, intrinsics.height
    npix = w * h
    m = len(points)
    out = torch.full((len(poses), npix), -1, dtype=torch.int64, device=device)
    if m == 0:
        return out.view(len(poses), h, w)
    bits = max(1, int(m).bit_length())
    top = (1 << (62 - bits)) - 1
    empty = torch.iinfo(torch.int64).max
    pts = torch.as_tensor(np.asarray(points, dtype=np.float32), device=device)
    poses_t = torch.as_tensor(np.asarray(poses, dtype=np.float32), device=device)
    point_ids = torch.arange(m, device=device)
    step = max(1, max_pairs // m)
    for c0 in range(0, len(poses_t), step):
        c1 = min(len(poses_t), c0 + step)
        n = c1 - c0
        i0, i1, j0, j1, valid, z = _rectangles(pts, voxel_size, poses_t[c0:c1], intrinsics, with_depth=True)
        key = ((z.double() * 1e6).long().clamp_(0, top) << bits) | point_ids[None, :]
        zbuf = torch.full((n * npix + 1,), empty, dtype=torch.int64, device=device)  # last slot: dump
        base = (torch.arange(n, device=device) * npix)[:, None]
        first = torch.where(valid, base + j0 * w + i0, n * npix)
        zbuf.scatter_reduce_(0, first.view(-1), key.view(-1), reduce="amin")
        wide = valid & ((i1 > i0) | (j1 > j0))
        ci, pi = torch.nonzero(wide, as_tuple=True)
        if len(ci):
            bi, ki = base[ci, 0], key[ci, pi]
            a0, a1, b0, b1 = i0[ci, pi], i1[ci, pi], j0[ci, pi], j1[ci, pi]
            for dy in range(int((b1 - b0).max()) + 1):
                for dx in range(int((a1 - a0).max()) + 1):
                    if dx == 0 and dy == 0:
                        continue
                    sel = (a0 + dx <= a1) & (b0 + dy <= b1)
                    zbuf.scatter_reduce_(0, bi[sel] + (b0[sel] + dy) * w + a0[sel] + dx, ki[sel], reduce="amin")
        zb = zbuf[:-1]
        out[c0:c1] = torch.where(zb == empty, -1, zb & ((1 << bits) - 1)).view(n, npix)
    return out.view(len(poses), h, w)
