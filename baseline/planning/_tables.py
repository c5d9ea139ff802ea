"""The planner's precomputed tables: footprint and sweep cell runs, bucket-queue sizes, part offsets.

Built once per primitive table (cached) or per costmap, and handed to the compiled search.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from baseline.planning.footprint import system_poses
from baseline.planning.lattice import PrimitiveTable


@dataclass(frozen=True, eq=False)
class _Runs:
    """Cell sets as horizontal runs ``(dj, i0, length)``.

    One set per combo (its footprint) and one per primitive (its start footprint plus sweep).
    """

    levels: int
    fp_ptr: np.ndarray
    fp: np.ndarray
    sw_ptr: np.ndarray
    sw: np.ndarray

    @staticmethod
    def flat_offsets(runs: np.ndarray, width: int, n: int) -> np.ndarray:
        """Two reads per run into the flat sparse table (level ``m`` starts at ``m * n``)."""
        lev = np.floor(np.log2(runs[:, 2])).astype(np.int64)
        first = lev * n + runs[:, 0] * width + runs[:, 1]
        second = first + runs[:, 2] - (1 << lev)
        return np.stack([first, second], axis=-1).ravel()


_RUN_KEY = 1 << 21
"""Cell offsets ``(i, j)`` (|i|, |j| < 2**20) pack into ``(j + 2**20) * 2**21 + i + 2**20``."""


def _cell_runs(cells: np.ndarray) -> np.ndarray:
    # Distinct cells sorted by row, then column: one sort of packed int64 keys (np.unique over
    # rows sorts void views, ten times slower).
    c = np.asarray(cells, dtype=np.int64)
    half = _RUN_KEY // 2
    keys = np.unique((c[:, 1] + half) * _RUN_KEY + (c[:, 0] + half))
    cells = np.stack([keys % _RUN_KEY - half, keys // _RUN_KEY - half], axis=-1)
    brk = np.ones(len(cells), dtype=bool)
    brk[1:] = (cells[1:, 1] != cells[:-1, 1]) | (cells[1:, 0] != cells[:-1, 0] + 1)
    starts = np.flatnonzero(brk)
    lengths = np.diff(np.append(starts, len(cells)))
    return np.stack([cells[starts, 1], cells[starts, 0], lengths], axis=-1)


@functools.lru_cache(maxsize=8)
def _run_tables(table: PrimitiveTable) -> _Runs:
    fp_runs, sw_runs = [], []
    ncomb = table.fp_ptr.size - 1
    for c in range(ncomb):
        fp = table.fp[table.fp_ptr[c] : table.fp_ptr[c + 1]]
        fp_runs.append(_cell_runs(fp))
        for p in range(int(table.comb_ptr[c]), int(table.comb_ptr[c + 1])):
            sw = table.swept[table.swept_ptr[p] : table.swept_ptr[p + 1]]
            sw_runs.append(_cell_runs(np.concatenate([fp, sw])))

    def pack(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        ptr = np.zeros(len(parts) + 1, dtype=np.int64)
        ptr[1:] = 2 * np.cumsum([len(x) for x in parts])
        return ptr, np.concatenate(parts).astype(np.int64).reshape(-1, 3)

    fp_ptr, fp = pack(fp_runs)
    sw_ptr, sw = pack(sw_runs)
    longest = int(max(fp[:, 2].max(), sw[:, 2].max()))
    return _Runs(int(np.floor(np.log2(longest))) + 1, fp_ptr, fp, sw_ptr, sw)


def _bucket_queue_size(move_cost: np.ndarray, f_bound: np.ndarray) -> tuple[float, int] | None:
    """Bucket width [s] and count of :func:`bucket_dijkstra` for these bounds (None: use the heap).

    The width is a hair below the smallest relaxed edge cost (smallest move cost times the smallest
    finite bound); the count, a power of two, exceeds the largest edge cost over the width plus 1.
    """
    finite = f_bound[np.isfinite(f_bound)]
    if finite.size == 0 or not finite.min() > 0.0:
        return None
    width = float(move_cost.min() * finite.min()) * (1.0 - 1e-6)
    span = float(move_cost.max() * finite.max()) / width + 2.0
    if not (width > 0.0 and span < 2**22):
        return None
    return width, 1 << int(math.ceil(math.log2(span)))


def _heading_costs(table: PrimitiveTable) -> tuple[float, float]:
    """Per-heading-step lower bounds of the heading term of the heuristic [s].

    Only rotations change robot 1's heading, by one step each. ``c_max`` is the cheapest rotation;
    ``c_add`` is the cheapest rotation once the grid term's share (robot 1's travel at the grid
    scale) is taken off, so that ``grid + dk * c_add`` stays consistent.
    """
    lat = table.options
    k = np.arange(table.num_primitives)
    c = np.searchsorted(table.comb_ptr, k, side="right") - 1
    heading = c // lat.num_joint_combos
    turns = table.nk != heading
    if not turns.any():
        return 0.0, 0.0
    min_df = min(lat.difficulty.__dict__.values())
    travel = np.hypot(table.di, table.dj) * lat.resolution * min_df / lat.v1_max
    c_max = float(table.cost[turns].min())
    c_add = float(max((table.cost[turns] - travel[turns]).min(), 0.0))
    return c_add * (1.0 - 1e-9), c_max * (1.0 - 1e-9)


def _max_within(cost: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """Largest cost within ``radius`` [m] of each cell (``inf`` beyond the grid)."""
    n = int(np.floor(max(radius, 0.0) / resolution))
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1]
    disc = (np.hypot(xx, yy) * resolution) <= max(radius, 0.0) + 1e-9
    return ndimage.maximum_filter(cost, footprint=disc, mode="constant", cval=np.inf)


def _part_offsets(table: PrimitiveTable) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Rounded cell offsets of robot 2's pelvis and the table centre from robot 1's cell, per combo.

    Also returns the grid scales [s/m] of their heuristic terms: the largest ``s`` such that every
    primitive costs at least ``s`` times the octile length of the part's rounded cell move, so
    that the terms are consistent whatever the rounding (with the weight argument of
    :mod:`baseline.planning.heuristic`: every cell near each part's path is in the sweep).
    """
    lat = table.options
    res = lat.resolution
    combos = np.arange(lat.num_headings * lat.num_joint_combos)
    k, ab = np.divmod(combos, lat.num_joint_combos)
    ja, jb = np.divmod(ab, lat.num_joint_values)
    dth = lat.heading_step
    zero = np.zeros(combos.size)
    cfg = np.stack(
        [zero, zero, k * dth, (ja - lat.joint_limit_steps) * dth, (jb - lat.joint_limit_steps) * dth], axis=-1
    )
    poses = system_poses(cfg, table.footprint)
    o2 = np.round(poses.robot2[:, :2] / res).astype(np.int64)
    oc = np.round(poses.table[:, :2] / res).astype(np.int64)
    prim = np.arange(table.num_primitives)
    c0 = np.searchsorted(table.comb_ptr, prim, side="right") - 1
    c1 = table.nk * lat.num_joint_combos + table.nab
    scales = []
    for off in (o2, oc):
        move = np.abs(np.stack([table.di, table.dj], axis=-1) + off[c1] - off[c0])
        octile = move.max(axis=1) + (np.sqrt(2.0) - 1.0) * move.min(axis=1)
        moving = octile > 0
        scales.append(float((table.cost[moving] / (octile[moving] * res)).min()) * (1 - 1e-9))
    return o2, oc, scales[0], scales[1]
