"""Compiled per-frame loop of the mapping (numba), bit for bit the NumPy formulas it replaces.

Each depth frame's lifted points are binned into the grid; in NumPy that built a dozen temporaries
(0.86 ms per 320 x 240 frame measured, 0.54 ms with this loop). The lifting's matrix product stays
in NumPy (BLAS sums in its own order, and the episodes are chaotic enough that one last bit changes
a benchmark's outcome); the loop does the element-wise rest in one pass, the same IEEE operations
in the same order.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def bin_points(
    points,
    origin,
    resolution,
    bands,
    footprints,
    hits,
    free,
    log_odds,
    log_odds_steps,
):
    """Bins one image's lifted points into the grid counters (:meth:`OccupancyMapper.update`).

    A point inside the grid is an obstacle point when its height lies in the obstacle band, a
    ground point at or below the ground height, and dropped when it lies in one of the
    footprints. A cell with an obstacle point gets one hit, a cell with only ground points one free
    count (once per image), and the log-odds move by one step, clamped.

    Args:
        points: (3, M) float64 world points [m].
        origin: ``(x0, y0)`` of the grid's lower-left corner [m].
        resolution: cell size [m].
        bands: ``(obstacle_min_height, obstacle_max_height, ground_max_height)`` [m].
        footprints: (F, 6) rows ``(x, y, cos yaw, sin yaw, length / 2, width / 2)`` [m].
        hits: (ny, nx) int32 obstacle counts, updated in place.
        free: (ny, nx) int32 free counts, updated in place.
        log_odds: (ny, nx) float64 log-odds, updated in place.
        log_odds_steps: ``(hit step, free step, clamp)``.

    Returns:
        ``(n_points, n_obstacle, n_ground, n_excluded)`` point counts.
    """
    ny, nx = hits.shape
    ob_min, ob_max, ground_max = bands[0], bands[1], bands[2]
    mark = np.zeros(ny * nx, dtype=np.uint8)  # 1: ground seen, 2: obstacle seen (this image)
    touched = np.empty(points.shape[1], dtype=np.int64)
    n_touched = 0
    n_points = n_obstacle = n_ground = n_excluded = 0
    for k in range(points.shape[1]):
        px, py, pz = points[0, k], points[1, k], points[2, k]
        col = np.int64(np.floor((px - origin[0]) / resolution))
        row = np.int64(np.floor((py - origin[1]) / resolution))
        if col < 0 or col >= nx or row < 0 or row >= ny:
            continue
        obstacle = pz >= ob_min and pz <= ob_max
        ground = pz <= ground_max
        if not (obstacle or ground):
            continue
        excluded = False
        for f in range(footprints.shape[0]):
            dx, dy = px - footprints[f, 0], py - footprints[f, 1]
            c, s = footprints[f, 2], footprints[f, 3]
            if abs(c * dx + s * dy) <= footprints[f, 4] and abs(-s * dx + c * dy) <= footprints[f, 5]:
                excluded = True
                break
        if excluded:
            n_excluded += 1
            continue
        n_points += 1
        cell = row * nx + col
        if mark[cell] == 0:
            touched[n_touched] = cell
            n_touched += 1
        if obstacle:
            n_obstacle += 1
            mark[cell] = 2
        if ground:
            n_ground += 1
            if mark[cell] == 0:
                mark[cell] = 1
    hit_step, free_step, clamp = log_odds_steps[0], log_odds_steps[1], log_odds_steps[2]
    hits_flat, free_flat, lo_flat = hits.reshape(-1), free.reshape(-1), log_odds.reshape(-1)
    for k in range(n_touched):
        cell = touched[k]
        if mark[cell] == 2:
            hits_flat[cell] += 1
            lo_flat[cell] = min(max(lo_flat[cell] + hit_step, -clamp), clamp)
        else:
            free_flat[cell] += 1
            lo_flat[cell] = min(max(lo_flat[cell] + free_step, -clamp), clamp)
    return n_points, n_obstacle, n_ground, n_excluded
