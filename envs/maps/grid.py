"""Occupancy grids rasterised from a map's obstacles.

Conventions: ``occupied[row, col]`` with ``row`` the y index and ``col`` the x index; cell
``(row, col)`` covers ``[x0 + col r, x0 + (col + 1) r) x [y0 + row r, y0 + (row + 1) r)`` where
``(x0, y0) = origin`` is the room's lower-left corner and ``r`` the resolution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from envs.errors import MapError
from envs.maps._polygons import circle_touch_mask, polygon_touch_mask


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A boolean occupancy grid of a room.

    Attributes:
        occupied: ``(ny, nx)`` read-only boolean array, True on obstacles and on the room's
            boundary cells (the walls); row = y index, col = x index.
        resolution: side of one square cell [m].
        origin: world (x, y) of the lower-left corner of cell (0, 0) [m].
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float]

    def __post_init__(self) -> None:
        occ = np.array(self.occupied, dtype=bool)
        if occ.ndim != 2 or min(occ.shape) < 1:
            raise MapError(
                f"OccupancyGrid.occupied must be a non-empty 2D (ny, nx) array, got shape {occ.shape}"
            )
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(
                f"OccupancyGrid.resolution must be a positive finite number [m], got {self.resolution}"
            )
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``: the number of rows (y) and columns (x)."""
        return self.occupied.shape  # type: ignore[return-value]

    def world_to_cell(self, x: float | np.ndarray, y: float | np.ndarray) -> tuple:
        """Cell indices containing world points (no bounds check).

        Args:
            x: world x [m], scalar or array.
            y: world y [m], scalar or array.

        Returns:
            ``(row, col)`` integer indices (numpy ints or arrays); may lie outside the grid.
        """
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution)
        return row.astype(int), col.astype(int)

    def cell_to_world(self, row: int | np.ndarray, col: int | np.ndarray) -> tuple:
        """World coordinates of cell centres.

        Args:
            row: y index, scalar or array.
            col: x index, scalar or array.

        Returns:
            ``(x, y)`` of the cell centres [m].
        """
        x = self.origin[0] + (np.asarray(col, dtype=float) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(row, dtype=float) + 0.5) * self.resolution
        return x, y

    def in_bounds(self, row: int | np.ndarray, col: int | np.ndarray) -> np.ndarray | bool:
        """Whether cell indices lie inside the grid."""
        ny, nx = self.shape
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < ny) & (col >= 0) & (col < nx)

    def is_occupied(self, x: float, y: float) -> bool:
        """Whether the cell containing a world point is occupied (outside the grid: True)."""
        row, col = self.world_to_cell(x, y)
        if not self.in_bounds(row, col):
            return True
        return bool(self.occupied[row, col])


def grid_shape(room: Sequence[float], resolution: float) -> tuple[int, int]:
    """Number of cells ``(ny, nx)`` that cover a room.

    Args:
        room: ``(x_min, y_min, x_max, y_max)`` [m].
        resolution: cell side [m], > 0.

    Returns:
        ``(ny, nx)``; the last row/column may extend past the room when its size is not a multiple.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapError(f"resolution must be a positive finite number [m], got {resolution}")
    nx = max(1, math.ceil((room[2] - room[0]) / resolution - 1e-9))
    ny = max(1, math.ceil((room[3] - room[1]) / resolution - 1e-9))
    return ny, nx


def rasterise(
    room: Sequence[float],
    boxes: Sequence[tuple[np.ndarray, tuple[float, float, float, float]]],
    circles: Sequence[tuple[float, float, float]],
    resolution: float,
    conservative: bool = False,
    walls: bool = True,
) -> OccupancyGrid:
    """Rasterise convex polygons and discs into an occupancy grid.

    Args:
        room: ``(x_min, y_min, x_max, y_max)`` [m].
        boxes: ``(corners, bounds)`` per polygon: ``(n, 2)`` counter-clockwise corners [m] and
            their ``(x_min, y_min, x_max, y_max)`` bounds [m].
        circles: ``(x, y, radius)`` per disc [m].
        resolution: cell side [m].
        conservative: False marks the cells whose centre lies inside a shape (the usual costmap
            rule); True marks every cell whose square overlaps a shape (an over-approximation used
            for collision checks that must never miss a contact).
        walls: mark the room's boundary cells (outer ring) as occupied.

    Returns:
        The grid, origin at the room's lower-left corner.
    """
    ny, nx = grid_shape(room, resolution)
    occ = np.zeros((ny, nx), dtype=bool)
    x0, y0 = float(room[0]), float(room[1])
    half = 0.5 * resolution if conservative else 0.0

    def window(bounds: Sequence[float]) -> tuple[slice, slice, np.ndarray, np.ndarray] | None:
        c0 = max(0, math.floor((bounds[0] - x0) / resolution) - 1)
        c1 = min(nx, math.ceil((bounds[2] - x0) / resolution) + 1)
        r0 = max(0, math.floor((bounds[1] - y0) / resolution) - 1)
        r1 = min(ny, math.ceil((bounds[3] - y0) / resolution) + 1)
        if c0 >= c1 or r0 >= r1:
            return None
        xs = x0 + (np.arange(c0, c1) + 0.5) * resolution
        ys = y0 + (np.arange(r0, r1) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys)
        return slice(r0, r1), slice(c0, c1), gx, gy

    for corners, bounds in boxes:
        win = window(bounds)
        if win is not None:
            rows, cols, gx, gy = win
            occ[rows, cols] |= polygon_touch_mask(corners, gx, gy, half)
    for cx, cy, radius in circles:
        win = window((cx - radius, cy - radius, cx + radius, cy + radius))
        if win is not None:
            rows, cols, gx, gy = win
            occ[rows, cols] |= circle_touch_mask(cx, cy, radius, gx, gy, half)
    if walls:
        occ[0, :] = occ[-1, :] = True
        occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occupied=occ, resolution=float(resolution), origin=(x0, y0))
