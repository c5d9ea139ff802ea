"""Compiled per-frame loop of the mapping (numba).

Each depth frame's lifted points are binned into the grid, and, with free-space carving, the low
end of each point's ray marks the cells it crosses as seen free. In NumPy the binning alone built
a dozen temporaries (0.86 ms per 320 x 240 frame, 0.54 ms with this loop). The lifting's matrix
product stays in NumPy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIZE_EXEMPT = "numba kernels"

_GROUND = np.uint8(1)  # the cell saw a ground point or a carving ray this image
_OBSTACLE = np.uint8(2)  # the cell saw at least ``min_cell_points`` obstacle points this image


@njit(cache=True)
def _carve(
    cam, px, py, pz, carve_height, origin, resolution, nx, ny, end_cell, mark, count, touched, n_touched
):
    """Marks the cells the ray from ``cam`` to ``(px, py, pz)`` crosses below ``carve_height``.

    Only the ray's stretch below ``carve_height`` proves a cell empty (a ray higher up may pass
    over a low obstacle). The end cell is left to the point itself. Returns the new ``n_touched``.
    """
    cz = cam[2]
    if cz <= pz:
        return n_touched
    s0 = 0.0 if cz <= carve_height else (cz - carve_height) / (cz - pz)
    if s0 >= 1.0:
        return n_touched
    dx, dy = px - cam[0], py - cam[1]
    steps = np.int64(np.ceil((1.0 - s0) * np.hypot(dx, dy) / (0.5 * resolution)))
    for k in range(steps):
        s = s0 + (1.0 - s0) * k / max(steps, 1)
        col = np.int64(np.floor((cam[0] + s * dx - origin[0]) / resolution))
        row = np.int64(np.floor((cam[1] + s * dy - origin[1]) / resolution))
        if col < 0 or col >= nx or row < 0 or row >= ny:
            continue
        cell = row * nx + col
        if cell == end_cell:
            continue
        if mark[cell] == 0:
            if count[cell] == 0:
                touched[n_touched] = cell
                n_touched += 1
            mark[cell] = _GROUND
    return n_touched


@njit(cache=True)
def bin_points(  # long: one compiled (numba) loop
    points,
    origin,
    resolution,
    bands,
    footprints,
    hits,
    free,
    log_odds,
    log_odds_steps,
    camera,
    carve_height,
    min_cell_points,
):
    """Bins one image's lifted points into the grid counters (:meth:`OccupancyMapper.update`).

    A point inside the grid is an obstacle point when its height lies in the obstacle band, a
    ground point at or below the ground height, and dropped when it lies in one of the
    footprints. A cell with ``min_cell_points`` obstacle points or more gets one hit; a cell with
    fewer, but ground points or a carving ray, one free count (once per image); the log-odds move
    by one step, clamped.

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
        camera: (3,) the camera's world position [m].
        carve_height: rays carve free space below this height [m]; <= 0: no carving.
        min_cell_points: obstacle points a cell needs in one image for a hit.

    Returns:
        ``(n_points, n_obstacle, n_ground, n_excluded)`` point counts.
    """
    ny, nx = hits.shape
    ob_min, ob_max, ground_max = bands[0], bands[1], bands[2]
    mark = np.zeros(ny * nx, dtype=np.uint8)
    count = np.zeros(ny * nx, dtype=np.int32)  # obstacle points per cell, this image
    touched = np.empty(ny * nx, dtype=np.int64)  # each cell at most once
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
        if mark[cell] == 0 and count[cell] == 0:
            touched[n_touched] = cell
            n_touched += 1
        if obstacle:
            n_obstacle += 1
            count[cell] += 1
            if count[cell] >= min_cell_points:
                mark[cell] = _OBSTACLE
        if ground:
            n_ground += 1
            if mark[cell] == 0:
                mark[cell] = _GROUND
        if carve_height > 0.0:
            n_touched = _carve(camera, px, py, pz, carve_height, origin, resolution, nx, ny, cell, mark,
                               count, touched, n_touched)  # fmt: skip
    hit_step, free_step, clamp = log_odds_steps[0], log_odds_steps[1], log_odds_steps[2]
    hits_flat, free_flat, lo_flat = hits.reshape(-1), free.reshape(-1), log_odds.reshape(-1)
    for k in range(n_touched):
        cell = touched[k]
        if mark[cell] == _OBSTACLE:
            hits_flat[cell] += 1
            lo_flat[cell] = min(max(lo_flat[cell] + hit_step, -clamp), clamp)
        elif mark[cell] == _GROUND:
            free_flat[cell] += 1
            lo_flat[cell] = min(max(lo_flat[cell] + free_step, -clamp), clamp)
    return n_points, n_obstacle, n_ground, n_excluded


@njit(cache=True)
def hidden_pixels(depth, intrinsics, rotation, translation, footprints, min_height):
    """Pixels whose lifted point lies inside a footprint above ``min_height`` (:func:`footprint_pixel_mask`).

    One pass over the pixels: a pixel's point is ``R [(u - cx) / fx, (v - cy) / fy, 1] z + t`` in
    the ground frame; in NumPy the same test built seven (3, H*W) products per image.

    Args:
        depth: (H, W) float32 planar depth [m], 0 where nothing was hit (the point is then the
            camera's own position).
        intrinsics: ``(fx, fy, cx, cy)`` [px].
        rotation: (3, 3) the camera's rotation in the ground frame.
        translation: (3,) the camera's position in the ground frame [m].
        footprints: (F, 6) rows ``(x, y, cos yaw, sin yaw, length / 2, width / 2)`` [m].
        min_height: points at or below this height are floor [m].

    Returns:
        (H, W) bool, True where hidden.
    """
    h, w = depth.shape
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    hidden = np.zeros((h, w), dtype=np.bool_)
    R, t = rotation, translation
    # the footprints' common bounding box: most points (walls, obstacles) fail it at once
    x_lo = y_lo = np.inf
    x_hi = y_hi = -np.inf
    for f in range(footprints.shape[0]):
        r = np.hypot(footprints[f, 4], footprints[f, 5])
        x_lo, x_hi = min(x_lo, footprints[f, 0] - r), max(x_hi, footprints[f, 0] + r)
        y_lo, y_hi = min(y_lo, footprints[f, 1] - r), max(y_hi, footprints[f, 1] + r)
    for v in range(h):
        ry = (v - cy) / fy
        for u in range(w):
            z = np.float64(depth[v, u])
            rx = (u - cx) / fx
            pz = (R[2, 0] * rx + R[2, 1] * ry + R[2, 2]) * z + t[2]
            if pz <= min_height:
                continue
            px = (R[0, 0] * rx + R[0, 1] * ry + R[0, 2]) * z + t[0]
            py = (R[1, 0] * rx + R[1, 1] * ry + R[1, 2]) * z + t[1]
            if px < x_lo or px > x_hi or py < y_lo or py > y_hi:
                continue
            for f in range(footprints.shape[0]):
                dx, dy = px - footprints[f, 0], py - footprints[f, 1]
                c, s = footprints[f, 2], footprints[f, 3]
                if abs(c * dx + s * dy) <= footprints[f, 4] and abs(-s * dx + c * dy) <= footprints[f, 5]:
                    hidden[v, u] = True
                    break
    return hidden
