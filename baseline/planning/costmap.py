"""The costmap of Eq. 5: 1 in free space, 2 to 99 in the inflation zone, infinite on obstacles."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import ndimage

from baseline.planning.errors import InvalidOptions

FREE_COST = 1.0
"""Cost of a free cell (Eq. 5)."""
LETHAL_COST = np.inf
"""Cost of an obstacle (lethal) cell (Eq. 5)."""


INFLATION_MODES = ("gradient", "exponential", "band")
"""How the inflation zone's cost falls with the distance to obstacles (``InflationOptions.mode``)."""


@dataclass(frozen=True)
class InflationOptions:
    """Inflation zone around obstacles (Sec. 2.4, Fig. 7).

    Attributes:
        mode: ``"gradient"`` (cost decreasing linearly with the distance to obstacles, Fig. 7a),
            ``"exponential"`` (nav2's inflation layer: ``max_cost`` one cell from an obstacle,
            decaying as ``exp(-decay * (d - cell))``, never below ``min_cost`` inside the zone) or
            ``"band"`` (a fixed cost, Fig. 7b).
        radius: width of the inflation zone, measured from obstacle cell centres [m].
        max_cost: gradient cost next to an obstacle (<= 99).
        min_cost: gradient cost at the outer edge of the zone (>= 2).
        band_cost: cost of every inflated cell in ``"band"`` mode (2 to 99).
        lethal_padding: cells closer than this to an obstacle are lethal too [m].
        decay: the ``"exponential"`` mode's decay rate [1/m] (nav2's ``cost_scaling_factor``).
    """

    mode: Literal["gradient", "exponential", "band"] = "gradient"
    radius: float = 0.10
    max_cost: float = 99.0
    min_cost: float = 2.0
    band_cost: float = 10.0
    lethal_padding: float = 0.0
    decay: float = 10.0

    def __post_init__(self) -> None:
        if self.mode not in INFLATION_MODES:
            raise InvalidOptions(f"InflationOptions.mode must be one of {INFLATION_MODES}, got {self.mode!r}")
        if not self.decay > 0.0:
            raise InvalidOptions(f"InflationOptions.decay must be > 0 [1/m], got {self.decay}")
        if self.radius < 0.0 or self.lethal_padding < 0.0:
            raise InvalidOptions("InflationOptions.radius and lethal_padding must be >= 0")
        for name in ("max_cost", "min_cost", "band_cost"):
            value = getattr(self, name)
            if not 2.0 <= value <= 99.0:
                raise InvalidOptions(f"InflationOptions.{name} must be in [2, 99], got {value}")
        if self.min_cost > self.max_cost:
            raise InvalidOptions("InflationOptions.min_cost must be <= max_cost")


class Costmap:
    """A 2-D cost grid (row = y, column = x) built from a boolean occupancy array.

    Args:
        occupied: ``(ny, nx)`` booleans, True on obstacles.
        resolution: cell size [m].
        origin: world ``(x, y)`` of the lower-left corner of cell (0, 0) [m].
        inflation: inflation zone; defaults to :class:`InflationOptions`.

    Raises:
        InvalidOptions: on an empty or non-2-D array or a non-positive resolution.
    """

    def __init__(
        self,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float] = (0.0, 0.0),
        inflation: InflationOptions | None = None,
    ) -> None:
        occupied = np.asarray(occupied, dtype=bool)
        if occupied.ndim != 2 or occupied.size == 0:
            raise InvalidOptions(f"occupied must be a non-empty 2-D array, got shape {occupied.shape}")
        if not resolution > 0.0:
            raise InvalidOptions(f"resolution must be > 0, got {resolution}")
        self.occupied = occupied.copy()
        self.occupied.setflags(write=False)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.inflation = inflation if inflation is not None else InflationOptions()
        self.cost = _compute_costs(self.occupied, self.resolution, self.inflation)
        self.cost.setflags(write=False)
        self._digest: str | None = None

    @classmethod
    def from_occupancy_grid(cls, grid: Any, inflation: InflationOptions | None = None) -> Costmap:
        """Build a costmap from an ``envs.maps.OccupancyGrid``-like object.

        Args:
            grid: any object with ``occupied`` ``(ny, nx)``, ``resolution`` [m] and ``origin`` [m].
            inflation: inflation zone.

        Returns:
            The costmap.
        """
        return cls(grid.occupied, grid.resolution, tuple(grid.origin), inflation)

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return self.cost.shape  # type: ignore[return-value]

    @property
    def lethal(self) -> np.ndarray:
        """Boolean ``(ny, nx)`` mask of the lethal cells."""
        return ~np.isfinite(self.cost)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World bounds ``(x_min, x_max, y_min, y_max)`` [m]."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return (x0, x0 + nx * self.resolution, y0, y0 + ny * self.resolution)

    @property
    def digest(self) -> str:
        """Content hash of the cost grid, geometry included (used to cache heuristics)."""
        if self._digest is None:
            h = hashlib.blake2b(digest_size=16)
            h.update(np.ascontiguousarray(self.cost).tobytes())
            h.update(repr((self.shape, self.resolution, self.origin)).encode())
            self._digest = h.hexdigest()
        return self._digest

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """Cell ``(col, row)`` containing a world point [m] (may be outside the grid)."""
        return (
            int(np.floor((x - self.origin[0]) / self.resolution)),
            int(np.floor((y - self.origin[1]) / self.resolution)),
        )

    def cell_centre(self, col: int, row: int) -> tuple[float, float]:
        """World coordinates of a cell centre [m]."""
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def contains_cell(self, col: int, row: int) -> bool:
        """Whether a cell index lies inside the grid."""
        ny, nx = self.shape
        return 0 <= col < nx and 0 <= row < ny


def _compute_costs(occupied: np.ndarray, resolution: float, options: InflationOptions) -> np.ndarray:
    cost = np.full(occupied.shape, FREE_COST)
    if not occupied.any():
        return cost
    dist = ndimage.distance_transform_edt(~occupied) * resolution
    zone = (dist > 0.0) & (dist <= options.radius)
    if options.mode == "band":
        cost[zone] = options.band_cost
    elif options.mode == "exponential":
        decayed = options.max_cost * np.exp(-options.decay * np.maximum(dist[zone] - resolution, 0.0))
        cost[zone] = np.round(np.maximum(decayed, options.min_cost))
    elif options.radius > 0.0:
        # Linear from max_cost at one cell from the obstacle to min_cost at the zone's outer edge.
        span = max(options.radius - resolution, 1e-12)
        frac = np.clip((dist[zone] - resolution) / span, 0.0, 1.0)
        cost[zone] = np.round(options.max_cost - frac * (options.max_cost - options.min_cost))
    cost[occupied | (dist < options.lethal_padding)] = LETHAL_COST
    return cost
