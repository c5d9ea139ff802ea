"""Lattice ARA* planner for the robot-table-robot system (Sec. 2, 5.2 of the paper).

Search direction: forward, from the start state towards the goal, with the 2-D Dijkstra grid seeded
at the goal (see :mod:`baseline.planning.heuristic`). The grid depends only on the costmap and the
goal, so it is cached and reused by every replan towards the same goal on the same map. (The paper
says it expands "from goal to start"; a grid seeded at the goal is only a valid heuristic for a
search towards the goal, see NOTES.md.)

Heuristic of a state: ``max(h_grid + dk * c_add, dk * c_max)``, with ``h_grid`` the weighted grid
value at robot 1's cell [s] and ``dk`` the heading steps left to turn; ``c_max`` is the cheapest
rotation primitive and ``c_add`` the cheapest rotation once its share already counted by the grid
term is removed. Both terms are consistent, so ARA* keeps its bounds and eps = 1 is optimal.

Edge cost (Eq. 4): ``g(s, s') * max cell cost over the cells swept by the whole footprint``, with
``g`` of Eq. 3 (primitive time with its difficulty factor) and the cell costs of Eq. 5; an edge
touching a lethal cell, or leaving the map, does not exist.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baseline.planning import _kernel as kern
from baseline.planning._search_arrays import SearchArrays
from baseline.planning._tables import (
    _bucket_queue_size,
    _heading_costs,
    _max_within,
    _part_offsets,
    _run_tables,
)
from baseline.planning.costmap import Costmap
from baseline.planning.errors import (
    GoalInCollision,
    InvalidOptions,
    OutOfMap,
    StartInCollision,
)
from baseline.planning.footprint import config_from_pair_pose
from baseline.planning.heading_heuristic import (
    bucket_dijkstra,
    build_relaxation,
    dijkstra_args,
    footprint_bounds,
    relaxed_dijkstra,
    row_sparse_table,
)
from baseline.planning.heuristic import OCTILE_OVER_EUCLID, grid_dijkstra
from baseline.planning.lattice import LatticeOptions, PrimitiveTable, build_primitive_table
from baseline.planning.options import PlannerOptions
from baseline.planning.replanning import ReplanResult, first_collision
from baseline.planning.results import IterationStats, PlanResult, PlanStatus
from baseline.planning.trajectory import (
    DiscreteState,
    Trajectory,
    concatenate,
    time_path,
)

PoseLike = Any
"""A pair pose: ``(x, y, yaw)`` or an object with ``x``, ``y``, ``theta`` (table centre)."""


def _pose_tuple(pose: PoseLike) -> tuple[float, float, float]:
    if hasattr(pose, "theta"):
        return float(pose.x), float(pose.y), float(pose.theta)
    x, y, yaw = pose
    return float(x), float(y), float(yaw)


@dataclass(frozen=True, eq=False)
class _Heuristic:
    """The cost-to-go grids of one goal (cached per goal state).

    Attributes:
        grid: robot 1's cell term [s] (padded grid).
        robot2_grid: robot 2's pelvis term [s].
        table_grid: the table centre's term [s].
        goal_mask: per cell, whether robot 1's cell satisfies the goal.
        sources: the goal cells the Dijkstra grids start from.
        heading_cost: the heading-aware term per (cell, heading) [s] (zeros when off).
        heading_stride: headings per cell in ``heading_cost`` (0 when off).
        heading_limit: where a truncated heading search stopped [s] (inf: complete).
        base_cost: the padded cell costs it was computed on (their maximum, if parts differ).
    """

    grid: np.ndarray
    robot2_grid: np.ndarray
    table_grid: np.ndarray
    goal_mask: np.ndarray
    sources: np.ndarray
    heading_cost: np.ndarray
    heading_stride: int
    heading_limit: float
    base_cost: np.ndarray


class LatticePlanner:
    """ARA* over the 5-D lattice of Eq. 2 on a costmap.

    Args:
        costmap: the costmap; its resolution must equal ``options.lattice.resolution``.
        options: planner options.

    Raises:
        InvalidOptions: if the resolutions differ.
    """

    def __init__(self, costmap: Costmap, options: PlannerOptions | None = None) -> None:
        self.options = options if options is not None else PlannerOptions()
        self.table: PrimitiveTable = build_primitive_table(self.options.lattice, self.options.footprint)
        self._pad = self.table.max_reach + 2
        self._c_add, self._c_max = _heading_costs(self.table)
        offsets = _part_offsets(self.table)
        self._robot2_offsets, self._table_offsets, self._robot2_scale, self._table_scale = offsets
        self._relax = build_relaxation(self.table) if self.options.heading_heuristic else None
        self.set_costmap(costmap)

    # ----------------------------------------------------------------------------------- map
    def set_costmap(self, costmap: Costmap) -> None:  # long: the cost tables, built in order
        """Replace the costmap (drops the cached heuristics if its content changed)."""
        lat = self.options.lattice
        if abs(costmap.resolution - lat.resolution) > 1e-9 * lat.resolution:
            raise InvalidOptions(
                f"costmap resolution {costmap.resolution} m differs from the "
                f"lattice resolution {lat.resolution} m"
            )
        old = getattr(self, "costmap", None)
        if old is not None and old.digest == costmap.digest:
            self.costmap = costmap
            return
        self.costmap = costmap
        pad = self._pad
        ny, nx = costmap.shape
        self._width = nx + 2 * pad
        self._height = ny + 2 * pad
        cost = np.full((self._height, self._width), np.inf)
        cost[pad : pad + ny, pad : pad + nx] = costmap.cost
        self._cost = cost.ravel()
        # Costs that only grew leave every cached heuristic a consistent lower bound.
        same_grid = (
            self.options.reuse_heuristics_on_growth
            and old is not None
            and old.shape == costmap.shape
            and np.allclose(old.origin, costmap.origin, rtol=0.0, atol=1e-12)
        )
        kept: dict[DiscreteState, _Heuristic] = {}
        # Heuristics kept over cells cheaper than those they were computed on: a search that fails
        # on one retries on a fresh one (see ``heuristic_shrink_tolerance``).
        self._inexact: set[DiscreteState] = set()
        for key, heur in self._heuristics.items() if same_grid else ():
            shrunk = int(np.count_nonzero(self._cost < heur.base_cost))
            if shrunk <= self.options.heuristic_shrink_tolerance:
                kept[key] = heur
                if shrunk:
                    self._inexact.add(key)
        inside = np.zeros((self._height, self._width), dtype=bool)
        inside[pad : pad + ny, pad : pad + nx] = True
        self._inside = inside.ravel()
        w = self._width
        self._sw_off = self.table.swept[:, 1] * w + self.table.swept[:, 0]
        self._fp_off = self.table.fp[:, 1] * w + self.table.fp[:, 0]
        # The kernel reads maxima of horizontal runs of cells in a row-wise sparse table of window
        # maxima (two reads a run) instead of every cell: same values, a third of the reads. The
        # table holds int32 codes, the ranks of the costs among the map's distinct values (so the
        # largest code is the largest cost; ``inf``, always in the padding, has the largest).
        runs = _run_tables(self.table)
        self._cost_values = np.unique(self._cost)
        self._lethal_code = np.int32(self._cost_values.size - 1)
        codes = np.searchsorted(self._cost_values, self._cost).astype(np.int32)
        self._code_table = row_sparse_table(codes, runs.levels).ravel()
        n = self._cost.size
        off_type = np.int32 if runs.levels * n < 2**31 else np.int64
        self._fp_run_ptr = runs.fp_ptr
        self._fp_run_off = runs.flat_offsets(runs.fp, w, n).astype(off_type)
        self._sw_run_ptr = runs.sw_ptr
        self._sw_run_off = runs.flat_offsets(runs.sw, w, n).astype(off_type)
        self._robot2_cell_offsets = self._robot2_offsets[:, 1] * w + self._robot2_offsets[:, 0]
        self._table_cell_offsets = self._table_offsets[:, 1] * w + self._table_offsets[:, 0]
        margin = self.options.heuristic_clearance_margin
        fopts = self.options.footprint
        self._weights = _max_within(cost, fopts.pelvis_clearance - margin, costmap.resolution)
        self._weights_c = _max_within(
            cost, fopts.table_width / 2 + fopts.padding - margin, costmap.resolution
        )
        self._heuristics: dict[DiscreteState, _Heuristic] = kept
        self._fbound: np.ndarray | None = None  # footprint bounds of the heading heuristic (lazy)

    def _cell(self, col: int, row: int) -> int:
        return (row + self._pad) * self._width + col + self._pad

    def _key(self, s: DiscreteState) -> int:
        lat = self.options.lattice
        ab = lat.joint_combo(s.rel_ob, s.rel_r2)
        return (self._cell(s.col, s.row) * lat.num_headings + s.heading) * lat.num_joint_combos + ab

    def _decode(self, key: int) -> DiscreteState:
        lat = self.options.lattice
        ab = key % lat.num_joint_combos
        rest = key // lat.num_joint_combos
        k = rest % lat.num_headings
        cell = rest // lat.num_headings
        row, col = divmod(cell, self._width)
        a, b = lat.joint_pair(ab)
        return DiscreteState(int(col - self._pad), int(row - self._pad), int(k), int(a), int(b))

    # ------------------------------------------------------------------------------- states
    def lattice_state(self, pose: PoseLike | DiscreteState) -> DiscreteState:
        """The lattice state nearest to a pair pose (nominal relative angles).

        Args:
            pose: table-centre pose ``(x [m], y [m], yaw [rad])`` or a lattice state.

        Returns:
            The lattice state (robot 1's pelvis snapped to its cell, the yaw to a heading).
        """
        if isinstance(pose, DiscreteState):
            return pose
        lat = self.options.lattice
        cfg = config_from_pair_pose(_pose_tuple(pose), self.options.footprint)
        col, row = self.costmap.world_to_cell(cfg[0], cfg[1])
        k = int(round(cfg[2] / lat.heading_step)) % lat.num_headings
        return DiscreteState(col, row, k, 0, 0)

    def free_goal_near(self, goal: PoseLike, distances: Sequence[float]) -> tuple[np.ndarray, float]:
        """The goal, or the nearest pose around it whose footprint is free on this costmap.

        A goal beside a wall or an obstacle can have a mapped cell under its footprint (cells of a
        few centimetres, a pose estimate off by millimetres, the footprint grown by its margin), and
        no plan can end there. Then the poses ``distances`` away are tried in turn, each in eight
        directions of the goal's frame (yaw unchanged); the first distance with a free pose gives
        the one with the lowest cell cost under its footprint (the direction away from the
        obstacle; ties to the first direction).

        Args:
            goal: table-centre goal pose ``(x [m], y [m], yaw [rad])``.
            distances: shift distances to try, in order [m].

        Returns:
            The pose (the goal itself when its footprint is free, or when no shift frees it) and
            its distance from the goal [m] (0 then).
        """
        goal = np.asarray(_pose_tuple(goal), dtype=float)

        def cost(pose: np.ndarray) -> float:
            try:
                return self.footprint_cost(self.lattice_state(tuple(pose)))
            except OutOfMap:
                return math.inf

        if np.isfinite(cost(goal)):
            return goal, 0.0
        c, s = math.cos(float(goal[2])), math.sin(float(goal[2]))
        for shift in distances:
            candidates = []
            for k in range(8):
                a = k * math.pi / 4
                dx, dy = shift * math.cos(a), shift * math.sin(a)
                pose = goal + np.array([c * dx - s * dy, s * dx + c * dy, 0.0])
                candidates.append((cost(pose), k, pose))
            best = min(candidates, key=lambda item: (item[0], item[1]))
            if np.isfinite(best[0]):
                return best[2], float(shift)
        return goal, 0.0

    def footprint_cost(self, state: DiscreteState) -> float:
        """Largest cell cost under a state's footprint (``inf`` if it touches a lethal cell).

        Raises:
            OutOfMap: if part of the footprint lies outside the map.
        """
        self._check_state(state, OutOfMap)
        lat = self.options.lattice
        ab = lat.joint_combo(state.rel_ob, state.rel_r2)
        c = self.table.combo(state.heading, ab)
        cells = (
            self._cell(state.col, state.row) + self._fp_off[self.table.fp_ptr[c] : self.table.fp_ptr[c + 1]]
        )
        if not self._inside[cells].all():
            raise OutOfMap(f"the footprint of {state} leaves the map")
        return float(self._cost[cells].max())

    def _check_state(self, s: DiscreteState, err: type[Exception]) -> None:
        lat = self.options.lattice
        ny, nx = self.costmap.shape
        if not (0 <= s.col < nx and 0 <= s.row < ny):
            raise OutOfMap(f"robot 1's cell ({s.col}, {s.row}) is outside the {nx} x {ny} map")
        if not (
            0 <= s.heading < lat.num_headings
            and abs(s.rel_ob) <= lat.joint_limit_steps
            and abs(s.rel_r2) <= lat.joint_limit_steps
        ):
            raise err(f"{s} is not a lattice state of these options")

    def _validate(self, s: DiscreteState, what: str, err: type[Exception]) -> None:
        self._check_state(s, err)
        try:
            cost = self.footprint_cost(s)
        except OutOfMap as exc:
            raise OutOfMap(f"{what}: {exc}") from None
        if not np.isfinite(cost):
            raise err(f"{what} {s}: the footprint touches an obstacle (lethal cell)")

    # --------------------------------------------------------------------------- heuristic
    def _heuristic(
        self, goal: DiscreteState, start: DiscreteState | None = None
    ) -> tuple[_Heuristic, float, bool]:
        # Robot 2's and the table's grids and the heading term depend on the goal's angles too.
        key = DiscreteState(*goal)
        heur = self._heuristics.get(key)
        if heur is not None and not self._heading_term_short(heur, start):
            return heur, 0.0, True
        t0 = time.perf_counter()
        if heur is None:
            heur = self._grids(goal)
            self._inexact.discard(key)
        if self._relax is not None:
            base = np.maximum(heur.base_cost, self._cost)
            heur = dataclasses.replace(heur, **self._heading_term(heur, goal, start), base_cost=base)
        self._heuristics.pop(key, None)
        if len(self._heuristics) >= 4:
            self._heuristics.pop(next(iter(self._heuristics)))
        self._heuristics[key] = heur
        return heur, time.perf_counter() - t0, False

    def _heading_term_short(self, heur: _Heuristic, start: DiscreteState | None) -> bool:
        """Whether a truncated heading heuristic does not reach ``start`` (recompute it)."""
        if start is None or not np.isfinite(heur.heading_limit):
            return False
        node = self._cell(start.col, start.row) * heur.heading_stride + start.heading
        return bool(heur.heading_cost[node] >= heur.heading_limit)

    def _heading_term(
        self, heur: _Heuristic, goal: DiscreteState, start: DiscreteState | None
    ) -> dict[str, Any]:
        """The heading-aware term toward ``goal`` (truncated short of ``start`` past its horizon)."""
        nh = self.options.lattice.num_headings
        if self._fbound is None:
            self._fbound = footprint_bounds(
                self._relax, self._cost.reshape(self._height, self._width), self._inside
            )
        rel = self._relax
        horizon = self.options.heading_heuristic_horizon
        stop = -1
        if start is not None and np.isfinite(horizon):
            stop = self._cell(start.col, start.row) * nh + start.heading
        seeds = heur.sources * nh + goal.heading
        args = dijkstra_args(rel, self._fbound, nh, seeds, self._width, stop, horizon)
        buckets = _bucket_queue_size(rel.move_cost, self._fbound)
        if buckets is None:
            heading_cost, limit = relaxed_dijkstra(*args)
        else:
            heading_cost, limit = bucket_dijkstra(*args, *buckets)
        return {"heading_cost": heading_cost, "heading_stride": nh, "heading_limit": float(limit)}

    def _grids(self, goal: DiscreteState) -> _Heuristic:
        tol = int(np.floor(self.options.goal_tolerance / self.costmap.resolution + 1e-9))
        pad = self._pad
        ny, nx = self.costmap.shape
        mask = np.zeros((self._height, self._width), dtype=bool)
        r0, r1 = max(goal.row - tol, 0), min(goal.row + tol, ny - 1)
        c0, c1 = max(goal.col - tol, 0), min(goal.col + tol, nx - 1)
        mask[r0 + pad : r1 + pad + 1, c0 + pad : c1 + pad + 1] = True
        sources = np.flatnonzero(mask).astype(np.int64)
        lat = self.options.lattice
        min_df = min(lat.difficulty.__dict__.values())
        grid = self._grid(self._weights, sources) * (min_df / (lat.v1_max * OCTILE_OVER_EUCLID))
        gc = self.table.combo(goal.heading, lat.joint_combo(goal.rel_ob, goal.rel_r2))
        if self.options.part_heuristics:
            robot2_sources = sources + self._robot2_cell_offsets[gc]
            table_sources = sources + self._table_cell_offsets[gc]
            robot2_grid = self._grid(self._weights, robot2_sources) * self._robot2_scale
            table_grid = self._grid(self._weights_c, table_sources) * self._table_scale
        else:
            robot2_grid = table_grid = np.zeros_like(grid)
        return _Heuristic(
            grid=grid,
            robot2_grid=robot2_grid,
            table_grid=table_grid,
            goal_mask=mask.ravel(),
            sources=sources,
            heading_cost=np.zeros(lat.num_headings),
            heading_stride=0,
            heading_limit=np.inf,
            base_cost=self._cost,
        )

    def _grid(self, weights: np.ndarray, sources: np.ndarray) -> np.ndarray:
        weights = weights.copy()
        flat = weights.ravel()
        flat[sources[~np.isfinite(flat[sources])]] = 1.0
        return grid_dijkstra(weights, sources, self.costmap.resolution).ravel()

    def _terms(self, heur: _Heuristic) -> kern.HeuristicTerms:
        """The kernel's view of a goal's heuristic (its grids, offsets and heading terms)."""
        return kern.HeuristicTerms(
            heur.grid, heur.robot2_grid, heur.table_grid, self._robot2_cell_offsets,
            self._table_cell_offsets, self.options.part_heuristics, heur.heading_cost,
            heur.heading_stride, self._c_add, self._c_max, self.options.lattice.num_headings,
        )  # fmt: skip

    def _state_h(self, heur: _Heuristic, s: DiscreteState, goal: DiscreteState) -> float:
        lat = self.options.lattice
        c = self.table.combo(s.heading, lat.joint_combo(s.rel_ob, s.rel_r2))
        cell = self._cell(s.col, s.row)
        return float(kern.state_heuristic(cell, s.heading, c, goal.heading, self._terms(heur)))

    # -------------------------------------------------------------------------------- plan
    def plan(self, start: PoseLike | DiscreteState, goal: PoseLike | DiscreteState) -> PlanResult:
        """Plan from a start to a goal.

        Args:
            start: table-centre pose ``(x [m], y [m], yaw [rad])`` (or ``Pose2D``) or a lattice
                state (e.g. one ahead on the current trajectory, for replanning).
            goal: table-centre pose or lattice state.

        Returns:
            The typed result; NO_PATH and TIMEOUT are results, not exceptions.

        Raises:
            OutOfMap: if the start or goal footprint leaves the map.
            StartInCollision: if the start footprint touches an obstacle.
            GoalInCollision: if the goal footprint touches an obstacle.
        """
        s0 = self.lattice_state(start)
        sg = self.lattice_state(goal)
        self._validate(s0, "start", StartInCollision)
        self._validate(sg, "goal", GoalInCollision)
        heur, h_time, reused = self._heuristic(sg, s0)
        return self._search_or_retry(s0, sg, heur, h_time, reused)

    def _search_or_retry(
        self, s0: DiscreteState, goal: DiscreteState, heur: _Heuristic, h_time: float, reused: bool
    ) -> PlanResult:
        """Search; when that fails on a heuristic kept over cheaper cells, again on a fresh one."""
        result = self._search(s0, goal, heur, h_time, reused)
        key = DiscreteState(*goal)
        if result.found or not (reused and key in self._inexact):
            return result
        self._heuristics.pop(key)
        heur, h_time, reused = self._heuristic(goal, s0)
        return self._search(s0, goal, heur, h_time, reused)

    def _search(
        self, s0: DiscreteState, goal: DiscreteState, heur: _Heuristic, h_time: float, reused: bool
    ) -> PlanResult:  # long: one ARA* run: set-up, kernel calls, result
        opts = self.options
        lat = opts.lattice
        tab = self.table
        arr = SearchArrays(tab.max_slots)
        goal_ab = lat.joint_combo(goal.rel_ob, goal.rel_r2)
        start_key = self._key(s0)
        start_cell = self._cell(s0.col, s0.row)
        h0 = self._state_h(heur, s0, goal)
        # A heuristic kept over cheaper cells may overestimate (its recomputed heading term
        # included: the grids stay stale): ARA*'s bounds need a consistent one.
        exact = DiscreteState(*goal) not in self._inexact
        iterations: list[IterationStats] = []
        t0 = time.perf_counter()

        def finish(status: PlanStatus) -> PlanResult:
            return self._result(
                status, arr, iterations, time.perf_counter() - t0, h_time, reused, s0, goal, exact
            )

        if not np.isfinite(h0):
            return finish(PlanStatus.NO_PATH)
        is_goal = bool(
            heur.goal_mask[start_cell]
            and s0.heading == goal.heading
            and lat.joint_combo(s0.rel_ob, s0.rel_r2) == goal_ab
        )
        sid = arr.add_state(start_key, h0, kern.GOAL if is_goal else 0)
        arr.states[sid]["g"] = 0.0
        if is_goal:
            arr.best_g[0] = 0.0
            arr.counters[kern.GOAL_ID] = sid
        costs = kern.CellCosts(self._code_table, self._cost_values, self._lethal_code, self._width)
        goal_test = kern.GoalTest(heur.goal_mask, goal.heading, goal_ab)
        terms = self._terms(heur)
        prims = kern.Primitives(
            lat.num_joint_combos, tab.comb_ptr, tab.di, tab.dj, tab.nk, tab.nab, tab.cost,
            self._sw_run_ptr, self._sw_run_off, self._fp_run_ptr, self._fp_run_off, tab.max_slots,
        )  # fmt: skip
        schedule = opts.ara.schedule()
        for it, eps in enumerate(schedule):
            if it == 0:
                arr.states[sid]["info"] |= kern.OPEN
                kern.heap_push(arr.heap, arr.counters, eps * h0, h0, sid)
            else:
                arr.ensure_heap(int(arr.counters[kern.N_STATES]) + tab.max_slots)
                kern.reopen(eps, arr.states, arr.heap, arr.counters)
            exp0 = int(arr.counters[kern.EXPANSIONS])
            while True:
                chunk = opts.expansions_per_check
                if opts.max_expansions is not None:
                    left = opts.max_expansions - int(arr.counters[kern.EXPANSIONS])
                    if left <= 0:
                        return finish(PlanStatus.FOUND if iterations else PlanStatus.TIMEOUT)
                    chunk = min(chunk, left)
                code = kern.improve_path(eps, chunk, costs, goal_test, terms, prims, arr.search_state())
                if code == kern.DONE:
                    break
                if code == kern.GROW:
                    arr.grow()
                    continue
                if time.perf_counter() - t0 > opts.time_limit:
                    # ARA* publishes a solution only when an iteration completes.
                    return finish(PlanStatus.FOUND if iterations else PlanStatus.TIMEOUT)
            if arr.counters[kern.GOAL_ID] < 0:
                return finish(PlanStatus.NO_PATH)
            lower = kern.open_lower_bound(arr.states, arr.counters)
            best = float(arr.best_g[0])
            bound = eps if lower <= 0.0 else max(1.0, min(eps, best / lower))
            total = int(arr.counters[kern.EXPANSIONS])
            # The schedule still stops on the computed bound (same expansions and path); only an
            # exact heuristic proves it.
            proven = bound if exact else math.inf
            iterations.append(
                IterationStats(eps, proven, best, total - exp0, total, time.perf_counter() - t0)
            )
            if bound <= 1.0 + 1e-12:
                break
        return finish(PlanStatus.FOUND)

    def _result(
        self,
        status: PlanStatus,
        arr: SearchArrays,
        iterations: list[IterationStats],
        elapsed: float,
        h_time: float,
        reused: bool,
        s0: DiscreteState,
        goal: DiscreteState,
        exact: bool,
    ) -> PlanResult:
        path: list[DiscreteState] = []
        prims: list[int] = []
        cost = float("inf")
        eps = float("inf")
        traj = None
        gid = int(arr.counters[kern.GOAL_ID])
        if status is PlanStatus.FOUND and gid >= 0:
            eps = iterations[-1].bound
            node = gid
            lat = self.options.lattice
            cost = 0.0
            states = arr.states
            while node >= 0:
                state = self._decode(int(states[node]["key"]))
                path.append(state)
                parent = int(states[node]["parent"])
                if parent >= 0:
                    # The back-pointer path costs at most g(goal): sum its actual edges.
                    slot = int(states[node]["info"]) >> 8
                    cost += float(arr.sc_cost[arr.s_base[parent] + slot])
                    ps = self._decode(int(states[parent]["key"]))
                    c = self.table.combo(ps.heading, lat.joint_combo(ps.rel_ob, ps.rel_r2))
                    prims.append(int(self.table.comb_ptr[c] + slot))
                node = parent
            path.reverse()
            prims.reverse()
            traj = time_path(path, prims, self.table, self.costmap.origin, self.options.trajectory)
        elif status is PlanStatus.FOUND:
            status = PlanStatus.TIMEOUT
        return PlanResult(
            status=status,
            path=tuple(path),
            primitives=tuple(prims),
            labels=tuple(self.table.labels[self.table.label[p]] for p in prims),
            cost=cost,
            epsilon=eps,
            iterations=tuple(iterations),
            expansions=int(arr.counters[kern.EXPANSIONS]),
            states_created=int(arr.counters[kern.N_STATES]),
            search_time=elapsed,
            heuristic_time=h_time,
            heuristic_reused=reused,
            heuristic_exact=exact,
            start=s0,
            goal=goal,
            trajectory=traj,
        )

    # ---------------------------------------------------------------------------- replan
    def replan(
        self,
        trajectory: Trajectory,
        index: int,
        goal: PoseLike | DiscreteState,
        costmap: Costmap | None = None,
    ) -> ReplanResult:
        """Replan from the lattice state at (or first after) a trajectory sample (Sec. 5.2).

        The samples before that state are kept unchanged (the walking stage passes the index
        after the footsteps it keeps); the new path is spliced after them. The goal's Dijkstra
        grid is reused when the map and the goal are unchanged.

        Args:
            trajectory: the trajectory being executed (from this planner).
            index: first sample that may change.
            goal: the goal (pair pose or lattice state).
            costmap: the updated costmap, if it changed.

        Returns:
            The plan, the spliced trajectory and its first collision from ``index`` on, if any.

        Raises:
            InvalidOptions: if ``index`` is beyond the trajectory.
        """
        if costmap is not None:
            self.set_costmap(costmap)
        wp = trajectory.waypoint_indices
        if not 0 <= index <= int(wp[-1]):
            raise InvalidOptions(f"index {index} is outside the trajectory (0..{int(wp[-1])})")
        m = int(np.searchsorted(wp, index))
        splice = int(wp[m])
        start = trajectory.lattice_states[m]
        goal_state = self.lattice_state(goal)
        self._validate(goal_state, "goal", GoalInCollision)
        self._check_state(start, StartInCollision)
        heur, h_time, reused = self._heuristic(goal_state, start)
        if not np.isfinite(self.footprint_cost(start)):
            result = self._result(
                PlanStatus.NO_PATH,
                SearchArrays(self.table.max_slots),
                [],
                0.0,
                h_time,
                reused,
                start,
                goal_state,
                DiscreteState(*goal_state) not in self._inexact,
            )
        else:
            result = self._search_or_retry(start, goal_state, heur, h_time, reused)
        if result.trajectory is None:
            return ReplanResult(result, None, splice, None)
        suffix = time_path(
            list(result.path),
            list(result.primitives),
            self.table,
            self.costmap.origin,
            self.options.trajectory,
            t0=float(trajectory.times[splice]),
        )
        spliced = concatenate(trajectory, splice, suffix)
        collision = first_collision(spliced, self.costmap, self.options.footprint, index)
        return ReplanResult(result, spliced, splice, collision)

    def heuristic_value(self, state: DiscreteState, goal: DiscreteState) -> float:
        """The heuristic of a state towards a goal [s] (computes or reuses the grid)."""
        heur, _, _ = self._heuristic(goal)
        return self._state_h(heur, state, goal)

    def is_goal(self, state: DiscreteState, goal: DiscreteState) -> bool:
        """Whether a state satisfies the goal (tolerance on robot 1's cell, exact angles)."""
        heur, _, _ = self._heuristic(goal)
        return bool(
            heur.goal_mask[self._cell(state.col, state.row)]
            and state.heading == goal.heading
            and state.rel_ob == goal.rel_ob
            and state.rel_r2 == goal.rel_r2
        )


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels, so that timings exclude compilation."""
    occ = np.zeros((80, 80), dtype=bool)
    cm = Costmap(occ, LatticeOptions().resolution)
    LatticePlanner(cm).plan((0.8, 1.0, 0.0), (1.2, 1.0, 0.0))


__all__: Sequence[str] = (
    "LatticePlanner",
    "PlannerOptions",
    "warm_up",
)
