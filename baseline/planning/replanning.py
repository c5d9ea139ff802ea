"""Collision monitoring of a trajectory and splicing of a replanned path (Sec. 5.2).

The walking stage keeps the next footsteps (two steps of the ZMP preview) unchanged. The planner's
part: plan from a lattice state ahead on the trajectory to the goal (reusing the goal's Dijkstra
grid), splice the new path after the kept prefix, and tell whether the spliced trajectory collides,
in which case the robots must stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from baseline.planning._raster import first_blocked_sample, raster_rectangles
from baseline.planning.costmap import Costmap
from baseline.planning.footprint import FootprintOptions, footprint_rectangles
from baseline.planning.trajectory import Trajectory

if TYPE_CHECKING:
    from baseline.planning.results import PlanResult


class CollisionReport(NamedTuple):
    """The first sample of a trajectory whose footprint touches a lethal cell or leaves the map.

    Attributes:
        index: sample index.
        time: sample time [s].
        cell: the offending cell ``(col, row)`` (may lie outside the map).
    """

    index: int
    time: float
    cell: tuple[int, int]


def footprint_cells(config: np.ndarray, costmap: Costmap, footprint: FootprintOptions) -> np.ndarray:
    """Map cells ``(N, 2)`` (col, row) covered by the footprint of one configuration.

    Args:
        config: configuration ``(5,)`` (see :mod:`baseline.planning.footprint`).
        costmap: the map whose cells are used.
        footprint: system dimensions.
    """
    rects = footprint_rectangles(np.asarray(config, float), footprint).reshape(-1, 5).copy()
    res = costmap.resolution
    rects[:, 0] -= costmap.origin[0] + 0.5 * res
    rects[:, 1] -= costmap.origin[1] + 0.5 * res
    return raster_rectangles(rects, res)


def first_collision(
    trajectory: Trajectory, costmap: Costmap, footprint: FootprintOptions | None = None, start_index: int = 0
) -> CollisionReport | None:
    """First sample, from ``start_index`` on, whose footprint touches a lethal cell.

    Args:
        trajectory: the trajectory to check (its samples are at most a few mm apart).
        costmap: the current costmap.
        footprint: system dimensions (defaults to :class:`FootprintOptions`).
        start_index: first sample to check.

    Returns:
        The first collision, or None if the rest of the trajectory is clear.
    """
    footprint = footprint if footprint is not None else FootprintOptions()
    first = max(start_index, 0)
    if first >= len(trajectory):
        return None
    # All samples' rectangles at once (the same values as one sample at a time), then one compiled
    # scan that rasterises each sample and stops at the first blocked one.
    configs = np.asarray(trajectory.configs[first:], dtype=float)
    rects = footprint_rectangles(configs, footprint).reshape(len(configs), -1, 5).copy()
    res = costmap.resolution
    rects[:, :, 0] -= costmap.origin[0] + 0.5 * res
    rects[:, :, 1] -= costmap.origin[1] + 0.5 * res
    k, col, row = first_blocked_sample(rects, res, np.ascontiguousarray(costmap.lethal))
    if k < 0:
        return None
    i = first + int(k)
    return CollisionReport(i, float(trajectory.times[i]), (int(col), int(row)))


@dataclass(frozen=True, eq=False)
class ReplanResult:
    """Result of :meth:`LatticePlanner.replan`.

    Attributes:
        plan: the plan from the splice state to the goal.
        trajectory: the kept prefix followed by the new path (None unless the plan was found).
        splice_index: sample index (of the old and of the spliced trajectory) where the new path
            starts; samples before it are unchanged.
        collision: first collision of the spliced trajectory from the requested index on, if any.
    """

    plan: PlanResult
    trajectory: Trajectory | None
    splice_index: int
    collision: CollisionReport | None

    @property
    def must_stop(self) -> bool:
        """Whether the robots must stop: no new path, or the spliced path collides."""
        return self.trajectory is None or self.collision is not None
