"""The pair's occupancy map for the planner: both head cameras' grid, the pair's own place free."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baseline.perception.mapping import Footprint, MappingOptions, OccupancyMapper, pair_footprints


class PairMap:
    """One occupancy grid fed by both head cameras, and the cells the pair has stood on.

    Args:
        centre: the grid's centre in the map frame [m].
        size: the square grid's side [m].
        options: the mapper's options (its resolution is replaced by ``resolution``).
        resolution: cell size, the planner's [m].
        self_margin: margin around the pair's footprint cleared from the planner's map [m].
        inflation: the costmap's inflation zone (None: ``InflationOptions()``).
    """

    def __init__(
        self,
        centre: np.ndarray,
        size: float,
        options: MappingOptions,
        resolution: float,
        self_margin: float,
        inflation: Any = None,
    ) -> None:
        if options.resolution != resolution:
            options = MappingOptions(**{**options.__dict__, "resolution": resolution})
        n = int(math.ceil(size / resolution))
        origin = (centre[0] - 0.5 * n * resolution, centre[1] - 0.5 * n * resolution)
        self.mapper = OccupancyMapper((n, n), origin, options)
        self.self_margin = self_margin
        self.inflation = inflation
        ny, nx = self.mapper.shape
        xs = self.mapper.origin[0] + (np.arange(nx) + 0.5) * resolution
        ys = self.mapper.origin[1] + (np.arange(ny) + 0.5) * resolution
        self._cell_centres = np.meshgrid(xs, ys)
        self.traversed = np.zeros((ny, nx), dtype=bool)

    def costmap(self, poses: tuple[np.ndarray, np.ndarray]) -> Any:
        """The planner's costmap from the grid; where the pair stands (``poses``) is free space."""
        from baseline.planning import Costmap

        grid = self.mapper.grid()
        occupied = grid.occupied & ~self.traversed
        occupied &= ~self.footprint_cells(pair_footprints(*poses, margin=self.self_margin))
        return Costmap(occupied, grid.resolution, tuple(grid.origin), self.inflation)

    def mark_traversed(self, poses: tuple[np.ndarray, np.ndarray]) -> None:
        """Where the pair stands is free space: it cannot hold an obstacle (static obstacles)."""
        self.traversed |= self.footprint_cells(pair_footprints(*poses, margin=0.0))

    def footprint_cells(self, footprints: Sequence[Footprint]) -> np.ndarray:
        """Grid cells whose centres lie in any footprint (tested in the pair's bounding window)."""
        out = np.zeros(self.traversed.shape, dtype=bool)
        xs, ys = self._cell_centres
        res = self.mapper.options.resolution
        x0, y0 = self.mapper.origin
        ny, nx = out.shape
        for fp in footprints:
            r = 0.5 * math.hypot(fp.length, fp.width)
            c0, c1 = int(max((fp.x - r - x0) / res, 0)), int(min((fp.x + r - x0) / res + 1, nx))
            r0, r1 = int(max((fp.y - r - y0) / res, 0)), int(min((fp.y + r - y0) / res + 1, ny))
            if c0 < c1 and r0 < r1:
                out[r0:r1, c0:c1] |= fp.contains(xs[r0:r1, c0:c1], ys[r0:r1, c0:c1])
        return out
