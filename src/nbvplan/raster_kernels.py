"""Compiled kernels behind :mod:`nbvplan.raster` and :mod:`nbvplan.features` (Numba, CPU).

Every kernel works on a range of cameras and writes only their rows of its outputs, releasing the
GIL (``nogil``); :func:`run` splits the cameras among threads, so results do not depend on their
number (Numba's own ``parallel=True`` compiled four times slower on first use). The arithmetic of
the projection is float32 and follows the order of the torch code it replaced term by term
(``cam = (p - t) @ R``, then ``u = fx * x / z + cx``), so the footprints and the z-buffer are the
same as before to the bit; the per-cell statistics are summed in float64.

Compiled code is cached beside this file (``cache=True``): the first call after an install
compiles the kernels once (about 8 s on the 2-core machine); later processes load them.

Import this module only where a kernel is called: importing Numba costs about 0.4 s, which the
CLI's start-up must not pay.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

NEAR = np.float32(1e-3)
"""Points nearer than this camera depth (metres) are not drawn."""

EMPTY_KEY = np.iinfo(np.int64).max


@numba.njit(cache=True, inline="always")
def _camera_point(pts, m, rot, t):
    dx = pts[m, 0] - t[0]
    dy = pts[m, 1] - t[1]
    dz = pts[m, 2] - t[2]
    x = dx * rot[0, 0] + dy * rot[1, 0] + dz * rot[2, 0]
    y = dx * rot[0, 1] + dy * rot[1, 1] + dz * rot[2, 1]
    z = dx * rot[0, 2] + dy * rot[1, 2] + dz * rot[2, 2]
    return x, y, z


@numba.njit(cache=True, inline="always")
def _footprint(x, y, z, half, fx, fy, cx, cy, w, h):
    """Inclusive pixel ranges i0, i1, j0, j1 of a point's square footprint, clipped to the image."""
    zc = z if z > NEAR else NEAR
    u = fx * x / zc + cx
    v = fy * y / zc + cy
    s = half / zc
    if s < np.float32(0.5):
        s = np.float32(0.5)
    i0 = min(max(np.ceil(u - s), np.float32(0)), np.float32(w))
    i1 = min(max(np.floor(u + s), np.float32(-1)), np.float32(w - 1))
    j0 = min(max(np.ceil(v - s), np.float32(0)), np.float32(h))
    j1 = min(max(np.floor(v + s), np.float32(-1)), np.float32(h - 1))
    return int(i0), int(i1), int(j0), int(j1)


@numba.njit(cache=True)
def _zbuffer(pts, pose, half, fx, fy, cx, cy, w, h, bits, keys):
    """Fill ``keys`` (h*w,) int64 with the least (depth in micrometres << bits | point index) per pixel."""
    rot = pose[:3, :3]
    t = pose[:3, 3]
    top = (np.int64(1) << (62 - bits)) - 1
    keys[:] = EMPTY_KEY
    for m in range(pts.shape[0]):
        x, y, z = _camera_point(pts, m, rot, t)
        if not z > NEAR:
            continue
        i0, i1, j0, j1 = _footprint(x, y, z, half, fx, fy, cx, cy, w, h)
        if i0 > i1 or j0 > j1:
            continue
        q = min(max(np.int64(np.float64(z) * 1e6), np.int64(0)), top)
        key = (q << bits) | m
        for j in range(j0, j1 + 1):
            for i in range(i0 + j * w, i1 + j * w + 1):
                if key < keys[i]:
                    keys[i] = key


def threads() -> int:
    """Threads the kernels use: ``OMP_NUM_THREADS`` when set (worker processes set 1), else the CPUs this process may run on."""
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run(kernel, count: int, *args) -> None:
    """Call ``kernel(c0, c1, *args)`` over cameras ``0 .. count-1`` in contiguous chunks, one per thread."""
    n = min(threads(), count)
    if n <= 1:
        kernel(0, count, *args)
        return
    bounds = np.linspace(0, count, n + 1).astype(int)
    with ThreadPoolExecutor(n) as pool:
        for f in [pool.submit(kernel, int(a), int(b), *args) for a, b in zip(bounds[:-1], bounds[1:])]:
            f.result()


def nearest_points(pts, poses, half, fx, fy, cx, cy, w, h, bits):
    """``(C, h*w) int64``: the nearest covering point's index per pixel, -1 where none."""
    out = np.full((poses.shape[0], h * w), -1, np.int64)
    run(_nearest_points, poses.shape[0], pts, poses, half, fx, fy, cx, cy, w, h, bits, out)
    return out


@numba.njit(cache=True, nogil=True)
def _nearest_points(c0, c1, pts, poses, half, fx, fy, cx, cy, w, h, bits, out):
    low = (np.int64(1) << bits) - 1
    keys = np.empty(h * w, np.int64)
    for c in range(c0, c1):
        _zbuffer(pts, poses[c], half, fx, fy, cx, cy, w, h, bits, keys)
        for k in range(h * w):
            if keys[k] != EMPTY_KEY:
                out[c, k] = keys[k] & low


def covered_pixels(pts, poses, half, fx, fy, cx, cy, w, h):
    """``(C,) int64``: pixels of each camera that some point's footprint covers."""
    out = np.zeros(poses.shape[0], np.int64)
    run(_covered_pixels, poses.shape[0], pts, poses, half, fx, fy, cx, cy, w, h, out)
    return out


@numba.njit(cache=True, nogil=True)
def _covered_pixels(c0, c1, pts, poses, half, fx, fy, cx, cy, w, h, out):
    img = np.empty(h * w, np.uint8)
    for c in range(c0, c1):
        rot = poses[c, :3, :3]
        t = poses[c, :3, 3]
        img[:] = 0
        for m in range(pts.shape[0]):
            x, y, z = _camera_point(pts, m, rot, t)
            if not z > NEAR:
                continue
            i0, i1, j0, j1 = _footprint(x, y, z, half, fx, fy, cx, cy, w, h)
            for j in range(j0, j1 + 1):
                img[i0 + j * w : i1 + j * w + 1] = 1
        out[c] = np.count_nonzero(img)


@numba.njit(cache=True)
def _cross(ox, oy, ax, ay, bx, by):
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@numba.njit(cache=True)
def _hull(covered, h, w):
    """(empty pixels inside, empty pixels outside) the convex hull of the covered pixels of one image.

    ``covered`` is ``(h*w,) bool``. The hull is that of each row's first and last covered pixel
    (monotone chain on integer coordinates, collinear points dropped); a hull with no area holds
    nothing. Each row's stretch inside it is read off the hull's edges.
    """
    first = np.full(h, -1, np.int64)
    last = np.full(h, -1, np.int64)
    row_empty = np.zeros((h, w + 1), np.int64)  # prefix counts of empty pixels per row
    total = 0
    for j in range(h):
        acc = 0
        for i in range(w):
            if covered[j * w + i]:
                if first[j] < 0:
                    first[j] = i
                last[j] = i
            else:
                acc += 1
            row_empty[j, i + 1] = acc
        total += acc
    n = 0
    for j in range(h):
        if first[j] >= 0:
            n += 1 if last[j] == first[j] else 2
    if n == 0:
        return 0, total
    # Row by row, first then last: sorted by (y, x), so the monotone chain runs on (y, x) coordinates
    # (the mirror image of the hull in (x, y): the same vertices, no sort needed).
    py = np.empty(n, np.int64)
    px = np.empty(n, np.int64)
    n = 0
    for j in range(h):
        if first[j] >= 0:
            py[n], px[n] = j, first[j]
            n += 1
            if last[j] != first[j]:
                py[n], px[n] = j, last[j]
                n += 1
    hy = np.empty(2 * n, np.int64)
    hx = np.empty(2 * n, np.int64)
    k = 0
    for q in range(n):  # lower chain
        while k >= 2 and _cross(hy[k - 2], hx[k - 2], hy[k - 1], hx[k - 1], py[q], px[q]) <= 0:
            k -= 1
        hy[k], hx[k] = py[q], px[q]
        k += 1
    lower = k
    for q in range(n - 2, -1, -1):  # upper chain
        while k > lower and _cross(hy[k - 2], hx[k - 2], hy[k - 1], hx[k - 1], py[q], px[q]) <= 0:
            k -= 1
        hy[k], hx[k] = py[q], px[q]
        k += 1
    k -= 1  # the last point is the first again
    if k < 3:  # a point or a line
        return 0, total
    lo = np.full(h, np.inf)
    hi = np.full(h, -np.inf)
    for e in range(k):
        x1, y1 = hx[e], hy[e]
        x2, y2 = hx[(e + 1) % k], hy[(e + 1) % k]
        if y1 == y2:
            lo[y1] = min(lo[y1], x1, x2)
            hi[y1] = max(hi[y1], x1, x2)
            continue
        for y in range(min(y1, y2), max(y1, y2) + 1):
            x = x1 + (x2 - x1) * (y - y1) / (y2 - y1)
            lo[y] = min(lo[y], x)
            hi[y] = max(hi[y], x)
    holes = 0
    for y in range(h):
        if np.isfinite(lo[y]):
            a = int(min(max(np.ceil(lo[y] - 1e-9), 0.0), w))
            b = int(min(max(np.floor(hi[y] + 1e-9), -1.0), w - 1))
            if b >= a:
                holes += row_empty[y, b + 1] - row_empty[y, a]
    return holes, total - holes


def hull_counts(covered, h, w):
    """``(C, 2) int64`` empty pixels inside and outside the hull of each ``(C, h*w) bool`` mask."""
    out = np.zeros((covered.shape[0], 2), np.int64)
    run(_hull_counts, covered.shape[0], covered, h, w, out)
    return out


@numba.njit(cache=True, nogil=True)
def _hull_counts(c0, c1, covered, h, w, out):
    for c in range(c0, c1):
        out[c, 0], out[c, 1] = _hull(covered[c], h, w)


@numba.njit(cache=True)
def _cells(nearest, pts, nrm, vis, pose, dist, r, g, out):
    """Pool one camera's z-buffer into ``out`` (11, g, g) float32: 5 means, covered share, 5 variances.

    The five per-pixel features are the nearest point's normal in the camera frame (3), its
    visibility share (1) and its camera depth over ``dist`` (1).
    """
    rot = pose[:3, :3]
    t = pose[:3, 3]
    k = r // g
    s = np.zeros((5, g, g))
    q = np.zeros((5, g, g))
    n = np.zeros((g, g))
    f = np.empty(5)
    for j in range(r):
        gj = j // k
        for i in range(r):
            m = nearest[j * r + i]
            if m < 0:
                continue
            gi = i // k
            for a in range(3):
                f[a] = nrm[m, 0] * rot[0, a] + nrm[m, 1] * rot[1, a] + nrm[m, 2] * rot[2, a]
            f[3] = vis[m]
            f[4] = ((pts[m, 0] - t[0]) * rot[0, 2] + (pts[m, 1] - t[1]) * rot[1, 2] + (pts[m, 2] - t[2]) * rot[2, 2]) / dist
            n[gj, gi] += 1.0
            for a in range(5):
                s[a, gj, gi] += f[a]
                q[a, gj, gi] += f[a] * f[a]
    for gj in range(g):
        for gi in range(g):
            cnt = n[gj, gi]
            out[5, gj, gi] = cnt / (k * k)
            if cnt > 0:
                for a in range(5):
                    mean = s[a, gj, gi] / cnt
                    out[a, gj, gi] = mean
                    out[6 + a, gj, gi] = max(q[a, gj, gi] / cnt - mean * mean, 0.0)


def view_cells(pts32, pts, nrm, vis, poses32, poses, dist, half, fx, fy, cx, cy, r, g, bits):
    """VIN's pooled grids ``(C, 11, g, g) float32`` and hull counts ``(C, 2) int64`` of every camera.

    ``pts32``/``poses32`` are the float32 copies the z-buffer projects; ``pts``/``poses`` the
    float64 ones the features are computed from.
    """
    grid = np.zeros((poses.shape[0], 11, g, g), np.float32)
    empty = np.zeros((poses.shape[0], 2), np.int64)
    run(_view_cells, poses.shape[0], pts32, pts, nrm, vis, poses32, poses, dist, half, fx, fy, cx, cy, r, g, bits, grid, empty)
    return grid, empty


@numba.njit(cache=True, nogil=True)
def _view_cells(c0, c1, pts32, pts, nrm, vis, poses32, poses, dist, half, fx, fy, cx, cy, r, g, bits, grid, empty):
    low = (np.int64(1) << bits) - 1
    keys = np.empty(r * r, np.int64)
    nearest = np.empty(r * r, np.int64)
    for c in range(c0, c1):
        _zbuffer(pts32, poses32[c], half, fx, fy, cx, cy, r, r, bits, keys)
        for k in range(r * r):
            nearest[k] = -1 if keys[k] == EMPTY_KEY else keys[k] & low
        _cells(nearest, pts, nrm, vis, poses[c], dist[c], r, g, grid[c])
        empty[c, 0], empty[c, 1] = _hull(nearest >= 0, r, r)
