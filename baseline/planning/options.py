"""Options of the lattice planner (:class:`~baseline.planning.planner.LatticePlanner`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from baseline.planning.errors import InvalidOptions
from baseline.planning.footprint import FootprintOptions
from baseline.planning.lattice import LatticeOptions
from baseline.planning.search import AraOptions
from baseline.planning.trajectory import TrajectoryOptions


@dataclass(frozen=True)
class PlannerOptions:
    """Options of :class:`LatticePlanner`.

    Attributes:
        lattice: discretisation, primitives and Eq. 3 speeds.
        footprint: system dimensions.
        trajectory: speed limits used to time the returned path.
        initial_epsilon: epsilon of the first ARA* iteration (>= 1).
        epsilon_step: decrease of epsilon between iterations (> 0).
        time_limit: wall-clock budget of a plan, heuristic excluded [s].
        goal_tolerance: largest offset of robot 1's cell from the goal's, per axis [m]; heading
            and relative angles must match exactly.
        expansions_per_check: expansions between two checks of the clock.
        heuristic_clearance_margin: the heuristic weighs a cell with the largest cell cost
            within ``pelvis_clearance - margin`` of it [m] (see ``heuristic``).
        part_heuristics: also bound the cost-to-go by robot 2's and the table centre's own
            weighted grid distances to their goal positions (two more grids per goal; off by
            default: the heading heuristic below nearly always dominates them).
        heading_heuristic: also bound it by the (x, y, heading) relaxation of the lattice
            (:mod:`baseline.planning.heading_heuristic`: whole-footprint cell costs, per-direction
            difficulty factors, turning costs); much tighter, one Dijkstra per goal.
        heading_heuristic_horizon: that Dijkstra stops once every state within this many times
            the start's value is settled (the rest get that bound: still consistent); it runs
            again if a later plan to the same goal starts beyond it (``math.inf``: whole map).
        max_expansions: budget of expansions of a plan, all iterations together (None: no
            budget). With ``time_limit = math.inf`` a plan is then deterministic: it stops after
            the same expansions, with the same path and bound, whatever the machine's speed.
        reuse_heuristics_on_growth: keep the cached heuristics when a new costmap of the same
            grid has no cell cheaper than the old one (obstacles only added): a heuristic computed
            on lower costs is still a lower bound, and still consistent, so eps = 1 stays optimal.
            Replanning on a map that the cameras keep filling in then skips the Dijkstra.
        heuristic_shrink_tolerance: also keep them when at most this many cells got cheaper (a
            mapped map flickers at obstacle edges and clears around the robots). The kept
            heuristic may then overestimate near those cells, so eps = 1 is no longer guaranteed
            optimal there: a plan on a heuristic kept this way reports no bound (``epsilon`` and
            every iteration's ``bound`` are ``inf``, ``heuristic_exact`` is False). A search that
            finds no path on one runs again on a fresh one, so no path is lost. 0 keeps only
            admissible heuristics.
    """

    lattice: LatticeOptions = field(default_factory=LatticeOptions)
    footprint: FootprintOptions = field(default_factory=FootprintOptions)
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)
    initial_epsilon: float = 3.0
    epsilon_step: float = 0.5
    time_limit: float = 5.0
    goal_tolerance: float = 0.05
    expansions_per_check: int = 2000
    heuristic_clearance_margin: float = 0.06
    part_heuristics: bool = False
    heading_heuristic: bool = True
    heading_heuristic_horizon: float = 2.0
    max_expansions: int | None = None
    reuse_heuristics_on_growth: bool = True
    heuristic_shrink_tolerance: int = 0

    @property
    def ara(self) -> AraOptions:
        """The ARA* schedule's options (epsilons and time limit) these options hold."""
        return AraOptions(self.initial_epsilon, self.epsilon_step, self.time_limit)

    def __post_init__(self) -> None:
        AraOptions(self.initial_epsilon, self.epsilon_step, self.time_limit)  # validates the ARA* fields
        if self.goal_tolerance < 0.0 or self.heuristic_clearance_margin < 0.0:
            raise InvalidOptions("goal_tolerance and heuristic_clearance_margin must be >= 0")
        if self.expansions_per_check < 1:
            raise InvalidOptions("expansions_per_check must be >= 1")
        if not self.heading_heuristic_horizon >= 1.0:
            raise InvalidOptions("heading_heuristic_horizon must be >= 1")
        if self.max_expansions is not None and self.max_expansions < 1:
            raise InvalidOptions(f"max_expansions must be >= 1 or None, got {self.max_expansions}")
