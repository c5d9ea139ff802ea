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

:func:`pick_pair_poses` chooses a start and a goal on an occupancy grid (a ROS map) in a few
whole-array passes over the same lattice: FFT correlations for where the pair may translate and
rotate, a distance transform for the clearance, a connected-component labelling for what it
reaches.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import fft as sfft
from scipy import ndimage
from scipy.sparse import coo_matrix, csgraph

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

    The correlations run as single-precision FFTs of a fast length, 16 kernels at a time: the
    counts are integers and the rounding error stays far below the 0.5 threshold.

    Args:
        occupied: ``(ny, nx)`` boolean grid.
        kernels: ``(M, 2K+1, 2K+1)`` boolean masks of cell offsets.
        radius: K.

    Returns:
        ``(M, ny, nx)`` boolean: True where the kernel centred on the cell hits an occupied cell.
    """
    ny, nx = occupied.shape
    padded = np.pad(occupied, radius, constant_values=True).astype(np.float32)
    n = 2 * radius + 1
    shape = tuple(sfft.next_fast_len(d + n - 1, real=True) for d in padded.shape)
    f_occ = sfft.rfft2(padded, shape)
    out = np.empty((len(kernels), ny, nx), dtype=bool)
    for k in range(0, len(kernels), 16):
        # correlation = convolution with the flipped kernel
        f_ker = sfft.rfft2(kernels[k : k + 16, ::-1, ::-1].astype(np.float32), shape)
        full = sfft.irfft2(f_occ[None] * f_ker, shape)
        out[k : k + 16] = full[:, n - 1 : n - 1 + ny, n - 1 : n - 1 + nx] > 0.5
    return out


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
    return _snap_to(lattice.grid, lattice.free, pose)


def _snap_to(grid: OccupancyGrid, free: np.ndarray, pose: Pose2D) -> tuple[tuple[int, int, int] | None, str]:
    """:func:`_snap` onto the states where ``free`` (``(H, ny, nx)``) is True."""
    headings = free.shape[0]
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
        if not grid.in_bounds(row, col) or not free[h, row, col]:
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


@dataclass(frozen=True)
class PairPoses:
    """Outcome of :func:`pick_pair_poses`.

    Attributes:
        start: table-centre start pose, in the grid's frame [m, rad].
        goal: table-centre goal pose, in the grid's frame [m, rad].
        lattice_resolution: side of the lattice cells the poses were chosen on [m].
        candidates: heading-0 known-free lattice states reachable from the anchor (the other pose
            was chosen among them).
    """

    start: Pose2D
    goal: Pose2D
    lattice_resolution: float
    candidates: int


def _block_any(cells: np.ndarray, k: int) -> np.ndarray:
    """``k x k`` blocks of a boolean grid reduced with ``any``; cells past the grid count as True."""
    ny, nx = cells.shape
    if k == 1:
        return np.array(cells, dtype=bool)
    padded = np.pad(cells, ((0, -ny % k), (0, -nx % k)), constant_values=True)
    return padded.reshape(padded.shape[0] // k, k, padded.shape[1] // k, k).any(axis=(1, 3))


def _masks(occupied: np.ndarray, kernels: np.ndarray, radius: int) -> np.ndarray:
    """:func:`_collision_masks`, computing each distinct kernel once (the pair is symmetric)."""
    flat = kernels.reshape(len(kernels), -1)
    unique, index = np.unique(flat, axis=0, return_inverse=True)
    hits = _collision_masks(occupied, unique.reshape(-1, *kernels.shape[1:]), radius)
    return hits[np.ravel(index)]


def _components(
    movable: np.ndarray, rotate_ok: np.ndarray
) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
    """Connected components of the states ``(h, row, col)`` where ``movable``.

    Two states are joined by a translation between 8-neighbouring cells (both movable: every
    translation from either is collision-free) or by a rotation ``h -> h + 1`` in place where
    ``rotate_ok[h]``.

    Returns:
        ``(layers, offsets, component)``: per heading, the ``(ny, nx)`` labels of its 8-connected
        movable regions (0: not movable); heading ``h``'s label ``l`` is region
        ``offsets[h] + l - 1``; ``component[region]`` is the region's component.
    """
    headings = movable.shape[0]
    eight = np.ones((3, 3), dtype=bool)
    layers, sizes = zip(*(ndimage.label(movable[h], structure=eight) for h in range(headings)), strict=True)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    rows, cols = [], []
    for h in range(headings):
        nxt = (h + 1) % headings
        both = rotate_ok[h] & movable[h] & movable[nxt]
        n = max(sizes[nxt], 1)  # the distinct (region at h, region at h + 1) pairs, as codes a n + b
        codes = (layers[h][both].astype(np.int64) - 1) * n + layers[nxt][both] - 1
        codes = (
            np.flatnonzero(np.bincount(codes)) if codes.size and codes.max() < 1 << 24 else np.unique(codes)
        )
        rows.append(codes // n + offsets[h])
        cols.append(codes % n + offsets[nxt])
    count = int(offsets[-1])
    row, col = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(row.size, dtype=np.int8), (row, col)), shape=(count, count))
    _, component = csgraph.connected_components(graph, directed=False)
    return tuple(layers), offsets[:-1], component


def pick_pair_poses(
    blocked: np.ndarray,
    known_free: np.ndarray,
    resolution: float,
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    goal_distance: float = 2.3,
    lattice_resolution: float = 0.05,
    headings: int = 16,
) -> PairPoses:
    """Deterministic start and goal poses where the rigid nominal pair fits and moves, vectorised.

    Poses are in the grid's frame (origin at cell ``(0, 0)``'s lower-left corner, x along columns).
    The lattice has ``headings`` headings and cells of ``k`` x ``k`` grid cells, ``k`` the least
    integer with ``k * resolution >= lattice_resolution``; a lattice cell is blocked when one of its
    grid cells is (or lies past the grid), known free when all are. A state is *movable* when the
    pair there, translated by one cell in any of the 8 directions, overlaps no blocked cell (FFT
    correlations with :func:`pair_path_search`'s swept footprints); the movable states' connected
    components (:func:`_components`: translations between neighbouring cells, rotations in place by
    one heading step, each a move of :func:`pair_path_search`'s lattice) say what is reachable. The
    anchor is the given pose (joined to the lattice as :func:`pair_path_search` joins its ends), else
    the heading-0 movable known-free cell farthest from all others (Euclidean distance transform);
    the other pose is the heading-0 movable known-free state reachable from it whose distance to it
    is closest to ``goal_distance`` (the first in row-major order).

    Args:
        blocked: ``(ny, nx)`` boolean, True on obstacles (and whatever the pair must avoid).
        known_free: ``(ny, nx)`` boolean, True where a pose's centre may lie.
        resolution: grid cell side [m], > 0.
        start: a given start pose [m, rad], or None to choose one.
        goal: a given goal pose [m, rad], or None to choose one.
        goal_distance: the start-goal distance aimed at [m].
        lattice_resolution: least lattice cell side [m], > 0.
        headings: number of lattice headings, >= 4.

    Returns:
        The poses; a given pose is returned unchanged, a chosen one has heading 0.

    Raises:
        MapError: on bad arguments, when no cell fits the pair, a given pose is not joined to the
            lattice, or no second pose is reachable.
    """
    blocked = np.asarray(blocked, dtype=bool)
    known_free = np.asarray(known_free, dtype=bool)
    if blocked.ndim != 2 or blocked.shape != known_free.shape or min(blocked.shape) < 1:
        raise MapError(
            f"blocked and known_free must be non-empty 2D arrays of one shape, got {blocked.shape} "
            f"and {known_free.shape}"
        )
    for name, value in (("resolution", resolution), ("lattice_resolution", lattice_resolution)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise MapError(f"{name} must be a positive finite number [m], got {value!r}")
    if isinstance(headings, bool) or not isinstance(headings, int) or headings < 4:
        raise MapError(f"headings must be an integer >= 4, got {headings!r}")
    k = max(1, math.ceil(lattice_resolution / resolution - 1e-9))
    grid = OccupancyGrid(_block_any(blocked, k), k * float(resolution), (0.0, 0.0))
    ker = _kernels(grid.resolution, headings)
    stack = np.concatenate([ker.translate.any(axis=1), ker.rotate])
    hits = _masks(grid.occupied, stack, ker.radius)
    movable, rotate_ok = ~hits[:headings], ~hits[headings:]
    candidates = movable[0] & ~_block_any(~known_free, k)
    if not candidates.any():
        raise MapError("no pose of the map fits the pair footprint (robots + table) with room to move")
    given = start if start is not None else goal
    if given is None:
        clearance = ndimage.distance_transform_edt(candidates)
        anchor = (0, *(int(i) for i in np.unravel_index(int(np.argmax(clearance)), grid.shape)))
        x, y = grid.cell_to_world(anchor[1], anchor[2])
        given = Pose2D(float(x), float(y), 0.0)
    else:
        snapped, why = _snap_to(grid, movable, given)
        if snapped is None:
            raise MapError(f"the given start/goal pose cannot be used: {why}")
        anchor = snapped
    layers, offsets, component = _components(movable, rotate_ok)
    target = component[offsets[anchor[0]] + layers[anchor[0]][anchor[1:]] - 1]
    ours = np.concatenate([[False], component[: offsets[1]] == target])  # heading 0's label -> reached
    reach = ours[layers[0]] & candidates
    if anchor[0] == 0:
        reach[anchor[1], anchor[2]] = False
    if not reach.any():
        raise MapError("no second pose reachable by the pair from the first one in the map")
    rows, cols = np.nonzero(reach)
    ax, ay = grid.cell_to_world(anchor[1], anchor[2])
    gx, gy = grid.cell_to_world(rows, cols)
    best = int(np.argmin(np.abs(np.hypot(gx - ax, gy - ay) - goal_distance)))
    other = Pose2D(float(gx[best]), float(gy[best]), 0.0)
    first, second = (given, other) if goal is None else (other, given)
    return PairPoses(first, second, grid.resolution, len(rows))
