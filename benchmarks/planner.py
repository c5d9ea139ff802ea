"""Table 3 of the paper (planner statistics) on the five paper maps, plus map-size scaling.

Usage::

    python -m benchmarks.planner --json runs/planner.json [--pairs 20] [--time-limit 5]

For each paper map: the map's own start/goal plus random start/goal pairs (seeded; table-centre
poses on a 10 cm grid with headings on multiples of 45 deg, 1.5-3 m apart, clear footprints,
joinable by the rigid pair according to ``envs.maps.pair_path_exists``). Times are search times
with numba compilation excluded (the kernels are warmed up first and cached on disk); the Dijkstra
grid's time is reported apart (it is computed once per map and goal and reused on replans).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from baseline.planning import Costmap, LatticePlanner, PlannerOptions, plot_plan, warm_up
from benchmarks.common import parser, print_table, write_json

PAPER = {
    "first_ms": (12.0, 13.0),
    "optimal_ms": (170.0, 68.0),
    "first_expansions": (195.6, 161.3),
    "total_expansions": (3346.0, 1674.3),
    "length_m": (2.27, 0.19),
    "duration_s": (94.28, 18.14),
    "velocity_mps": (0.025, 0.003),
}
LABELS = {
    "first_ms": "Initial solution time (eps = 3) [ms]",
    "optimal_ms": "Optimal solution time (eps = 1) [ms]",
    "first_expansions": "Initial node expansions",
    "total_expansions": "Total number of expansions",
    "length_m": "Trajectory length (table centre) [m]",
    "duration_s": "Total execution time [s]",
    "velocity_mps": "Average velocity [m/s]",
    "heuristic_ms": "Dijkstra grid (once per map/goal) [ms]",
}


def _pose(x: float, y: float, theta: float) -> Any:
    from envs.maps import Pose2D

    return Pose2D(x, y, theta)


def valid_poses(spec: Any, planner: LatticePlanner, step: float = 0.1) -> list[Any]:
    """Table-centre poses on a ``step`` grid, headings on multiples of 45 deg, with clear footprints."""
    x0, y0, x1, y1 = spec.room
    out = []
    for x in np.arange(x0 + step / 2, x1, step):
        for y in np.arange(y0 + step / 2, y1, step):
            for k in range(8):
                pose = _pose(float(x), float(y), k * math.pi / 4)
                try:
                    dataclasses.replace(spec, start=pose, moving=())
                    if np.isfinite(planner.footprint_cost(planner.lattice_state(pose))):
                        out.append(pose)
                except ValueError:  # envs.errors.MapError (a ValueError) or OutOfMap
                    continue
    return out


def sample_pairs(spec: Any, planner: LatticePlanner, count: int, seed: int) -> list[tuple]:
    """The map's own start/goal and ``count - 1`` random pairs the rigid pair can join."""
    from envs.maps import pair_path_exists

    rng = np.random.default_rng(seed)
    poses = valid_poses(spec, planner)
    pairs = [(spec.start, spec.goal)]
    tries = 0
    while len(pairs) < count and tries < 4000 and len(poses) > 1:
        tries += 1
        a, b = (poses[i] for i in rng.choice(len(poses), 2, replace=False))
        if not 1.5 <= math.hypot(b.x - a.x, b.y - a.y) <= 3.0:
            continue
        if pair_path_exists(dataclasses.replace(spec, start=a, goal=b, moving=()), 0.05, 16):
            pairs.append((a, b))
    return pairs


def run_query(planner: LatticePlanner, start: Any, goal: Any) -> dict[str, Any]:
    res = planner.plan(start, goal)
    row: dict[str, Any] = {
        "status": res.status.value, "epsilon": res.epsilon,
        "first_ms": res.first_solution_time * 1e3, "first_expansions": res.first_solution_expansions,
        "optimal_ms": res.optimal_time * 1e3, "total_expansions": res.expansions,
        "reached_eps1": bool(res.optimal), "heuristic_ms": res.heuristic_time * 1e3,
        "search_ms": res.search_time * 1e3, "cost_s": res.cost, "states": res.states_created,
    }
    if res.trajectory is not None:
        traj = res.trajectory
        row.update(length_m=traj.table_path_length, duration_s=traj.duration,
                   velocity_mps=traj.table_path_length / max(traj.duration, 1e-9),
                   primitives=len(res.primitives))
    return row


def stats(rows: list[dict[str, Any]], key: str) -> dict[str, float]:
    vals = np.array([r[key] for r in rows if key in r and np.isfinite(r[key]) and r[key] >= 0])
    if vals.size == 0:
        return {"n": 0, "median": math.nan, "mean": math.nan, "std": math.nan}
    return {"n": int(vals.size), "median": float(np.median(vals)), "mean": float(vals.mean()),
            "std": float(vals.std())}


def paper_maps(options: PlannerOptions, pairs: int, plot: Path | None) -> dict[str, Any]:
    from envs.maps import load_map, named_maps

    out: dict[str, Any] = {"maps": {}, "rows": []}
    for m, name in enumerate(named_maps()):
        spec = load_map(name)
        costmap = Costmap.from_occupancy_grid(spec.occupancy_grid(options.lattice.resolution))
        planner = LatticePlanner(costmap, options)
        queries = sample_pairs(spec, planner, pairs, seed=1000 + m)
        rows = []
        for k, (start, goal) in enumerate(queries):
            row = run_query(planner, start, goal)
            row.update(map=name, pair=k, start=[start.x, start.y, start.theta],
                       goal=[goal.x, goal.y, goal.theta])
            rows.append(row)
            if plot is not None and m == 0 and k == 0 and row["status"] == "found":
                res = planner.plan(start, goal)
                plot_plan(costmap, res.trajectory, plot, options.footprint,
                          title=f"{name}: eps = {res.epsilon:.2g}, cost {res.cost:.0f} s, "
                                f"table path {res.trajectory.table_path_length:.2f} m")
        out["maps"][name] = {"queries": len(rows), **{k: stats(rows, k) for k in
                                                      ("first_ms", "optimal_ms")},
                             "reached_eps1": float(np.mean([r["reached_eps1"] for r in rows]))}
        out["rows"] += rows
        print(f"  {name}: {len(rows)} queries, median first {out['maps'][name]['first_ms']['median']:.1f}"
              f" ms, eps=1 reached {out['maps'][name]['reached_eps1']:.0%}", flush=True)
    return out


def scaling(options: PlannerOptions, seeds: int) -> list[dict[str, Any]]:
    from envs.maps import GeneratorOptions, generate_cluttered_map

    configs = [
        (10.0, GeneratorOptions(room_size=(10.0, 10.0), obstacle_count=(30, 40),
                                min_start_goal_distance=5.0, max_start_goal_distance=8.0)),
        (30.0, GeneratorOptions(room_size=(30.0, 30.0), obstacle_count=(250, 300),
                                min_start_goal_distance=15.0, max_start_goal_distance=25.0)),
    ]
    rows = []
    for size, gen in configs:
        for seed in range(seeds):
            t0 = time.perf_counter()
            spec = generate_cluttered_map(seed, gen)
            gen_s = time.perf_counter() - t0
            costmap = Costmap.from_occupancy_grid(spec.occupancy_grid(options.lattice.resolution))
            planner = LatticePlanner(costmap, options)
            row = run_query(planner, spec.start, spec.goal)
            row.update(size_m=size, seed=seed, generate_s=gen_s, obstacles=len(spec.obstacles),
                       cells=int(np.prod(costmap.shape)),
                       straight_m=math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y))
            rows.append(row)
            print(f"  {size:.0f} m seed {seed}: {row['status']}, first {row['first_ms']:.0f} ms, "
                  f"eps {row['epsilon']:.2f}", flush=True)
    return rows


def fmt(s: dict[str, float]) -> str:
    if s["n"] == 0:
        return "-"
    return f"{s['mean']:.4g} +- {s['std']:.4g}"


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=20, help="start/goal pairs per paper map")
    p.add_argument("--time-limit", type=float, default=5.0, help="ARA* time limit [s]")
    p.add_argument("--scaling-seeds", type=int, default=2, help="generated maps per size")
    p.add_argument("--plot", type=Path, default=Path("docs/planner_paper_1.png"),
                   help="PNG of the first paper-map plan")
    args = p.parse_args()
    options = PlannerOptions(time_limit=args.time_limit)
    t0 = time.perf_counter()
    warm_up()
    print(f"numba warm-up (excluded from every figure): {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    paper = paper_maps(options, args.pairs, args.plot)
    rows = paper["rows"]
    found = [r for r in rows if r["status"] == "found"]
    summary = {k: stats(rows if k.endswith("ms") or "expansions" in k else found, k)
               for k in LABELS}
    reached = float(np.mean([r["reached_eps1"] for r in rows])) if rows else math.nan
    table = []
    for k, label in LABELS.items():
        ref = PAPER.get(k)
        table.append([label, f"{ref[0]:.4g} +- {ref[1]:.4g}" if ref else "-", fmt(summary[k]),
                      f"{summary[k]['median']:.4g}", summary[k]["n"]])
    table.append(["Share reaching eps = 1 within the limit", "100 %", f"{100 * reached:.0f} %",
                  "-", len(rows)])
    lat = options.lattice
    print_table(
        f"Table 3, paper maps ({len(rows)} queries; lattice {lat.resolution * 100:.1f} cm, "
        f"{lat.num_headings} headings, relative angles +-{lat.joint_limit_steps} step; "
        f"eps {options.initial_epsilon:g} step {options.epsilon_step:g}; limit {args.time_limit:g} s)",
        ["metric", "paper mean +- std", "ours mean +- std", "ours median", "n"], table)
    per_map = [[name, d["queries"], f"{d['first_ms']['median']:.4g}",
                f"{d['optimal_ms']['median']:.4g}", f"{100 * d['reached_eps1']:.0f} %"]
               for name, d in paper["maps"].items()]
    print_table("Per paper map (medians)", ["map", "queries", "first [ms]", "eps=1 [ms]",
                                            "eps=1 reached"], per_map)
    paper_s = time.perf_counter() - t0
    scale = scaling(options, args.scaling_seeds) if args.scaling_seeds > 0 else []
    print_table("Scaling on generated maps (one query per map)",
                ["size [m]", "seed", "cells", "obstacles", "straight [m]", "status", "heuristic [ms]",
                 "first [ms]", "eps=1 [ms]", "final eps", "expansions", "length [m]"],
                [[r["size_m"], r["seed"], r["cells"], r["obstacles"], f"{r['straight_m']:.2f}",
                  r["status"], f"{r['heuristic_ms']:.0f}", f"{r['first_ms']:.0f}",
                  f"{r['optimal_ms']:.0f}", f"{r['epsilon']:.2f}", r["total_expansions"],
                  f"{r.get('length_m', math.nan):.2f}"] for r in scale])
    write_json(args.json, {
        "options": dataclasses.asdict(options), "paper_reference": PAPER,
        "summary": summary, "share_reaching_eps1": reached, "per_map": paper["maps"],
        "queries": rows, "scaling": scale, "paper_maps_wall_s": paper_s,
        "notes": "times exclude numba compilation (warm-up) and the Dijkstra grid, reported apart",
    })


if __name__ == "__main__":
    main()
