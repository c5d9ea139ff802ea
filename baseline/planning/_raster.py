"""Numba rasterisation of oriented rectangles onto grid cells.

A cell counts as covered when its centre lies inside the rectangle grown by half a cell along the
rectangle's own axes: exact for axis-aligned rectangles, a close approximation otherwise.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def raster_rectangles(rects: np.ndarray, res: float) -> np.ndarray:
    """Cells covered by a set of rectangles.

    Args:
        rects: ``(M, 5)`` rows ``(cx, cy, yaw, half_length, half_width)`` [m, m, rad, m, m] in a frame
            whose origin is the centre of cell (0, 0).
        res: cell size [m].

    Returns:
        ``(N, 2)`` int64 cell offsets ``(di, dj)``, sorted by ``dj`` then ``di``, without duplicates.
    """
    m = rects.shape[0]
    if m == 0:
        return np.zeros((0, 2), dtype=np.int64)
    imin = 1 << 40
    imax = -(1 << 40)
    jmin = 1 << 40
    jmax = -(1 << 40)
    for r in range(m):
        ext = abs(rects[r, 3]) + abs(rects[r, 4]) + res
        i0 = int(np.floor((rects[r, 0] - ext) / res))
        i1 = int(np.ceil((rects[r, 0] + ext) / res))
        j0 = int(np.floor((rects[r, 1] - ext) / res))
        j1 = int(np.ceil((rects[r, 1] + ext) / res))
        imin = min(imin, i0)
        imax = max(imax, i1)
        jmin = min(jmin, j0)
        jmax = max(jmax, j1)
    nw = imax - imin + 1
    nh = jmax - jmin + 1
    mask = np.zeros((nh, nw), dtype=np.bool_)
    half = 0.5 * res - 1e-9
    for r in range(m):
        cx = rects[r, 0]
        cy = rects[r, 1]
        c = np.cos(rects[r, 2])
        s = np.sin(rects[r, 2])
        hl = rects[r, 3] + half
        hw = rects[r, 4] + half
        ex = abs(c) * hl + abs(s) * hw
        ey = abs(s) * hl + abs(c) * hw
        i0 = int(np.floor((cx - ex) / res))
        i1 = int(np.ceil((cx + ex) / res))
        j0 = int(np.floor((cy - ey) / res))
        j1 = int(np.ceil((cy + ey) / res))
        for j in range(j0, j1 + 1):
            dy = j * res - cy
            for i in range(i0, i1 + 1):
                dx = i * res - cx
                along = dx * c + dy * s
                perp = -dx * s + dy * c
                if abs(along) <= hl and abs(perp) <= hw:
                    mask[j - jmin, i - imin] = True
    count = 0
    for j in range(nh):
        for i in range(nw):
            if mask[j, i]:
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    n = 0
    for j in range(nh):
        for i in range(nw):
            if mask[j, i]:
                out[n, 0] = i + imin
                out[n, 1] = j + jmin
                n += 1
    return out


@njit(cache=True)
def first_blocked_sample(rects: np.ndarray, res: float, lethal: np.ndarray) -> tuple[int, int, int]:
    """First sample whose rasterised footprint leaves the grid or touches a lethal cell.

    Each sample's cells are those of :func:`raster_rectangles`, scanned in its order; a cell off the
    grid is reported before a lethal one (as ``replanning.first_collision`` always did).

    Args:
        rects: ``(K, M, 5)`` rectangles of each sample, in the grid frame of :func:`raster_rectangles`.
        res: cell size [m].
        lethal: ``(ny, nx)`` lethal cells.

    Returns:
        ``(sample, col, row)``, or ``(-1, 0, 0)`` when every sample is clear.
    """
    ny, nx = lethal.shape
    for k in range(rects.shape[0]):
        cells = raster_rectangles(rects[k], res)
        for n in range(cells.shape[0]):
            i, j = cells[n, 0], cells[n, 1]
            if i < 0 or i >= nx or j < 0 or j >= ny:
                return k, i, j
        for n in range(cells.shape[0]):
            i, j = cells[n, 0], cells[n, 1]
            if lethal[j, i]:
                return k, i, j
    return -1, 0, 0
