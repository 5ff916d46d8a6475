"""Compiled kernels on voxel grids (Numba, CPU): the Euclidean distance transform.

:func:`distance_transform` is the exact transform of Felzenszwalb and Huttenlocher (2012): a
distance to the nearest zero along the first axis, then the lower envelope of parabolas along
each further axis. Squared distances are whole numbers of voxels until the last step, so the
result does not depend on the order of the passes; it is SciPy's ``distance_transform_edt`` to
within rounding of the last bit, several times faster. Compiled code is cached beside this file,
as :mod:`nbvplan.raster_kernels`' is.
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
def _axis(d2, axis):
    """One envelope pass of the squared distances ``d2`` along ``axis`` (1 or 2), in place."""
    nx, ny, nz = d2.shape
    n = ny if axis == 1 else nz
    f = np.empty(n)
    out = np.empty(n)
    v = np.empty(n, np.int64)
    z = np.empty(n + 1)
    if axis == 1:
        for i in range(nx):
            for k in range(nz):
                for q in range(n):
                    f[q] = d2[i, q, k]
                _envelope(f, n, out, v, z)
                for q in range(n):
                    d2[i, q, k] = out[q]
    else:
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
    _axis(d2, 1)
    _axis(d2, 2)
    far = d2 >= _FAR
    out = np.sqrt(d2) * float(spacing)
    out[far] = np.inf
    return out
