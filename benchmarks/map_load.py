"""Load time of ROS maps as map specs: nav2's depot map, rotated, and a synthetic 1,000 x 1,700 map.

    python -m benchmarks.map_load [--json PATH] [--repeats 3]

Each case is a full :func:`envs.maps.ros.load_ros_map` (read and classify the image, merge the
boxes, choose the start and goal, validate the spec). "first" is the map's first load (which also
builds the footprint kernels when its lattice resolution is new to the process: tb3_sandbox's
0.05 m, the 0.03 m map's 0.06 m), "best" the best of ``--repeats`` further loads. The synthetic map
is a warehouse (an unknown margin, walls, racks of shelves with aisles, pallets and sensor speckle)
written with :func:`envs.maps.ros.save_ros_map`; the target is 5 s a map.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import parser, print_table, write_json
from envs.maps.ros import load_ros_map, read_ros_map, save_ros_map

DEPOT = Path("/work/shared/data/ros_maps/depot.yaml")
TB3 = Path(__file__).resolve().parents[1] / "tests" / "data" / "tb3_sandbox.yaml"
TARGET_S = 5.0


def synthetic_warehouse(shape: tuple[int, int] = (1000, 1700), seed: int = 0) -> np.ndarray:
    """A warehouse occupancy grid in ROS values (100 occupied, 0 free, -1 unknown), row 0 at the bottom.

    Args:
        shape: ``(ny, nx)`` cells.
        seed: seed of the pallets and the speckle.

    Returns:
        ``(ny, nx)`` int8 grid.
    """
    ny, nx = shape
    rng = np.random.default_rng(seed)
    grid = np.full(shape, -1, dtype=np.int8)
    margin, wall = 20, 6
    grid[margin : ny - margin, margin : nx - margin] = 100
    grid[margin + wall : ny - margin - wall, margin + wall : nx - margin - wall] = 0
    # racks: columns of shelves 30 x 260 cells, aisles 90 cells wide, a cross aisle in the middle
    for c0 in range(margin + 120, nx - margin - 150, 120):
        for r0 in (margin + 90, ny // 2 + 60):
            grid[r0 : r0 + 260, c0 : c0 + 30] = 100
    for _ in range(60):  # pallets in the aisles
        r, c = rng.integers(margin + 40, ny - margin - 60), rng.integers(margin + 40, nx - margin - 60)
        grid[r : r + rng.integers(15, 40), c : c + rng.integers(15, 40)] = 100
    free = np.flatnonzero(grid.ravel() == 0)
    grid.ravel()[rng.choice(free, 400, replace=False)] = 100  # speckle
    return grid


def _time_loads(path: Path, repeats: int) -> dict[str, float | int | str]:
    start = time.perf_counter()
    spec = load_ros_map(path)
    first = time.perf_counter() - start
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        again = load_ros_map(path)
        best = min(best, time.perf_counter() - start)
    assert again == spec, "load_ros_map is not deterministic"
    cells = read_ros_map(path)
    return {
        "cells": "x".join(str(n) for n in cells.occupied.shape),
        "resolution_m": cells.resolution,
        "yaw_rad": cells.origin[2],
        "boxes": len(spec.obstacles),
        "first_s": first,
        "best_s": best,
        "start_goal_m": math.hypot(spec.goal.x - spec.start.x, spec.goal.y - spec.start.y),
    }


def _rotated_copy(src: Path, folder: Path, yaw: float) -> Path:
    cells = read_ros_map(src)
    return save_ros_map(
        folder / f"{src.stem}_yaw.yaml", cells.occupancy(), cells.resolution, (*cells.origin[:2], yaw)
    ).yaml


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="loads timed after the first one, per map")
    args = p.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="map_load_"))
    try:
        cases = {"tb3_sandbox": TB3}
        if DEPOT.is_file():
            cases["depot"] = DEPOT
            cases["depot, yaw 0.5 rad"] = _rotated_copy(DEPOT, folder, 0.5)
        warehouse = synthetic_warehouse()
        for res in (0.03, 0.05):
            path = folder / f"warehouse_{round(res * 100)}cm.yaml"
            cases[f"synthetic warehouse {res} m"] = save_ros_map(path, warehouse, res, (0.0, 0.0)).yaml
        results = {name: _time_loads(path, args.repeats) for name, path in cases.items()}
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print_table(
        f"load_ros_map times (target: <= {TARGET_S:g} s a map)",
        ["map", "cells", "res [m]", "yaw [rad]", "boxes", "first [s]", "best [s]", "start-goal [m]"],
        [
            [name, r["cells"], r["resolution_m"], r["yaw_rad"], r["boxes"], r["first_s"], r["best_s"],
             r["start_goal_m"]]
            for name, r in results.items()
        ],
    )  # fmt: skip
    write_json(args.json, {"target_s": TARGET_S, "maps": results})


if __name__ == "__main__":
    main()
