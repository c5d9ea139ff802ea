"""Lattice ARA* planner: optimality against exhaustive Dijkstra, bounds, collisions, errors."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from baseline.planning import (
    Costmap,
    GoalInCollision,
    InflationOptions,
    InvalidOptions,
    LatticeOptions,
    LatticePlanner,
    OutOfMap,
    PlannerOptions,
    PlanningError,
    PlanStatus,
    StartInCollision,
    TrajectoryOptions,
    build_primitive_table,
    dijkstra,
    first_collision,
    plot_plan,
)
from baseline.planning.footprint import FootprintOptions, system_poses
from baseline.planning.replanning import footprint_cells
from baseline.planning.search import SearchStatus
from baseline.planning.trajectory import DiscreteState, state_config

COARSE = LatticeOptions(resolution=0.05, num_headings=8, joint_limit_steps=1, step_length=0.15)


def coarse_options(**kw):
    # No wall-clock limit: these tests are about optimality, and a clean clone compiles the numba
    # kernels inside the first search (several seconds on a loaded 2-core machine).
    kw.setdefault("time_limit", math.inf)
    return PlannerOptions(lattice=COARSE, **kw)


def small_map(kind: str) -> Costmap:
    """3.0 m x 2.4 m rooms at 5 cm with walls; ``kind`` picks the obstacles."""
    occ = np.zeros((48, 60), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    if kind == "post":
        occ[21:27, 27:33] = True
    elif kind == "wall":
        occ[:, 29:31] = True
    return Costmap(occ, 0.05, origin=(0.0, 0.0), inflation=InflationOptions(radius=0.1))


def edited(costmap: Costmap, rows: slice, cols: slice, occupied: bool) -> Costmap:
    """The same room with a block of cells set occupied (or free)."""
    occ = costmap.occupied.copy()
    occ[rows, cols] = occupied
    return Costmap(occ, costmap.resolution, costmap.origin, costmap.inflation)


def reference_successors(planner, state: DiscreteState) -> list[tuple[DiscreteState, float, int]]:
    """Valid successors of a state with their Eq. 4 edge costs, cell by cell (the kernels' oracle).

    Args:
        state: a lattice state inside the map.

    Returns:
        ``(successor, cost [s], primitive index)`` for every collision-free primitive.
    """
    lat = planner.options.lattice
    ab = lat.joint_combo(state.rel_ob, state.rel_r2)
    c = planner.table.combo(state.heading, ab)
    cell = planner._cell(state.col, state.row)
    fp = planner._cost[cell + planner._fp_off[planner.table.fp_ptr[c] : planner.table.fp_ptr[c + 1]]]
    base = float(fp.max()) if fp.size else 0.0
    out = []
    for p in range(int(planner.table.comb_ptr[c]), int(planner.table.comb_ptr[c + 1])):
        swept = planner._sw_off[planner.table.swept_ptr[p] : planner.table.swept_ptr[p + 1]]
        sw = planner._cost[cell + swept]
        m = max(base, float(sw.max()) if sw.size else 0.0)
        if not np.isfinite(m):
            continue
        a, b = lat.joint_pair(int(planner.table.nab[p]))
        succ = DiscreteState(
            state.col + int(planner.table.di[p]),
            state.row + int(planner.table.dj[p]),
            int(planner.table.nk[p]),
            a,
            b,
        )
        out.append((succ, float(planner.table.cost[p]) * m, p))
    return out


class LatticeGraph:
    """The planner's lattice (its reference successor function) as a generic graph."""

    def __init__(self, planner, goal):
        self.planner = planner
        self.goal = goal

    def successors(self, node):
        return [(s, c) for s, c, _ in reference_successors(self.planner, node)]

    def heuristic(self, node):
        return self.planner.heuristic_value(node, self.goal)

    def is_goal(self, node):
        return self.planner.is_goal(node, self.goal)


QUERIES = {
    "post": [((0.65, 1.2, 0.0), (2.25, 1.2, 0.0)), ((0.8, 0.6, 0.0), (2.1, 1.7, math.pi / 4))],
    "empty": [((0.8, 0.6, 0.0), (1.6, 1.3, math.pi / 4))],
}


@pytest.fixture(scope="module")
def planners():
    return {k: LatticePlanner(small_map(k), coarse_options()) for k in ("post", "empty", "wall")}


@pytest.mark.parametrize("kind,q", [(k, i) for k, qs in QUERIES.items() for i in range(len(qs))])
def test_eps1_equals_exhaustive_dijkstra_and_bounds(planners, kind, q):
    planner = planners[kind]
    start, goal = QUERIES[kind][q]
    res = planner.plan(start, goal)
    assert res.status is PlanStatus.FOUND and res.optimal
    ref = dijkstra(LatticeGraph(planner, res.goal), res.start)
    assert ref.status is SearchStatus.FOUND
    assert res.cost == pytest.approx(ref.cost, rel=1e-9)
    for it in res.iterations:
        assert it.cost <= it.epsilon * ref.cost * (1 + 1e-9)
        assert it.cost <= it.bound * ref.cost * (1 + 1e-9)
    # Admissible heuristic along the optimal path.
    to_go = ref.cost
    for state, nxt in zip(ref.path, ref.path[1:], strict=False):
        assert planner.heuristic_value(state, res.goal) <= to_go + 1e-9
        to_go -= min(c for s, c, _ in reference_successors(planner, state) if s == nxt)


def test_first_solution_within_eps_of_optimum(planners):
    planner = planners["post"]
    start, goal = QUERIES["post"][0]
    opt = planner.plan(start, goal).cost
    for eps in (1.5, 3.0, 5.0):
        res = LatticePlanner(planner.costmap, coarse_options(initial_epsilon=eps, epsilon_step=100.0)).plan(
            start, goal
        )
        first = res.iterations[0]
        assert first.epsilon == eps
        assert first.cost <= eps * opt * (1 + 1e-9)
        assert res.cost == pytest.approx(opt)


def test_path_edges_match_successors_and_sweep_is_collision_free(planners):
    planner = planners["post"]
    res = planner.plan(*QUERIES["post"][0])
    table = planner.table
    cm = planner.costmap
    total = 0.0
    for s, t, p in zip(res.path, res.path[1:], res.primitives, strict=False):
        edges = {q: (succ, c) for succ, c, q in reference_successors(planner, s)}
        assert edges[p][0] == t
        total += edges[p][1]
        # Independent check: rasterise the continuous motion densely in map cells.
        cfgs = table.motion(p, state_config(s, table, cm.origin), np.linspace(0, 1, 60))
        for cfg in cfgs:
            cells = footprint_cells(cfg, cm, planner.options.footprint)
            assert cells.min() >= 0 and (cells[:, 0] < cm.shape[1]).all()
            assert np.isfinite(cm.cost[cells[:, 1], cells[:, 0]]).all()
    assert total == pytest.approx(res.cost)
    assert first_collision(res.trajectory, cm, planner.options.footprint) is None


def test_precomputed_sweep_covers_dense_rasterisation():
    table = build_primitive_table(COARSE, FootprintOptions())
    origin = (-0.025, -0.025)  # cell (0, 0) centred on the world origin
    cm = Costmap(np.zeros((2, 2), bool), COARSE.resolution, origin)
    rng = np.random.default_rng(0)
    for p in rng.choice(table.num_primitives, 40, replace=False):
        c = int(np.searchsorted(table.comb_ptr, p, side="right") - 1)
        k, ab = divmod(c, COARSE.num_joint_combos)
        a, b = COARSE.joint_pair(ab)
        start = np.array(
            [0.0, 0.0, k * COARSE.heading_step, a * COARSE.heading_step, b * COARSE.heading_step]
        )
        stored = {tuple(x) for x in table.swept_cells(int(p))}
        for cfg in table.motion(int(p), start, np.linspace(0, 1, 97)):
            dense = {tuple(x) for x in footprint_cells(cfg, cm, FootprintOptions())}
            assert dense <= stored


def test_primitive_set_has_fig5_classes_and_table1_factors():
    table = build_primitive_table(LatticeOptions(), FootprintOptions())
    labels = set(table.labels)
    for name in (
        "forward",
        "backward",
        "sideways_left",
        "sideways_right",
        "diagonal_forward_left",
        "diagonal_backward_right",
        "rotate_r1_ccw",
        "rotate_r2_cw",
        "rotate_object_ccw",
        "c_turn_ccw",
        "s_turn_cw",
    ):
        assert name in labels
    opts = LatticeOptions()
    nominal = table.combo(0, opts.nominal_combo)
    cost = {
        table.labels[table.label[p]]: table.cost[p]
        for p in range(table.comb_ptr[nominal], table.comb_ptr[nominal + 1])
    }
    step = opts.step_length / opts.v1_max
    assert cost["forward"] == pytest.approx(step * 1.0)
    assert cost["backward"] == pytest.approx(step * 3.0)
    assert cost["sideways_left"] == pytest.approx(step * 2.0)
    # A rotation about robot 1 is paid by robot 2's travel (Eq. 3, second case), DF 2.
    p = next(
        p
        for p in range(table.comb_ptr[nominal], table.comb_ptr[nominal + 1])
        if table.labels[table.label[p]] == "rotate_r1_ccw"
    )
    start = np.zeros(5)
    end = table.motion(p, start, np.array([1.0]))[0]
    d2 = np.hypot(
        *(system_poses(end, table.footprint).robot2[:2] - system_poses(start, table.footprint).robot2[:2])
    )
    assert table.cost[p] == pytest.approx(d2 / opts.v2_max * 2.0)
    # Headings 90 degrees apart share costs exactly (rotated copies).
    q = table.combo(opts.num_headings // 4, opts.nominal_combo)
    np.testing.assert_allclose(
        table.cost[table.comb_ptr[nominal] : table.comb_ptr[nominal + 1]],
        table.cost[table.comb_ptr[q] : table.comb_ptr[q + 1]],
    )


def test_costmap_eq5_values_and_adapter():
    occ = np.zeros((20, 30), bool)
    occ[10, 15] = True
    cm = Costmap(occ, 0.025, origin=(1.0, 2.0), inflation=InflationOptions(radius=0.1))
    assert cm.cost[10, 15] == np.inf
    assert cm.cost[0, 0] == 1.0
    zone = cm.cost[np.isfinite(cm.cost) & (cm.cost > 1)]
    assert zone.min() >= 2 and zone.max() <= 99 and cm.cost[10, 16] == 99
    band = Costmap(occ, 0.025, inflation=InflationOptions(mode="band", band_cost=7, radius=0.05))
    assert set(np.unique(band.cost[np.isfinite(band.cost)])) == {1.0, 7.0}
    grid = SimpleNamespace(occupied=occ, resolution=0.025, origin=(1.0, 2.0))
    again = Costmap.from_occupancy_grid(grid, InflationOptions(radius=0.1))
    assert again.digest == cm.digest
    assert cm.world_to_cell(*cm.cell_centre(4, 7)) == (4, 7)
    with pytest.raises(InvalidOptions, match="resolution"):
        Costmap(occ, 0.0)
    with pytest.raises(InvalidOptions, match="max_cost"):
        InflationOptions(max_cost=150)


def test_envs_maps_adapter():
    import envs.maps as maps

    spec = maps.load_map(maps.named_maps()[0])
    cm = Costmap.from_occupancy_grid(spec.occupancy_grid(0.025))
    planner = LatticePlanner(cm)
    s = planner.lattice_state(spec.start)
    assert np.isfinite(planner.footprint_cost(s))


def test_deterministic(planners):
    planner = planners["post"]
    a = planner.plan(*QUERIES["post"][1])
    b = LatticePlanner(planner.costmap, coarse_options()).plan(*QUERIES["post"][1])
    assert a.path == b.path and a.cost == b.cost and a.primitives == b.primitives
    assert [it.expansions for it in a.iterations] == [it.expansions for it in b.iterations]


def test_clear_errors(planners):
    planner = planners["post"]
    with pytest.raises(StartInCollision, match="start") as exc:
        planner.plan((1.2, 1.0, 0.0), (2.25, 1.2, 0.0))
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, PlanningError)
    with pytest.raises(GoalInCollision, match="goal"):
        planner.plan((0.65, 1.2, 0.0), (1.5, 1.2, math.pi / 2))
    with pytest.raises(OutOfMap, match="outside"):
        planner.plan((7.0, 0.45, 0.0), (2.25, 1.2, 0.0))
    with pytest.raises(OutOfMap, match="leaves the map"):
        planner.plan((0.65, 1.2, 0.0), (0.1, 1.5, math.pi / 2))
    with pytest.raises(InvalidOptions, match="resolution"):
        LatticePlanner(planner.costmap, PlannerOptions())
    with pytest.raises(InvalidOptions, match="initial_epsilon"):
        PlannerOptions(initial_epsilon=0.9)


def test_no_path_is_a_typed_result(planners):
    res = planners["wall"].plan((0.6, 1.0, math.pi / 2), (1.8, 1.0, math.pi / 2))
    assert res.status is PlanStatus.NO_PATH
    assert res.path == () and res.trajectory is None and not res.found
    assert math.isinf(res.cost)


def test_timeout_is_a_typed_result(planners):
    opts = coarse_options(time_limit=1e-9, expansions_per_check=1)
    res = LatticePlanner(planners["post"].costmap, opts).plan(*QUERIES["post"][0])
    assert res.status is PlanStatus.TIMEOUT and res.path == ()


def test_trajectory_respects_speed_limits(planners):
    planner = LatticePlanner(
        planners["post"].costmap,
        coarse_options(trajectory=TrajectoryOptions(v1_max=0.08, v2_max=0.06, omega_max=0.3, dt=0.2)),
    )
    traj = planner.plan(*QUERIES["post"][1]).trajectory
    dt = np.diff(traj.times)
    assert (dt > 0).all()
    v1 = np.hypot(*np.diff(traj.robot1[:, :2], axis=0).T) / dt
    v2 = np.hypot(*np.diff(traj.robot2[:, :2], axis=0).T) / dt
    assert v1.max() <= 0.08 * 1.02 and v2.max() <= 0.06 * 1.02
    for poses in (traj.robot1, traj.robot2):  # sideways speed in each robot's own frame
        yaw = np.unwrap(poses[:, 2])
        mid = 0.5 * (yaw[1:] + yaw[:-1])
        step = np.diff(poses[:, :2], axis=0)
        lateral = np.abs(-np.sin(mid) * step[:, 0] + np.cos(mid) * step[:, 1]) / dt
        assert lateral.max() <= TrajectoryOptions().lateral_max * 1.02
    assert traj.states.shape == (len(traj), 5) and len(traj.labels) == len(traj)
    for m, i in enumerate(traj.waypoint_indices):
        expect = state_config(traj.lattice_states[m], planner.table, planner.costmap.origin)
        np.testing.assert_allclose(traj.configs[i], expect, atol=1e-9)
    assert traj.duration > 0 and traj.table_path_length > 0


def test_heuristic_reused_and_replan_splices(planners):
    cm = planners["empty"].costmap
    planner = LatticePlanner(cm, coarse_options())
    start, goal = (0.7, 0.6, 0.0), (1.6, 1.4, 0.0)
    first = planner.plan(start, goal)
    assert not first.heuristic_reused
    traj = first.trajectory
    # An obstacle appears on the future part of the path.
    occ = cm.occupied.copy()
    k = traj.waypoint_indices[len(traj.waypoint_indices) // 2]
    x, y = traj.table[k, :2]
    col, row = cm.world_to_cell(x, y)
    occ[row - 1 : row + 2, col - 1 : col + 2] = True
    moved = Costmap(occ, cm.resolution, cm.origin, cm.inflation)
    hit = first_collision(traj, moved, planner.options.footprint)
    assert hit is not None and hit.index > 0
    index = int(traj.waypoint_indices[1])
    rep = planner.replan(traj, index, goal, costmap=moved)
    assert rep.plan.found and not rep.must_stop and rep.collision is None
    assert rep.splice_index == index
    np.testing.assert_array_equal(rep.trajectory.configs[:index], traj.configs[:index])
    np.testing.assert_allclose(rep.trajectory.times[:index], traj.times[:index])
    # Same map and goal again: the Dijkstra grid is reused.
    again = planner.replan(rep.trajectory, index, goal)
    assert again.plan.heuristic_reused and again.plan.cost == pytest.approx(rep.plan.cost)
    # Obstacle inside the kept prefix: the spliced path collides, the robots must stop.
    occ2 = cm.occupied.copy()
    x, y = traj.robot2[index // 2, :2]
    col, row = cm.world_to_cell(x, y)
    occ2[row, col] = True
    blocked = Costmap(occ2, cm.resolution, cm.origin, cm.inflation)
    stop = planner.replan(traj, index, goal, costmap=blocked)
    assert stop.must_stop
    with pytest.raises(InvalidOptions, match="outside the trajectory"):
        planner.replan(traj, len(traj) + 5, goal)


def test_plot_plan_writes_png(planners, tmp_path):
    planner = planners["post"]
    res = planner.plan(*QUERIES["post"][0])
    out = plot_plan(planner.costmap, res.trajectory, tmp_path / "plan.png", title="test")
    assert out.exists() and out.stat().st_size > 1000


def test_start_equal_goal(planners):
    res = planners["empty"].plan((1.0, 1.0, 0.0), (1.0, 1.0, 0.0))
    assert res.found and res.cost == 0.0 and res.path == (res.start,)
    assert res.path[0] == DiscreteState(*res.start)


def test_heuristic_is_consistent_on_explored_edges(planners):
    planner = planners["post"]
    start, goal = QUERIES["post"][1]
    res = planner.plan(start, goal)
    frontier, seen = [res.start], {res.start}
    checked = 0
    while frontier and checked < 3000:
        s = frontier.pop()
        hs = planner.heuristic_value(s, res.goal)
        for succ, cost, _ in reference_successors(planner, s):
            hn = planner.heuristic_value(succ, res.goal)
            if np.isfinite(hn):
                assert hs <= cost + hn + 1e-9
            checked += 1
            if succ not in seen:
                seen.add(succ)
                frontier.append(succ)
    assert checked >= 3000


def test_heading_heuristic_bounds_are_below_every_edge_factor():
    """The per-(cell, heading) bound never exceeds the Eq. 4 cell-cost factor of an edge out of any
    state with that projection (the relaxation's admissibility), and is usually the footprint's."""
    from baseline.planning.heading_heuristic import build_relaxation, footprint_bounds

    occ = np.zeros((72, 88), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[30:40, 40:46] = True
    cm = Costmap(occ, 0.025, inflation=InflationOptions(radius=0.1))
    planner = LatticePlanner(cm)
    lat, table = planner.options.lattice, planner.table
    relax = build_relaxation(table)
    bound = footprint_bounds(relax, planner._cost.reshape(planner._height, planner._width), planner._inside)
    rng = np.random.default_rng(3)
    ny, nx = cm.shape
    checked = tight = 0
    for col, row in zip(rng.integers(0, nx, 30), rng.integers(0, ny, 30), strict=True):
        cell = planner._cell(int(col), int(row))
        for k in range(lat.num_headings):
            b = bound[cell * lat.num_headings + k]
            static = np.inf
            for ab in range(lat.num_joint_combos):
                state = DiscreteState(int(col), int(row), k, *lat.joint_pair(ab))
                c = table.combo(k, ab)
                fp = planner._cost[cell + planner._fp_off[table.fp_ptr[c] : table.fp_ptr[c + 1]]]
                static = min(static, fp.max())
                for _, cost, p in reference_successors(planner, state):
                    assert b <= cost / table.cost[p] + 1e-12
                    checked += 1
            tight += bool(b >= static)
    assert checked > 1000 and tight > 0.8 * 30 * lat.num_headings


def test_heading_heuristic_keeps_eps1_optimal_and_expands_less(planners):
    planner = planners["post"]
    start, goal = QUERIES["post"][1]
    with_h3 = planner.plan(start, goal)
    without = LatticePlanner(planner.costmap, coarse_options(heading_heuristic=False)).plan(start, goal)
    assert with_h3.optimal and without.optimal
    assert with_h3.cost == pytest.approx(without.cost, rel=1e-9)
    assert with_h3.expansions < without.expansions
    h3 = planner.heuristic_value(with_h3.start, with_h3.goal)
    assert h3 > LatticePlanner(planner.costmap, coarse_options(heading_heuristic=False)).heuristic_value(
        with_h3.start, with_h3.goal
    )


def test_truncated_heading_heuristic_is_recomputed_for_a_farther_start(planners):
    cm = planners["post"].costmap
    planner = LatticePlanner(cm, coarse_options(heading_heuristic_horizon=1.0))
    goal = (2.25, 1.2, 0.0)
    near = planner.plan((1.95, 0.5, 0.0), goal)
    far = planner.plan((0.65, 1.2, 0.0), goal)
    assert near.found and far.found and not far.heuristic_reused
    exact = coarse_options(heading_heuristic_horizon=math.inf)
    fresh = LatticePlanner(cm, exact).plan((0.65, 1.2, 0.0), goal)
    assert far.cost == pytest.approx(fresh.cost, rel=1e-9) and far.optimal
    again = planner.plan((0.65, 1.2, 0.0), goal)
    assert again.heuristic_reused and again.path == far.path


def test_expansion_budget_makes_plans_deterministic(planners):
    cm = planners["post"].costmap
    start, goal = QUERIES["post"][1]
    full = LatticePlanner(cm, coarse_options()).plan(start, goal)
    budget = max(full.first_solution_expansions + 1, full.expansions // 2)
    opts = coarse_options(time_limit=math.inf, max_expansions=budget, expansions_per_check=7)
    a = LatticePlanner(cm, opts).plan(start, goal)
    b = LatticePlanner(cm, opts).plan(start, goal)
    assert a.found and a.expansions <= budget
    assert a.path == b.path and a.epsilon == b.epsilon and a.expansions == b.expansions
    assert a.cost <= a.epsilon * full.cost * (1 + 1e-9)
    tiny = LatticePlanner(cm, coarse_options(time_limit=math.inf, max_expansions=1)).plan(start, goal)
    assert tiny.status is PlanStatus.TIMEOUT and tiny.expansions == 1
    with pytest.raises(InvalidOptions, match="max_expansions"):
        PlannerOptions(max_expansions=0)


def test_cost_codes_keep_non_integer_costs_exact():
    """The kernel reads cell costs as their ranks among the map's values: with a non-integer band
    cost, eps = 1 still equals exhaustive Dijkstra and every path edge the reference successor's."""
    occ = np.zeros((48, 60), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[18:30, 27:31] = True
    cm = Costmap(occ, 0.05, inflation=InflationOptions(mode="band", radius=0.2, band_cost=7.3))
    assert 7.3 in cm.cost
    planner = LatticePlanner(cm, coarse_options())
    res = planner.plan((0.65, 1.2, 0.0), (2.25, 1.0, 0.0))
    assert res.optimal
    ref = dijkstra(LatticeGraph(planner, res.goal), res.start)
    assert res.cost == pytest.approx(ref.cost, rel=1e-12)
    for s, t, p in zip(res.path, res.path[1:], res.primitives, strict=False):
        assert {q: succ for succ, _, q in reference_successors(planner, s)}[p] == t


def test_growing_search_arrays_change_nothing(planners, monkeypatch):
    """A search that starts with room for 16 states (so that every array grows and the hash table
    is rebuilt many times) expands, creates and returns exactly what the default one does."""
    from baseline.planning import _search_arrays

    planner = planners["post"]
    start, goal = QUERIES["post"][1]
    ref = planner.plan(start, goal)
    monkeypatch.setattr(_search_arrays, "INITIAL_CAPACITY", 16)
    small = planner.plan(start, goal)
    assert small.path == ref.path and small.cost == ref.cost
    assert small.expansions == ref.expansions and small.states_created == ref.states_created
    assert [it.cost for it in small.iterations] == [it.cost for it in ref.iterations]


@pytest.mark.parametrize("horizon", [math.inf, 1.2])
def test_bucket_dijkstra_equals_heap_dijkstra(horizon):
    """The heading heuristic's bucket-queue Dijkstra returns exactly the heap Dijkstra's distances
    (the same floating-point values), whole or truncated at a horizon."""
    from baseline.planning._tables import _bucket_queue_size
    from baseline.planning.heading_heuristic import (
        bucket_dijkstra,
        build_relaxation,
        dijkstra_args,
        footprint_bounds,
        relaxed_dijkstra,
    )

    occ = np.zeros((72, 88), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[30:40, 40:46] = True
    planner = LatticePlanner(Costmap(occ, 0.025, inflation=InflationOptions(radius=0.1)))
    relax = build_relaxation(planner.table)
    bound = footprint_bounds(relax, planner._cost.reshape(planner._height, planner._width), planner._inside)
    nh = planner.options.lattice.num_headings
    goal = planner.lattice_state((1.1, 0.4, 0.0))
    start = planner.lattice_state((1.1, 1.4, 0.0))
    assert planner.footprint_cost(goal) == planner.footprint_cost(start) == 1.0
    seeds = np.array([planner._cell(goal.col, goal.row) * nh + goal.heading])
    stop = planner._cell(start.col, start.row) * nh + start.heading if np.isfinite(horizon) else -1
    args = dijkstra_args(relax, bound, nh, seeds, planner._width, stop, horizon)
    heap, heap_limit = relaxed_dijkstra(*args)
    width, count = _bucket_queue_size(relax.move_cost, bound)
    buckets, bucket_limit = bucket_dijkstra(*args, width, count)
    assert np.array_equal(heap, buckets) and heap_limit == bucket_limit
    assert np.isfinite(heap_limit) == np.isfinite(horizon)
    assert np.isfinite(heap).sum() > 1000


def test_heuristics_kept_when_costs_only_grow():
    cm = small_map("empty")
    planner = LatticePlanner(cm, coarse_options())
    start, goal = (0.7, 0.6, 0.0), (2.2, 1.5, 0.0)
    first = planner.plan(start, goal)
    assert first.found and not first.heuristic_reused
    # A post appears between start and goal: every cell costs the same or more.
    grown = edited(cm, slice(18, 26), slice(27, 31), True)
    planner.set_costmap(grown)
    kept = planner.plan(start, goal)
    fresh = LatticePlanner(grown, coarse_options()).plan(start, goal)
    assert kept.heuristic_reused and not fresh.heuristic_reused
    assert kept.found and fresh.found and kept.epsilon == fresh.epsilon == 1.0
    # Still optimal on the new map: the old heuristic is a consistent lower bound there.
    assert kept.cost == pytest.approx(fresh.cost, rel=1e-12)
    assert kept.cost > first.cost
    # The post goes again: the map is the one the heuristics were computed on, so they are kept.
    planner.set_costmap(cm)
    back = planner.plan(start, goal)
    assert back.heuristic_reused and back.cost == pytest.approx(first.cost, rel=1e-12)
    # Computed with the post, then the post goes (cells cheaper than that): computed anew.
    on_post = LatticePlanner(grown, coarse_options())
    on_post.plan(start, goal)
    on_post.set_costmap(cm)
    again = on_post.plan(start, goal)
    assert not again.heuristic_reused and again.cost == pytest.approx(first.cost, rel=1e-12)
    # Switched off, a grown map drops them as before.
    off = LatticePlanner(cm, coarse_options(reuse_heuristics_on_growth=False))
    off.plan(start, goal)
    off.set_costmap(grown)
    assert not off.plan(start, goal).heuristic_reused


def test_heuristics_kept_over_a_few_cheaper_cells_and_retried_when_they_block():
    cm = small_map("empty")
    start, goal = (0.7, 0.6, 0.0), (2.2, 1.5, 0.0)
    fresh = LatticePlanner(cm, coarse_options()).plan(start, goal)
    post = edited(cm, slice(18, 26), slice(27, 31), True)
    shrunk = int(np.count_nonzero(cm.cost < post.cost))
    # Within the tolerance: kept (the old heuristic may overestimate there), still a path.
    planner = LatticePlanner(post, coarse_options(heuristic_shrink_tolerance=shrunk))
    planner.plan(start, goal)
    planner.set_costmap(cm)
    kept = planner.plan(start, goal)
    assert kept.heuristic_reused and kept.found and kept.cost >= fresh.cost - 1e-9
    # One cell over it: computed anew, optimal.
    planner = LatticePlanner(post, coarse_options(heuristic_shrink_tolerance=shrunk - 1))
    planner.plan(start, goal)
    planner.set_costmap(cm)
    anew = planner.plan(start, goal)
    assert not anew.heuristic_reused and anew.cost == pytest.approx(fresh.cost, rel=1e-12)
    # A wall that cuts the room: no path, and the heuristic is infinite beyond it. When a door
    # opens in it, the kept heuristic still says "no path"; the search retries on a fresh one.
    wall = small_map("wall")
    planner = LatticePlanner(wall, coarse_options(heuristic_shrink_tolerance=10_000))
    assert not planner.plan(start, goal).found
    door = edited(wall, slice(14, 34), slice(29, 31), False)
    planner.set_costmap(door)
    through = planner.plan(start, goal)
    best = LatticePlanner(door, coarse_options()).plan(start, goal)
    assert through.found and not through.heuristic_reused
    assert through.cost == pytest.approx(best.cost, rel=1e-12)


def test_plan_on_a_kept_inexact_heuristic_reports_no_bound():
    cm = small_map("empty")
    start, goal = (0.7, 0.6, 0.0), (2.2, 1.5, 0.0)
    post = edited(cm, slice(18, 26), slice(27, 31), True)
    shrunk = int(np.count_nonzero(cm.cost < post.cost))
    # Computed with the post, kept once the post goes (those cells got cheaper): inexact.
    planner = LatticePlanner(post, coarse_options(heuristic_shrink_tolerance=shrunk))
    on_post = planner.plan(start, goal)
    assert on_post.found and on_post.heuristic_exact and on_post.epsilon == 1.0 and on_post.optimal
    planner.set_costmap(cm)
    kept = planner.plan(start, goal)
    assert kept.heuristic_reused and kept.found and not kept.heuristic_exact
    # The search still ran its schedule down to eps = 1, but nothing is proven about the path.
    assert kept.iterations and kept.iterations[-1].epsilon == 1.0
    assert kept.epsilon == math.inf and not kept.optimal
    assert all(it.bound == math.inf for it in kept.iterations)
    assert math.isnan(kept.optimal_time)
    # A fresh planner on the same costmap reports its true bound (optimal here).
    fresh = LatticePlanner(cm, coarse_options()).plan(start, goal)
    assert fresh.heuristic_exact and not fresh.heuristic_reused
    assert fresh.epsilon == 1.0 and fresh.optimal and math.isfinite(fresh.optimal_time)
    # And rightly so: the kept heuristic led it to a costlier path than the optimum.
    assert kept.cost > fresh.cost * (1 + 1e-9)


def test_kept_heuristic_exact_again_once_recomputed_or_when_costs_only_grow():
    cm = small_map("empty")
    start, goal = (0.7, 0.6, 0.0), (2.2, 1.5, 0.0)
    post = edited(cm, slice(18, 26), slice(27, 31), True)
    shrunk = int(np.count_nonzero(cm.cost < post.cost))
    # One cell over the tolerance: computed anew on the cheaper map, exact.
    planner = LatticePlanner(post, coarse_options(heuristic_shrink_tolerance=shrunk - 1))
    planner.plan(start, goal)
    planner.set_costmap(cm)
    anew = planner.plan(start, goal)
    assert not anew.heuristic_reused and anew.heuristic_exact and anew.optimal
    # Kept over costs that only grew: still a consistent lower bound, the bound holds.
    planner.set_costmap(post)
    grown = planner.plan(start, goal)
    assert grown.heuristic_reused and grown.heuristic_exact
    assert grown.epsilon == 1.0 and grown.optimal
    best = LatticePlanner(post, coarse_options()).plan(start, goal)
    assert grown.cost == pytest.approx(best.cost, rel=1e-12)


def test_first_collision_matches_the_sample_by_sample_scan(planners):
    cm = planners["empty"].costmap
    planner = LatticePlanner(cm, coarse_options())
    traj = planner.plan((0.7, 0.6, 0.0), (2.2, 1.5, 0.0)).trajectory
    fo = planner.options.footprint

    def reference(costmap, start):
        ny, nx = costmap.shape
        for i in range(start, len(traj)):
            cells = footprint_cells(traj.configs[i], costmap, fo)
            out = (cells[:, 0] < 0) | (cells[:, 0] >= nx) | (cells[:, 1] < 0) | (cells[:, 1] >= ny)
            if out.any():
                return i, tuple(int(v) for v in cells[np.argmax(out)])
            hit = costmap.lethal[cells[:, 1], cells[:, 0]]
            if hit.any():
                return i, tuple(int(v) for v in cells[np.argmax(hit)])
        return None

    rng = np.random.default_rng(3)
    checked = 0
    for trial in range(12):
        occ = cm.occupied.copy()
        for _ in range(trial % 4):  # 0 to 3 random posts
            r, c = rng.integers(5, 43), rng.integers(5, 55)
            occ[r : r + 3, c : c + 3] = True
        small = trial >= 8  # a map cut short: the path leaves it
        if small:
            occ = occ[:, :40]
        m = Costmap(occ, cm.resolution, cm.origin, cm.inflation)
        for start in (0, len(traj) // 3):
            got = first_collision(traj, m, fo, start)
            want = reference(m, start)
            assert (got is None) == (want is None)
            if got is not None:
                assert (got.index, got.cell) == want and got.time == float(traj.times[got.index])
                checked += 1
    assert checked >= 4
    assert first_collision(traj, cm, fo, len(traj) + 3) is None


def test_direct_trajectory_runs_straight_to_the_goal_within_the_speed_limits():
    from baseline.planning.trajectory import TrajectoryOptions, direct_trajectory

    fo, to = FootprintOptions(), TrajectoryOptions()
    start, goal = (1.0, 0.5, math.pi - 0.05), (1.12, 0.46, -math.pi + 0.1)  # yaw across the wrap
    traj = direct_trajectory(start, goal, fo, to)
    assert np.allclose(traj.table[0], start, atol=1e-9)
    assert np.allclose(traj.table[-1, :2], goal[:2], atol=1e-9)
    assert math.remainder(traj.table[-1, 2] - goal[2], math.tau) == pytest.approx(0.0, abs=1e-9)
    # The shorter way round: 0.15 rad, not 2 pi - 0.15.
    turn = np.abs(np.diff(np.unwrap(traj.table[:, 2]))).sum()
    assert turn == pytest.approx(0.15, abs=1e-9)
    # The table's centre moves on the segment; the grasp stays nominal; poses are the pivot model's.
    d = traj.table[:, :2] - np.asarray(start[:2])
    u = np.subtract(goal[:2], start[:2])
    assert np.allclose(d[:, 0] * u[1] - d[:, 1] * u[0], 0.0, atol=1e-9)
    assert np.allclose(traj.configs[:, 3:], 0.0)
    poses = system_poses(traj.configs, fo)
    assert np.allclose(traj.robot1, poses.robot1) and np.allclose(traj.robot2, poses.robot2)
    # Timed at the slowest limit: no sample moves faster than the limits allow.
    dt = np.diff(traj.times)
    assert np.all(dt > 0) and np.all(dt <= to.dt + 1e-12)
    for poses_i, vmax in ((traj.robot1, to.v1_max), (traj.robot2, to.v2_max)):
        assert np.all(np.hypot(*np.diff(poses_i[:, :2], axis=0).T) / dt <= vmax + 1e-9)
    assert np.all(np.abs(np.diff(np.unwrap(traj.robot1[:, 2]))) / dt <= to.omega_max + 1e-9)


def test_costmap_exponential_decay_matches_its_formula():
    occ = np.zeros((1, 40), bool)
    occ[0, 0] = True
    opts = InflationOptions(mode="exponential", radius=0.29, decay=12.0, max_cost=90.0, min_cost=5.0)
    cm = Costmap(occ, 0.025, inflation=opts)
    d = np.arange(40) * 0.025  # each cell's distance to the obstacle cell [m]
    expected = np.where(d <= 0.29, np.maximum(np.round(90.0 * np.exp(-12.0 * (d - 0.025))), 5.0), 1.0)
    expected[0] = np.inf
    np.testing.assert_array_equal(cm.cost[0], expected)
    assert cm.cost[0, 1] == 90.0 and cm.cost[0, 11] == 5.0 and cm.cost[0, 12] == 1.0
    assert np.all(np.diff(cm.cost[0, 1:]) <= 0)  # never cheaper nearer the obstacle
    with pytest.raises(InvalidOptions, match="decay"):
        InflationOptions(mode="exponential", decay=0.0)
    with pytest.raises(InvalidOptions, match="exponential"):
        InflationOptions(mode="cone")
