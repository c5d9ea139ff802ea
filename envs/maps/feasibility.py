"""A conservative path-existence check for the rigid carried pair.

:func:`pair_path_search` runs a breadth-first search over ``(x, y, heading)`` cells with the pair
frozen in its nominal configuration (two robots, their arms and the table; see
:func:`envs.maps.spec.pair_footprint`). From a state the pair may translate to any of the 8
neighbouring cells or rotate in place about the table centre by one heading step.

Why it is conservative (a "feasible" answer implies a real collision-free motion):

* obstacles are rasterised with every cell they overlap (``conservative=True``), plus the walls;
* for each move, the *swept* region of the footprint is covered by convex hulls (the hull of the
  footprint at both ends of a translation; for a rotation, hulls over four sub-steps padded by
  the arc's sagitta), and every cell such a hull overlaps must be free;
* the exact start and goal poses are joined to their nearest lattice states by the same swept
  checks.

The planner's pivots (object and second-robot rotations) can only do better, so a map that passes
here is feasible for the planner too; a map that fails may still be feasible for it.

Per-heading collision masks are computed with one FFT correlation per move kernel; the search is
then a vectorised wavefront over boolean arrays.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from envs.errors import MapError
from envs.maps._polygons import convex_hull, polygon_touch_mask
from envs.maps.grid import OccupancyGrid
from envs.maps.spec import MapSpec, Pose2D, pair_footprint

_MOVES = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
"""The 8 translation moves as (d_row, d_col): +x, +x+y, +y, -x+y, -x, -x-y, -y, +x-y."""
_ROTATION_SUBSTEPS = 4


@dataclass(frozen=True)
class PairPathResult:
    """Outcome of :func:`pair_path_search`.

    Attributes:
        feasible: whether a collision-free lattice path joins start and goal.
        steps: number of lattice moves on the path found (-1 when infeasible).
        path: table-centre poses from start to goal [m, rad] (empty when infeasible).
        length: table-centre path length [m] (translation moves only; inf when infeasible).
        reachable_states: number of lattice states reached by the search.
        reason: why the search failed ("" when feasible).
    """

    feasible: bool
    steps: int
    path: tuple[Pose2D, ...]
    length: float
    reachable_states: int
    reason: str = ""


@dataclass(frozen=True, eq=False)
class _Kernels:
    """Footprint cell masks, relative to the table-centre cell, ``(2K+1, 2K+1)`` each."""

    radius: int
    static: np.ndarray  # (H, 2K+1, 2K+1)
    translate: np.ndarray  # (H, 8, 2K+1, 2K+1)
    rotate: np.ndarray  # (H, 2K+1, 2K+1): sweep from heading h to h + 1


def _heading_angle(h: int, headings: int) -> float:
    return 2.0 * math.pi * h / headings


def _touch(polys: list[np.ndarray], gx: np.ndarray, gy: np.ndarray, half: float, pad: float):
    mask = np.zeros(gx.shape, dtype=bool)
    for poly in polys:
        mask |= polygon_touch_mask(poly, gx, gy, half, pad)
    return mask


def _hulls(a: list[np.ndarray], b: list[np.ndarray]) -> list[np.ndarray]:
    return [convex_hull(np.concatenate([pa, pb])) for pa, pb in zip(a, b, strict=True)]


def _rotation_hulls(x: float, y: float, th0: float, th1: float) -> tuple[list[np.ndarray], float]:
    """Convex hulls covering the footprint rotating about (x, y) from th0 to th1, and their pad."""
    reach = max(float(np.max(np.hypot(*(p - (x, y)).T))) for p in pair_footprint(Pose2D(x, y)))
    step = (th1 - th0) / _ROTATION_SUBSTEPS
    sagitta = reach * (1.0 - math.cos(abs(step) / 2.0))
    hulls: list[np.ndarray] = []
    for k in range(_ROTATION_SUBSTEPS):
        a = pair_footprint(Pose2D(x, y, th0 + k * step))
        b = pair_footprint(Pose2D(x, y, th0 + (k + 1) * step))
        hulls += _hulls(a, b)
    return hulls, sagitta + 1e-9


@functools.lru_cache(maxsize=16)
def _kernels(resolution: float, headings: int) -> _Kernels:
    reach = max(float(np.max(np.hypot(*p.T))) for p in pair_footprint(Pose2D(0.0, 0.0)))
    radius = math.ceil(reach / resolution) + 3
    offsets = np.arange(-radius, radius + 1) * resolution
    gx, gy = np.meshgrid(offsets, offsets)
    half = resolution / 2
    n = 2 * radius + 1
    static = np.zeros((headings, n, n), dtype=bool)
    translate = np.zeros((headings, len(_MOVES), n, n), dtype=bool)
    rotate = np.zeros((headings, n, n), dtype=bool)
    for h in range(headings):
        th = _heading_angle(h, headings)
        here = pair_footprint(Pose2D(0.0, 0.0, th))
        static[h] = _touch(here, gx, gy, half, 0.0)
        for m, (dr, dc) in enumerate(_MOVES):
            there = pair_footprint(Pose2D(dc * resolution, dr * resolution, th))
            translate[h, m] = _touch(_hulls(here, there), gx, gy, half, 0.0)
        hulls, pad = _rotation_hulls(0.0, 0.0, th, _heading_angle(h + 1, headings))
        rotate[h] = _touch(hulls, gx, gy, half, pad)
    for arr in (static, translate, rotate):
        arr.setflags(write=False)
    return _Kernels(radius, static, translate, rotate)


def _collision_masks(occupied: np.ndarray, kernels: np.ndarray, radius: int) -> np.ndarray:
    """For each kernel, which cells would put an occupied cell under it (outside = occupied).

    Args:
        occupied: ``(ny, nx)`` boolean grid.
        kernels: ``(M, 2K+1, 2K+1)`` boolean masks of cell offsets.
        radius: K.

    Returns:
        ``(M, ny, nx)`` boolean: True where the kernel centred on the cell hits an occupied cell.
    """
    ny, nx = occupied.shape
    padded = np.pad(occupied, radius, constant_values=True).astype(np.float64)
    n = 2 * radius + 1
    shape = (padded.shape[0] + n - 1, padded.shape[1] + n - 1)
    f_occ = np.fft.rfft2(padded, shape)
    # correlation = convolution with the flipped kernel
    f_ker = np.fft.rfft2(kernels[:, ::-1, ::-1].astype(np.float64), shape)
    full = np.fft.irfft2(f_occ[None] * f_ker, shape)
    valid = full[:, n - 1 : n - 1 + ny, n - 1 : n - 1 + nx]
    return valid > 0.5


def _shift(src: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """``out[..., r + dr, c + dc] = src[..., r, c]``, zero-filled."""
    out = np.zeros_like(src)
    ny, nx = src.shape[-2:]
    rs_dst = slice(max(dr, 0), ny + min(dr, 0))
    rs_src = slice(max(-dr, 0), ny + min(-dr, 0))
    cs_dst = slice(max(dc, 0), nx + min(dc, 0))
    cs_src = slice(max(-dc, 0), nx + min(-dc, 0))
    out[..., rs_dst, cs_dst] = src[..., rs_src, cs_src]
    return out


@dataclass(frozen=True, eq=False)
class _Lattice:
    grid: OccupancyGrid
    headings: int
    free: np.ndarray  # (H, ny, nx)
    translate_ok: np.ndarray  # (H, 8, ny, nx): move m from the cell is collision-free
    rotate_ok: np.ndarray  # (H, ny, nx): rotation h -> h + 1 at the cell is collision-free


def _build_lattice(grid: OccupancyGrid, headings: int) -> _Lattice:
    ker = _kernels(grid.resolution, headings)
    n_moves = len(_MOVES)
    stack = np.concatenate([ker.static, ker.translate.reshape(-1, *ker.static.shape[1:]), ker.rotate])
    hits = _collision_masks(grid.occupied, stack, ker.radius)
    h = headings
    free = ~hits[:h]
    translate_ok = ~hits[h : h + h * n_moves].reshape(h, n_moves, *grid.shape)
    rotate_ok = ~hits[h + h * n_moves :]
    return _Lattice(grid, headings, free, translate_ok, rotate_ok)


def _region_free(grid: OccupancyGrid, polys: list[np.ndarray], pad: float = 0.0) -> bool:
    """Whether every cell the polygons overlap is inside the grid and free."""
    half = grid.resolution / 2
    for poly in polys:
        lo, hi = poly.min(axis=0) - pad, poly.max(axis=0) + pad
        r0, c0 = grid.world_to_cell(lo[0], lo[1])
        r1, c1 = grid.world_to_cell(hi[0], hi[1])
        if not (grid.in_bounds(r0, c0) and grid.in_bounds(r1, c1)):
            return False
        rows, cols = np.arange(r0, r1 + 1), np.arange(c0, c1 + 1)
        gx, gy = grid.cell_to_world(*np.meshgrid(rows, cols, indexing="ij"))
        if np.any(grid.occupied[r0 : r1 + 1, c0 : c1 + 1] & polygon_touch_mask(poly, gx, gy, half, pad)):
            return False
    return True


def _snap(lattice: _Lattice, pose: Pose2D) -> tuple[tuple[int, int, int] | None, str]:
    """A lattice state near a pose that the pose joins by a collision-free motion.

    The motion is a rotation to the nearest lattice heading, then a translation to one of the 3 x 3
    cells around the pose (nearest first).
    """
    grid, headings = lattice.grid, lattice.headings
    row0, col0 = grid.world_to_cell(pose.x, pose.y)
    h = round(pose.theta / (2 * math.pi / headings)) % headings
    th = pose.theta
    th_snap = th + math.remainder(_heading_angle(h, headings) - th, 2 * math.pi)
    hulls, pad = _rotation_hulls(pose.x, pose.y, th, th_snap)
    if not _region_free(grid, hulls, pad):
        return None, "rotating it to the nearest lattice heading hits an occupied cell"
    here = pair_footprint(Pose2D(pose.x, pose.y, th_snap))
    cells = [(int(row0) + dr, int(col0) + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
    centres = [grid.cell_to_world(r, c) for r, c in cells]
    order = np.argsort([math.hypot(x - pose.x, y - pose.y) for x, y in centres], kind="stable")
    for k in order:
        (row, col), (cx, cy) = cells[k], centres[k]
        if not grid.in_bounds(row, col) or not lattice.free[h, row, col]:
            continue
        there = pair_footprint(Pose2D(float(cx), float(cy), th_snap))
        if _region_free(grid, _hulls(here, there)):
            return (h, row, col), ""
    return None, "no nearby lattice state is joined to it without hitting an occupied cell"


def _wavefront(
    lattice: _Lattice, start: tuple[int, int, int], goal: tuple[int, int, int] | None
) -> np.ndarray:
    """BFS distances from start (``-1`` unreached); stops once the goal (if any) is reached."""
    dist = np.full(lattice.free.shape, -1, dtype=np.int32)
    frontier = np.zeros(lattice.free.shape, dtype=bool)
    frontier[start] = True
    dist[start] = 0
    step = 0
    while frontier.any() and (goal is None or dist[goal] < 0):
        step += 1
        new = np.zeros_like(frontier)
        for m, (dr, dc) in enumerate(_MOVES):
            new |= _shift(frontier & lattice.translate_ok[:, m], dr, dc)
        new |= np.roll(frontier & lattice.rotate_ok, 1, axis=0)
        new |= np.roll(frontier, -1, axis=0) & lattice.rotate_ok
        new &= dist < 0
        dist[new] = step
        frontier = new
    return dist


def _predecessors(lattice: _Lattice, state: tuple[int, int, int]):
    """States that reach ``state`` in one collision-free move."""
    h, r, c = state
    ny, nx = lattice.grid.shape
    for m, (dr, dc) in enumerate(_MOVES):
        pr, pc = r - dr, c - dc
        if 0 <= pr < ny and 0 <= pc < nx and lattice.translate_ok[h, m, pr, pc]:
            yield (h, pr, pc)
    hp = (h - 1) % lattice.headings
    if lattice.rotate_ok[hp, r, c]:
        yield (hp, r, c)
    if lattice.rotate_ok[h, r, c]:
        yield ((h + 1) % lattice.headings, r, c)


def pair_path_search(
    spec: MapSpec,
    resolution: float = 0.05,
    headings: int = 16,
    time_s: float | None = None,
) -> PairPathResult:
    """Search a collision-free motion of the rigid nominal pair from start to goal.

    Args:
        spec: the map.
        resolution: lattice cell side [m], > 0.
        headings: number of lattice headings (rotation step ``2 pi / headings``), >= 4.
        time_s: simulated time [s] whose obstacle layout to use (moving obstacles); None = static.

    Returns:
        The search outcome; ``feasible`` is conservative (see the module docstring).

    Raises:
        MapError: on a non-positive resolution or fewer than 4 headings.
    """
    if isinstance(headings, bool) or not isinstance(headings, int) or headings < 4:
        raise MapError(f"headings must be an integer >= 4, got {headings!r}")
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise MapError(f"resolution must be a positive finite number [m], got {resolution!r}")
    grid = spec.occupancy_grid(float(resolution), conservative=True, time_s=time_s)
    lattice = _build_lattice(grid, headings)
    start, why = _snap(lattice, spec.start)
    if start is None:
        return PairPathResult(False, -1, (), math.inf, 0, f"start: {why}")
    goal, why = _snap(lattice, spec.goal)
    if goal is None:
        return PairPathResult(False, -1, (), math.inf, 0, f"goal: {why}")
    dist = _wavefront(lattice, start, goal)
    reached = int(np.count_nonzero(dist >= 0))
    if dist[goal] < 0:
        return PairPathResult(False, -1, (), math.inf, reached, "no lattice path joins them")
    states = [goal]
    while states[-1] != start:
        k = dist[states[-1]]
        states.append(next(p for p in _predecessors(lattice, states[-1]) if dist[p] == k - 1))
    states.reverse()
    poses = [spec.start]
    for h, r, c in states:
        x, y = grid.cell_to_world(r, c)
        poses.append(Pose2D(float(x), float(y), _heading_angle(h, headings)))
    poses.append(spec.goal)
    xy = np.array([(p.x, p.y) for p in poses])
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    return PairPathResult(True, len(states) - 1, tuple(poses), length, reached)


def pair_path_exists(spec: MapSpec, resolution: float = 0.05, headings: int = 16) -> bool:
    """Whether the rigid nominal pair can move from start to goal (conservative).

    Args:
        spec: the map.
        resolution: lattice cell side [m].
        headings: number of lattice headings.

    Returns:
        True only when :func:`pair_path_search` finds a collision-free lattice path.
    """
    return pair_path_search(spec, resolution, headings).feasible
