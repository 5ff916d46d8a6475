"""Compiled kernels on voxel grids and images (Numba, CPU): the Euclidean distance transform,
connected components and sliding-window minima and maxima.

They stand in for SciPy's ``ndimage`` where ``next`` needs them, so that a survey's call never
imports SciPy (about 0.5 s of its start-up) and runs faster:

:func:`distance_transform` is the exact transform of Felzenszwalb and Huttenlocher (2012): a
distance to the nearest zero along the first axis, then the lower envelope of parabolas along
each further axis. Squared distances are whole numbers of voxels until the last step, so the
result does not depend on the order of the passes; it is SciPy's ``distance_transform_edt`` to
within rounding of the last bit, several times faster. :func:`label_components` numbers the
26-connected components as ``ndimage.label`` does (in the order of their first voxel in C order);
:func:`window_min` and :func:`window_max` are ``minimum_filter``/``maximum_filter`` with a
constant border (van Herk and Gil-Werman: three comparisons a pixel, whatever the window), equal
to the bit. Compiled code is cached beside this file, as :mod:`nbvplan.raster_kernels`' is.
"""

from __future__ import annotations

import numba
import numpy as np

_FAR = 1e30
"""Squared distance standing for "no zero on this line yet"."""


@numba.njit(cache=True)
def _first_axis(mask, out):
    """``out[i, j, k]``: squared distance along axis 0 to the nearest False of ``mask``."""
    nx, ny, nz = mask.shape
    for j in range(ny):
        for k in range(nz):
            last = -1
            for i in range(nx):
                if not mask[i, j, k]:
                    last = i
                out[i, j, k] = _FAR if last < 0 else float((i - last) * (i - last))
            last = -1
            for i in range(nx - 1, -1, -1):
                if not mask[i, j, k]:
                    last = i
                if last >= 0:
                    d = float((last - i) * (last - i))
                    if d < out[i, j, k]:
                        out[i, j, k] = d


@numba.njit(cache=True)
def _envelope(f, n, out, v, z):
    """The lower envelope of the parabolas ``(q - p)**2 + f[p]`` at ``q = 0 .. n - 1``, into ``out``."""
    k = 0
    v[0] = 0
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(1, n):
        if f[q] >= _FAR:
            continue
        if f[v[k]] >= _FAR:  # every parabola so far is at infinity: this one replaces them
            v[k] = q
            continue
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        while s <= z[k]:
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        out[q] = _FAR if f[p] >= _FAR else (q - p) * (q - p) + f[p]


@numba.njit(cache=True)
def _last_axis(d2):
    """One envelope pass of the squared distances ``d2`` along its last axis, in place (any strides)."""
    nx, ny, n = d2.shape
    f = np.empty(n)
    out = np.empty(n)
    v = np.empty(n, np.int64)
    z = np.empty(n + 1)
    for i in range(nx):
        for j in range(ny):
            for q in range(n):
                f[q] = d2[i, j, q]
            _envelope(f, n, out, v, z)
            for q in range(n):
                d2[i, j, q] = out[q]


def distance_transform(mask: np.ndarray, spacing: float) -> np.ndarray:
    """``(X, Y, Z) float64``: distance from each voxel's centre to the centre of the nearest voxel
    where ``mask`` ``(X, Y, Z) bool`` is False (0 there), in units of ``spacing`` (the voxel edge);
    ``inf`` where ``mask`` holds no False at all."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 3:
        raise ValueError(f"distance_transform needs a 3-D mask, got shape {mask.shape}")
    d2 = np.empty(mask.shape, dtype=np.float64)
    if mask.size == 0:
        return d2
    _first_axis(mask, d2)
    _last_axis(np.swapaxes(d2, 1, 2))  # the second axis, through a view
    _last_axis(d2)
    far = d2 >= _FAR
    out = np.sqrt(d2) * float(spacing)
    out[far] = np.inf
    return out


@numba.njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True)
def _label26(mask, labels):
    nx, ny, nz = mask.shape
    parent = np.arange(nx * ny * nz)
    for x in range(nx):
        for y in range(ny):
            for z in range(nz):
                if not mask[x, y, z]:
                    continue
                i = (x * ny + y) * nz + z
                for dx in range(-1, 1):
                    for dy in range(-1, 2):
                        for dz in range(-1, 2):
                            if dx == 0 and (dy > 0 or (dy == 0 and dz >= 0)):
                                continue  # only the 13 neighbours before this voxel in C order
                            a, b, c = x + dx, y + dy, z + dz
                            if a < 0 or b < 0 or c < 0 or b >= ny or c >= nz or not mask[a, b, c]:
                                continue
                            ri, rj = _find(parent, i), _find(parent, (a * ny + b) * nz + c)
                            if ri < rj:
                                parent[rj] = ri
                            elif rj < ri:
                                parent[ri] = rj
    count = 0
    for x in range(nx):
        for y in range(ny):
            for z in range(nz):
                if not mask[x, y, z]:
                    labels[x, y, z] = 0
                    continue
                i = (x * ny + y) * nz + z
                r = _find(parent, i)
                if r == i:  # a component's least voxel: the first of it in C order
                    count += 1
                    labels[x, y, z] = count
                else:
                    labels[x, y, z] = labels[r // (ny * nz), (r // nz) % ny, r % nz]
    return count


def label_components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """``(X, Y, Z) int64`` label of the 26-connected component of each True voxel of ``mask``
    ``(X, Y, Z) bool`` (1, 2, ... in the order of the components' first voxel in C order; 0
    where False) and the number of components, as ``scipy.ndimage.label`` gives them."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 3:
        raise ValueError(f"label_components needs a 3-D mask, got shape {mask.shape}")
    labels = np.zeros(mask.shape, dtype=np.int64)
    if mask.size == 0:
        return labels, 0
    return labels, int(_label26(mask, labels))


@numba.njit(cache=True)
def _window_lines(img, r, cval, take_max, out):
    """Minimum (or maximum) of each row's window ``[j - r, j + r]``, ``cval`` outside, into ``out``."""
    h, w = img.shape
    size = 2 * r + 1
    n = w + 2 * r
    blocks = (n + size - 1) // size * size
    line = np.empty(blocks, img.dtype)
    g = np.empty(blocks, img.dtype)
    hh = np.empty(blocks, img.dtype)
    for i in range(h):
        for j in range(blocks):
            jj = j - r
            line[j] = img[i, jj] if 0 <= jj < w else cval
        for j in range(blocks):  # prefix extreme within each block of `size`, then suffix
            if j % size == 0:
                g[j] = line[j]
            else:
                g[j] = max(g[j - 1], line[j]) if take_max else min(g[j - 1], line[j])
        for j in range(blocks - 1, -1, -1):
            if j % size == size - 1:
                hh[j] = line[j]
            else:
                hh[j] = max(hh[j + 1], line[j]) if take_max else min(hh[j + 1], line[j])
        for j in range(w):  # the window [j, j + size) of the padded line
            a, b = hh[j], g[j + size - 1]
            out[i, j] = max(a, b) if take_max else min(a, b)


def _window(img: np.ndarray, radius: int, cval: float, take_max: bool) -> np.ndarray:
    img = np.ascontiguousarray(img)
    if img.ndim != 2 or radius < 0:
        raise ValueError(f"a window filter needs a 2-D image and a radius >= 0, got shape {img.shape} and {radius}")
    if radius == 0 or img.size == 0:
        return img.copy()
    c = img.dtype.type(cval)
    rows = np.empty_like(img)
    _window_lines(img, radius, c, take_max, rows)
    out = np.empty_like(img.T)
    _window_lines(np.ascontiguousarray(rows.T), radius, c, take_max, out)
    return np.ascontiguousarray(out.T)


def window_min(img: np.ndarray, radius: int, cval: float = 0.0) -> np.ndarray:
    """``(H, W)``, ``img``'s dtype: the least value of each ``(2 radius + 1)``-square window of
    ``img`` ``(H, W)`` (float), ``cval`` beyond the border (``scipy.ndimage.minimum_filter`` with
    ``mode="constant"``)."""
    return _window(img, radius, cval, False)


def window_max(img: np.ndarray, radius: int, cval: float = 0.0) -> np.ndarray:
    """As :func:`window_min`, the greatest value (``maximum_filter``)."""
    return _window(img, radius, cval, True)
