"""What a plan returns: its status, its ARA* iterations, the path and its trajectory."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from baseline.planning.trajectory import DiscreteState, Trajectory


class PlanStatus(str, Enum):
    """Outcome of :meth:`LatticePlanner.plan`.

    FOUND: a path was found (``epsilon`` tells how close to optimal it is proven to be, ``inf``
        when nothing is proven: see :attr:`PlanResult.heuristic_exact`).
    NO_PATH: the reachable lattice holds no goal state.
    TIMEOUT: the time limit (or the expansion budget) ran out before a first solution.
    """

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class IterationStats:
    """Statistics of one ARA* iteration.

    Attributes:
        epsilon: heuristic inflation of the iteration.
        bound: proven suboptimality bound of the solution after it (<= epsilon; ``inf``, i.e.
            unknown, when the search ran on an inexact heuristic: see
            :attr:`PlanResult.heuristic_exact`).
        cost: cost of the solution after it [s].
        expansions: expansions during the iteration.
        total_expansions: expansions since the start of the plan.
        time: search time at the end of the iteration, heuristic excluded [s].
    """

    epsilon: float
    bound: float
    cost: float
    expansions: int
    total_expansions: int
    time: float


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Result of a plan.

    Attributes:
        status: FOUND, NO_PATH or TIMEOUT.
        path: lattice states from start to goal (empty unless FOUND).
        primitives: primitive indices between consecutive states.
        labels: primitive labels between consecutive states.
        cost: path cost of Eq. 4 [s] (``inf`` unless FOUND).
        epsilon: proven suboptimality bound of the path: its cost is at most ``epsilon`` times
            the optimal lattice cost (1 means optimal). ``inf`` unless FOUND, and ``inf``
            (unknown) when the heuristic was not exact (``heuristic_exact`` False), whatever
            inflation the last iteration ran at (that one is in ``iterations[-1].epsilon``).
        iterations: per-iteration statistics.
        expansions: total expansions.
        states_created: lattice states created.
        search_time: search time, heuristic excluded [s].
        heuristic_time: time spent computing the Dijkstra grid (0 when reused) [s].
        heuristic_reused: whether the grid came from the cache.
        heuristic_exact: whether the heuristic was a consistent lower bound of the cost-to-go on
            this costmap, so that ``epsilon`` and the iterations' bounds hold. False when it was
            kept from a costmap on which some cells cost more (``heuristic_shrink_tolerance``):
            it may overestimate, and no bound is reported then.
        start: the start lattice state.
        goal: the goal lattice state.
        trajectory: the timed trajectory (None unless FOUND).
    """

    status: PlanStatus
    path: tuple[DiscreteState, ...]
    primitives: tuple[int, ...]
    labels: tuple[str, ...]
    cost: float
    epsilon: float
    iterations: tuple[IterationStats, ...]
    expansions: int
    states_created: int
    search_time: float
    heuristic_time: float
    heuristic_reused: bool
    heuristic_exact: bool
    start: DiscreteState
    goal: DiscreteState
    trajectory: Trajectory | None

    @property
    def found(self) -> bool:
        """Whether a path was found."""
        return self.status is PlanStatus.FOUND

    @property
    def optimal(self) -> bool:
        """Whether the path is proven optimal on the lattice (epsilon = 1; never on an inexact heuristic)."""
        return self.found and self.epsilon <= 1.0 + 1e-12

    @property
    def first_solution_time(self) -> float:
        """Search time to the first solution [s] (``nan`` if none)."""
        return self.iterations[0].time if self.iterations else float("nan")

    @property
    def first_solution_expansions(self) -> int:
        """Expansions to the first solution (``-1`` if none)."""
        return self.iterations[0].total_expansions if self.iterations else -1

    @property
    def optimal_time(self) -> float:
        """Search time until the bound reached 1 [s] (``nan`` if not reached, or not proven)."""
        for it in self.iterations:
            if it.bound <= 1.0 + 1e-12:
                return it.time
        return float("nan")
