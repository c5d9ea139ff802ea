"""Table 3 of the paper (planner statistics) on the five paper maps, plus map-size scaling.

Usage::

    python -m benchmarks.planner --json runs/planner.json [--pairs 20] [--time-limit 5]

For each paper map: the map's own start/goal plus random start/goal pairs (seeded; table-centre
poses on a 10 cm grid with headings on multiples of 45 deg, 1.5-3 m apart, clear footprints,
joinable by the rigid pair according to ``envs.maps.pair_path_exists``). Times are search times
with numba compilation excluded (the kernels are warmed up first and cached on disk); the Dijkstra
grid's time is reported apart (it is computed once per map and goal and reused on replans).

Two lattices run on the same queries: the default (2.5 cm cells, 16 headings, relative angles
+-1 step) and the same with 5 cm cells (costmap rasterised at 5 cm too). Queries whose start or
goal is boxed in on either lattice (no collision-free primitive out of it) are skipped.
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
    "heuristic_ms": "Heuristic grids (per map/goal, not in the times above) [ms]",
    "first_total_ms": "Initial solution incl. heuristic grids [ms]",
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
        "status": res.status.value,
        "epsilon": res.epsilon,
        "first_ms": res.first_solution_time * 1e3,
        "first_expansions": res.first_solution_expansions,
        "optimal_ms": res.optimal_time * 1e3,
        "total_expansions": res.expansions,
        "reached_eps1": bool(res.optimal),
        "heuristic_ms": res.heuristic_time * 1e3,
        "first_total_ms": (res.first_solution_time + res.heuristic_time) * 1e3,
        "search_ms": res.search_time * 1e3,
        "cost_s": res.cost,
        "states": res.states_created,
    }
    if res.trajectory is not None:
        traj = res.trajectory
        row.update(
            length_m=traj.table_path_length,
            duration_s=traj.duration,
            velocity_mps=traj.table_path_length / max(traj.duration, 1e-9),
            primitives=len(res.primitives),
        )
    return row


def stats(rows: list[dict[str, Any]], key: str) -> dict[str, float]:
    vals = np.array([r[key] for r in rows if key in r and np.isfinite(r[key]) and r[key] >= 0])
    if vals.size == 0:
        return {"n": 0, "median": math.nan, "mean": math.nan, "std": math.nan}
    return {
        "n": int(vals.size),
        "median": float(np.median(vals)),
        "mean": float(vals.mean()),
        "std": float(vals.std()),
    }


def variants(time_limit: float) -> dict[str, PlannerOptions]:
    """The default 2.5 cm lattice and a 5 cm lattice (same primitives, costmap at 5 cm)."""
    fine = PlannerOptions(time_limit=time_limit)
    coarse = dataclasses.replace(fine, lattice=dataclasses.replace(fine.lattice, resolution=0.05))
    return {"2.5 cm": fine, "5 cm": coarse}


def paper_maps(
    opts: dict[str, PlannerOptions], pairs: int, plot: Path | None, only: list[str] | None = None
) -> dict[str, Any]:
    from envs.maps import load_map, named_maps

    out: dict[str, Any] = {v: {"maps": {}, "rows": []} for v in opts}
    for m, name in enumerate(named_maps()):
        if only and name not in only:
            continue
        spec = load_map(name)
        planners = {}
        for v, o in opts.items():
            grid = spec.occupancy_grid(o.lattice.resolution)
            planners[v] = LatticePlanner(Costmap.from_occupancy_grid(grid), o)
        first = next(iter(planners.values()))
        queries = [
            q
            for q in sample_pairs(spec, first, pairs + 10, seed=1000 + m)
            if all(_valid(pl, q) for pl in planners.values())
        ][:pairs]
        for v, planner in planners.items():
            rows = []
            for k, (start, goal) in enumerate(queries):
                row = run_query(planner, start, goal)
                row.update(
                    map=name, pair=k, start=[start.x, start.y, start.theta], goal=[goal.x, goal.y, goal.theta]
                )
                rows.append(row)
                if plot is not None and m == 0 and k == 0 and v == "2.5 cm" and row["status"] == "found":
                    res = planner.plan(start, goal)
                    plot_plan(
                        planner.costmap,
                        res.trajectory,
                        plot,
                        planner.options.footprint,
                        title=f"{name}: eps = {res.epsilon:.2g}, cost {res.cost:.0f} s, "
                        f"table path {res.trajectory.table_path_length:.2f} m",
                    )
            out[v]["maps"][name] = {
                "queries": len(rows),
                **{k: stats(rows, k) for k in ("first_ms", "optimal_ms")},
                "reached_eps1": float(np.mean([r["reached_eps1"] for r in rows])),
            }
            out[v]["rows"] += rows
            d = out[v]["maps"][name]
            print(
                f"  {name} [{v}]: {len(rows)} queries, median first {d['first_ms']['median']:.1f} ms, "
                f"eps=1 reached {d['reached_eps1']:.0%}",
                flush=True,
            )
    return out


def _valid(planner: LatticePlanner, query: tuple) -> bool:
    """Clear footprints, and at least one collision-free primitive from each end on this lattice.

    (On a coarse lattice a tight pose can be boxed in: valid, but with no move out of it.)
    """
    try:
        states = [planner.lattice_state(p) for p in query]
        return all(np.isfinite(planner.footprint_cost(s)) and planner.successors(s) for s in states)
    except ValueError:  # OutOfMap
        return False


def scaling(opts: dict[str, PlannerOptions], seeds: int) -> list[dict[str, Any]]:
    from envs.maps import GeneratorOptions, generate_cluttered_map

    configs = [
        (
            10.0,
            GeneratorOptions(
                room_size=(10.0, 10.0),
                obstacle_count=(30, 40),
                min_start_goal_distance=5.0,
                max_start_goal_distance=8.0,
            ),
        ),
        (
            30.0,
            GeneratorOptions(
                room_size=(30.0, 30.0),
                obstacle_count=(250, 300),
                min_start_goal_distance=15.0,
                max_start_goal_distance=25.0,
            ),
        ),
    ]
    rows = []
    for size, gen in configs:
        for seed in range(seeds):
            t0 = time.perf_counter()
            spec = generate_cluttered_map(seed, gen)
            gen_s = time.perf_counter() - t0
            for v, options in opts.items():
                costmap = Costmap.from_occupancy_grid(spec.occupancy_grid(options.lattice.resolution))
                planner = LatticePlanner(costmap, options)
                row = run_query(planner, spec.start, spec.goal)
                row.update(
                    lattice=v,
                    size_m=size,
                    seed=seed,
                    generate_s=gen_s,
                    obstacles=len(spec.obstacles),
                    cells=int(np.prod(costmap.shape)),
                    straight_m=math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y),
                )
                rows.append(row)
                print(
                    f"  {size:.0f} m seed {seed} [{v}]: {row['status']}, first {row['first_ms']:.0f} ms, "
                    f"eps {row['epsilon']:.2f}",
                    flush=True,
                )
    return rows


def fmt(s: dict[str, float]) -> str:
    if s["n"] == 0:
        return "-"
    return f"{s['mean']:.4g} +- {s['std']:.4g}"


def main() -> None:  # long: a CLI read top to bottom
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=20, help="start/goal pairs per paper map")
    p.add_argument("--time-limit", type=float, default=5.0, help="ARA* time limit [s]")
    p.add_argument("--scaling-seeds", type=int, default=2, help="generated maps per size")
    p.add_argument(
        "--scaling-time-limit", type=float, default=20.0, help="ARA* time limit on the generated maps [s]"
    )
    p.add_argument("--maps", default="", help="comma-separated subset of the paper maps (default: all)")
    p.add_argument("--lattices", default="", help="comma-separated subset of the lattices: 2.5cm,5cm")
    p.add_argument(
        "--plot", type=Path, default=Path("docs/planner_paper_1.png"), help="PNG of the first paper-map plan"
    )
    args = p.parse_args()
    opts = variants(args.time_limit)
    if args.lattices:
        keep = {x.replace(" ", "") for x in args.lattices.split(",")}
        opts = {v: o for v, o in opts.items() if v.replace(" ", "") in keep}
    t0 = time.perf_counter()
    warm_up()
    for o in opts.values():  # compile / load every kernel specialisation before timing
        LatticePlanner(Costmap(np.zeros((60, 60), bool), o.lattice.resolution), o)
    print(f"numba warm-up (excluded from every figure): {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    paper = paper_maps(opts, args.pairs, args.plot, [m for m in args.maps.split(",") if m])
    summary: dict[str, Any] = {}
    for v, d in paper.items():
        rows = d["rows"]
        found = [r for r in rows if r["status"] == "found"]
        summary[v] = {k: stats(rows if k.endswith("ms") or "expansions" in k else found, k) for k in LABELS}
        summary[v]["share_reaching_eps1"] = float(np.mean([r["reached_eps1"] for r in rows]))
        summary[v]["queries"] = len(rows)
    table = []
    for k, label in LABELS.items():
        ref = PAPER.get(k)
        row = [label, f"{ref[0]:.4g} +- {ref[1]:.4g}" if ref else "-"]
        for v in opts:
            row += [fmt(summary[v][k]), f"{summary[v][k]['median']:.4g}"]
        table.append(row)
    table.append(
        ["Share reaching eps = 1 within the limit", "100 %"]
        + sum(([f"{100 * summary[v]['share_reaching_eps1']:.0f} %", "-"] for v in opts), [])
    )
    first_v = next(iter(opts))
    lat = opts[first_v].lattice
    header = ["metric", "paper mean +- std"]
    for v in opts:
        header += [f"{v} mean +- std", f"{v} median"]
    print_table(
        f"Table 3, paper maps ({summary[first_v]['queries']} queries; {lat.num_headings} headings, "
        f"relative angles +-{lat.joint_limit_steps} step of {math.degrees(lat.heading_step):.1f} deg; "
        f"eps {opts[first_v].initial_epsilon:g} step {opts[first_v].epsilon_step:g}; "
        f"limit {args.time_limit:g} s; search times, numba warm)",
        header,
        table,
    )
    per_map = []
    for v, d in paper.items():
        per_map += [
            [
                name,
                v,
                m["queries"],
                f"{m['first_ms']['median']:.4g}",
                f"{m['optimal_ms']['median']:.4g}",
                f"{100 * m['reached_eps1']:.0f} %",
            ]
            for name, m in d["maps"].items()
        ]
    print_table(
        "Per paper map (medians)",
        ["map", "lattice", "queries", "first [ms]", "eps=1 [ms]", "eps=1 reached"],
        per_map,
    )
    paper_s = time.perf_counter() - t0
    scale_opts = {v: dataclasses.replace(o, time_limit=args.scaling_time_limit) for v, o in opts.items()}
    scale = scaling(scale_opts, args.scaling_seeds) if args.scaling_seeds > 0 else []
    if scale:
        print_table(
            f"Scaling on generated maps (one query per map, limit {args.scaling_time_limit:g} s)",
            [
                "size [m]",
                "lattice",
                "seed",
                "cells",
                "obstacles",
                "straight [m]",
                "status",
                "heuristic [ms]",
                "first [ms]",
                "eps=1 [ms]",
                "final eps",
                "expansions",
                "length [m]",
            ],
            [
                [
                    r["size_m"],
                    r["lattice"],
                    r["seed"],
                    r["cells"],
                    r["obstacles"],
                    f"{r['straight_m']:.2f}",
                    r["status"],
                    f"{r['heuristic_ms']:.0f}",
                    f"{r['first_ms']:.0f}",
                    f"{r['optimal_ms']:.0f}",
                    f"{r['epsilon']:.2f}",
                    r["total_expansions"],
                    f"{r.get('length_m', math.nan):.2f}",
                ]
                for r in scale
            ],
        )
    write_json(
        args.json,
        {
            "options": {v: dataclasses.asdict(o) for v, o in opts.items()},
            "paper_reference": PAPER,
            "summary": summary,
            "per_map": {v: d["maps"] for v, d in paper.items()},
            "queries": {v: d["rows"] for v, d in paper.items()},
            "scaling": scale,
            "paper_maps_wall_s": paper_s,
            "notes": "search times exclude numba compilation and the heuristic grids (reported apart)",
        },
    )


if __name__ == "__main__":
    main()
