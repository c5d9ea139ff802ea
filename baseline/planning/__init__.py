"""Lattice ARA* planner of the robot-table-robot system (Sec. 2 and 5.2 of Rioux et al. 2017).

Forward search from the start towards the goal, heuristic from a 2-D Dijkstra grid seeded at the
goal (cached across replans), costs of Eqs. 3-5, 5-D state of Eq. 2 with the pivot model. No
simulator import: the planner works on a :class:`Costmap`.

Typical use::

    costmap = Costmap.from_occupancy_grid(spec.occupancy_grid(0.025))
    planner = LatticePlanner(costmap)
    result = planner.plan(spec.start, spec.goal)
    if result.found:
        trajectory = result.trajectory
"""

from baseline.planning.costmap import Costmap, InflationOptions
from baseline.planning.errors import (
    GoalInCollision,
    InvalidOptions,
    OutOfMap,
    PlanningError,
    StartInCollision,
)
from baseline.planning.footprint import FootprintOptions
from baseline.planning.lattice import DifficultyFactors, LatticeOptions, build_primitive_table
from baseline.planning.options import PlannerOptions
from baseline.planning.planner import LatticePlanner, warm_up
from baseline.planning.plotting import plot_plan
from baseline.planning.replanning import CollisionReport, ReplanResult, first_collision
from baseline.planning.results import IterationStats, PlanResult, PlanStatus
from baseline.planning.search import AraOptions, SearchResult, SearchStatus, ara_star, dijkstra
from baseline.planning.trajectory import DiscreteState, Trajectory, TrajectoryOptions

__all__ = [
    "AraOptions",
    "CollisionReport",
    "Costmap",
    "DifficultyFactors",
    "DiscreteState",
    "FootprintOptions",
    "GoalInCollision",
    "InflationOptions",
    "InvalidOptions",
    "IterationStats",
    "LatticeOptions",
    "LatticePlanner",
    "OutOfMap",
    "PlanResult",
    "PlanStatus",
    "PlannerOptions",
    "PlanningError",
    "ReplanResult",
    "SearchResult",
    "SearchStatus",
    "StartInCollision",
    "Trajectory",
    "TrajectoryOptions",
    "ara_star",
    "build_primitive_table",
    "dijkstra",
    "first_collision",
    "plot_plan",
    "warm_up",
]
