"""Heading-aware heuristic: a backward Dijkstra over the (x, y, heading) relaxation of the lattice.

The 5-D lattice state ``(cell, k, a, b)`` is projected onto robot 1's ``(cell, k)``. The relaxed
graph has an edge ``(cell, k) -> (cell + d, k')`` for every primitive of any relative-angle pair
``(a, b)`` at heading ``k`` that moves robot 1 by ``d`` and turns it to ``k'`` (pivot motions, which
change neither, are self-loops and dropped), with the cost

    ``min over those primitives of g(p)  *  max(F(cell, k), F(cell + d, k'))``

where ``g(p)`` is the Eq. 3 cost and ``F(cell, k)`` is a lower bound, over every pair ``(a, b)``, of
the largest cell cost that *every* primitive leaving or entering that state touches (the state's
footprint plus the thin ring of the sweep around it). Every 5-D edge costs at least its projection,
so the relaxed distance to the goal's projection is an admissible and consistent heuristic of the
5-D search (eps = 1 stays optimal). Unlike the 2-D grids it sees the whole system's footprint (both
robots and the table, at every heading), the difficulty factors of Table 1 per direction of travel
and the cost of turning.

``F`` is computed per costmap (:func:`footprint_bounds`, reused by every goal on that map); the
Dijkstra per goal (:func:`relaxed_dijkstra`), cached with the other grids.

Fast evaluation of ``F``: the footprint of ``(k, a, b)`` is three rectangles (robot 1 at heading
``k``, the table at ``k + a``, robot 2 at ``k + a + b + K/2``). For each part and orientation, the
cells common to every state using it (relative to the part's rounded centre) form a fixed shape; its
largest cost at every cell comes from horizontal runs read in a row-wise sparse table of window
maxima (two reads a run). ``F(cell, k)`` is then the minimum over ``(a, b)`` of the largest of three
reads: a lower bound of the true footprint cost, because each shape is a subset of the footprint.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from baseline.planning.footprint import footprint_rectangles
from baseline.planning.heuristic import _pop, _push
from baseline.planning.lattice import PrimitiveTable

_KEY = 1 << 20
"""Cell offsets ``(di, dj)`` are packed as ``dj * _KEY + di`` for set operations."""


def _keys(cells: np.ndarray) -> np.ndarray:
    return np.unique(cells[:, 1].astype(np.int64) * _KEY + cells[:, 0].astype(np.int64))


def _unkey(keys: np.ndarray) -> np.ndarray:
    dj = np.floor_divide(keys + _KEY // 2, _KEY)
    return np.stack([keys - dj * _KEY, dj], axis=-1)


@dataclass(frozen=True, eq=False)
class Relaxation:
    """Lattice-only data of the heading heuristic (independent of the map).

    Attributes:
        n_head: number of headings.
        n_comb: number of relative-angle pairs.
        shape_ptr: ``(S + 1,)`` start of each part shape's runs.
        run_dj: row offset of each run [cells].
        run_i0: first column offset of each run [cells].
        run_len: length of each run [cells].
        combo_shape: ``(C, 3)`` part shape of each combo (robot 1, table, robot 2).
        combo_off: ``(C, 3, 2)`` rounded cell offset of each part's shape.
        move_k: ``(M,)`` heading before each relaxed move (moves sorted by the heading after).
        move_d: ``(M, 2)`` robot 1's cell offset of each move.
        move_cost: ``(M,)`` cheapest Eq. 3 cost of the move over the pairs ``(a, b)`` [s].
        move_ptr: ``(K + 1,)`` start of the moves ending at each heading.
    """

    n_head: int
    n_comb: int
    shape_ptr: np.ndarray
    run_dj: np.ndarray
    run_i0: np.ndarray
    run_len: np.ndarray
    combo_shape: np.ndarray
    combo_off: np.ndarray
    move_k: np.ndarray
    move_d: np.ndarray
    move_cost: np.ndarray
    move_ptr: np.ndarray


def _core_cells(table: PrimitiveTable) -> list[np.ndarray]:
    """Per combo, the cell keys touched by every primitive leaving or entering its states."""
    lat = table.options
    ncomb = lat.num_headings * lat.num_joint_combos
    fp = [_keys(table.footprint_cells(*divmod(c, lat.num_joint_combos))) for c in range(ncomb)]
    core: list[np.ndarray | None] = [None] * ncomb
    for c in range(ncomb):
        for p in range(int(table.comb_ptr[c]), int(table.comb_ptr[c + 1])):
            sw = table.swept[table.swept_ptr[p] : table.swept_ptr[p + 1]]
            touched = np.union1d(fp[c], _keys(sw)) if len(sw) else fp[c]
            core[c] = touched if core[c] is None else np.intersect1d(core[c], touched, assume_unique=True)
            c2 = int(table.nk[p]) * lat.num_joint_combos + int(table.nab[p])
            back = touched - (int(table.dj[p]) * _KEY + int(table.di[p]))
            core[c2] = back if core[c2] is None else np.intersect1d(core[c2], back, assume_unique=True)
    return [fp[c] if x is None else x for c, x in enumerate(core)]


@functools.lru_cache(maxsize=8)
def build_relaxation(table: PrimitiveTable) -> Relaxation:  # long: the relaxed graph, edge kind by kind
    """Precompute the part shapes and the relaxed moves of a primitive table (cached)."""
    lat = table.options
    nh, nab = lat.num_headings, lat.num_joint_combos
    ncomb = nh * nab
    res = lat.resolution
    core = _core_cells(table)
    # Part centres and orientations of every combo.
    combos = np.arange(ncomb)
    k, ab = np.divmod(combos, nab)
    ja, jb = np.divmod(ab, lat.num_joint_values)
    a, b = ja - lat.joint_limit_steps, jb - lat.joint_limit_steps
    dth = lat.heading_step
    cfg = np.stack([np.zeros(ncomb), np.zeros(ncomb), k * dth, a * dth, b * dth], axis=-1)
    rects = footprint_rectangles(cfg, table.footprint)  # (C, 3, 5)
    orient = np.stack([k % nh, (k + a) % nh, (k + a + b + nh // 2) % nh], axis=-1)
    off = np.round(rects[:, :, :2] / res).astype(np.int64)
    groups: dict[tuple[int, int], list[int]] = {}
    for c in range(ncomb):
        for part in range(3):
            groups.setdefault((part, int(orient[c, part])), []).append(c)
    combo_shape = np.zeros((ncomb, 3), dtype=np.int64)
    shape_ptr = [0]
    runs: list[tuple[int, int, int]] = []
    for sid, ((part, _), members) in enumerate(sorted(groups.items())):
        shape = None
        for c in members:
            rel = core[c] - (int(off[c, part, 1]) * _KEY + int(off[c, part, 0]))
            shape = rel if shape is None else np.intersect1d(shape, rel, assume_unique=True)
            combo_shape[c, part] = sid
        cells = _unkey(np.asarray(shape))
        order = np.lexsort((cells[:, 0], cells[:, 1]))
        cells = cells[order]
        i = 0
        while i < len(cells):
            j = i
            while j + 1 < len(cells) and cells[j + 1, 1] == cells[i, 1]:
                if cells[j + 1, 0] != cells[j, 0] + 1:
                    break
                j += 1
            runs.append((int(cells[i, 1]), int(cells[i, 0]), j - i + 1))
            i = j + 1
        shape_ptr.append(len(runs))
    # Relaxed moves: projections of all primitives, cheapest per (k, d, k').
    moves: dict[tuple[int, int, int, int], float] = {}
    for c in range(ncomb):
        kc = c // nab
        for p in range(int(table.comb_ptr[c]), int(table.comb_ptr[c + 1])):
            key = (int(table.nk[p]), kc, int(table.di[p]), int(table.dj[p]))
            if key[2] == 0 and key[3] == 0 and key[0] == kc:
                continue
            moves[key] = min(moves.get(key, math.inf), float(table.cost[p]))
    items = sorted(moves.items())
    k2 = np.array([m[0][0] for m in items], dtype=np.int64)
    arr = np.asarray(runs, dtype=np.int64).reshape(-1, 3)

    def ro(x: np.ndarray) -> np.ndarray:
        x.setflags(write=False)
        return x

    return Relaxation(
        n_head=nh,
        n_comb=nab,
        shape_ptr=ro(np.asarray(shape_ptr, dtype=np.int64)),
        run_dj=ro(arr[:, 0].copy()),
        run_i0=ro(arr[:, 1].copy()),
        run_len=ro(arr[:, 2].copy()),
        combo_shape=ro(combo_shape),
        combo_off=ro(off),
        move_k=ro(np.array([m[0][1] for m in items], dtype=np.int64)),
        move_d=ro(np.array([[m[0][2], m[0][3]] for m in items], dtype=np.int64).reshape(-1, 2)),
        # A hair below the true costs, so that rounding cannot make the heuristic inconsistent.
        move_cost=ro(np.array([m[1] for m in items]) * (1.0 - 1e-9)),
        move_ptr=ro(np.searchsorted(k2, np.arange(nh + 1)).astype(np.int64)),
    )


@njit(cache=True)
def row_sparse_table(cost, levels):
    """``out[m, p]``: the largest of ``cost[p : p + 2**m]`` along the flat array (same dtype)."""
    n = cost.size
    out = np.empty((levels, n), dtype=cost.dtype)
    out[0, :] = cost
    for m in range(1, levels):
        h = 1 << (m - 1)
        for p in range(n):
            v = out[m - 1, p]
            if p + h < n:
                w = out[m - 1, p + h]
                if w > v:
                    v = w
            out[m, p] = v
    return out


@njit(cache=True)
def _shape_maps(cost, width, shape_ptr, run_dj, run_i0, run_len, table):
    """Largest cost under every part shape, at every flat index whose reads stay in the array.

    (Only the indices that robot 1's map cells use matter; their reads never wrap a row.)
    """
    n_shapes = shape_ptr.size - 1
    out = np.full((n_shapes, cost.size), np.inf)
    for s in range(n_shapes):
        r0, r1 = shape_ptr[s], shape_ptr[s + 1]
        offs = np.empty(2 * (r1 - r0), dtype=np.int64)
        levs = np.empty(2 * (r1 - r0), dtype=np.int64)
        for r in range(r0, r1):
            m = 0
            while (2 << m) <= run_len[r]:
                m += 1
            q = 2 * (r - r0)
            offs[q] = run_dj[r] * width + run_i0[r]
            offs[q + 1] = offs[q] + run_len[r] - (1 << m)
            levs[q] = m
            levs[q + 1] = m
        lo = 0
        hi = cost.size
        for q in range(offs.size):
            lo = max(lo, -offs[q])
            hi = min(hi, cost.size - offs[q])
        for p in range(lo, hi):
            v = 0.0
            for q in range(offs.size):
                x = table[levs[q], p + offs[q]]
                if x > v:
                    v = x
                    if v == np.inf:
                        break
            out[s, p] = v
    return out


@njit(cache=True)
def _combine(maps, inside, n_head, n_comb, combo_shape, combo_flat_off):
    """``F[cell * n_head + k]``: min over the pairs of the largest of the three part reads."""
    ncell = inside.size
    out = np.full(ncell * n_head, np.inf)
    for cell in range(ncell):
        if not inside[cell]:
            continue
        for k in range(n_head):
            best = np.inf
            for ab in range(n_comb):
                c = k * n_comb + ab
                v = 0.0
                for part in range(3):
                    x = maps[combo_shape[c, part], cell + combo_flat_off[c, part]]
                    if x > v:
                        v = x
                        if v >= best:
                            break
                if v < best:
                    best = v
            out[cell * n_head + k] = best
    return out


def footprint_bounds(relax: Relaxation, cost: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """``F`` of the module docstring on a padded cost grid.

    Args:
        relax: the lattice's relaxation.
        cost: ``(H, W)`` padded cell costs (``inf`` in the padding).
        inside: ``(H * W,)`` booleans, True on map cells (robot 1's cells that may be searched).

    Returns:
        ``(H * W * K,)`` lower bounds, index ``cell * K + k``; ``inf`` off the map.
    """
    width = cost.shape[1]
    flat = np.ascontiguousarray(cost).ravel()
    longest = int(relax.run_len.max(initial=1))
    levels = max(1, int(math.floor(math.log2(longest))) + 1)
    table = row_sparse_table(flat, levels)
    maps = _shape_maps(flat, width, relax.shape_ptr, relax.run_dj, relax.run_i0, relax.run_len, table)
    flat_off = relax.combo_off[:, :, 1] * width + relax.combo_off[:, :, 0]
    return _combine(maps, inside, relax.n_head, relax.n_comb, relax.combo_shape, flat_off)


def dijkstra_args(
    relax: Relaxation,
    f_bound: np.ndarray,
    n_head: int,
    sources: np.ndarray,
    width: int,
    stop_node: int = -1,
    stop_factor: float = np.inf,
) -> tuple:
    """The positional arguments of :func:`relaxed_dijkstra` (the first ones of :func:`bucket_dijkstra`).

    Args:
        relax: the lattice's relaxation.
        f_bound: ``(N * K,)`` footprint bounds (:func:`footprint_bounds`).
        n_head: number K of headings.
        sources: seed nodes (``cell * K + heading``).
        width: grid width [cells].
        stop_node: node whose distance ``d`` ends the search at ``stop_factor * d``, or -1.
        stop_factor: that horizon factor (ignored when not finite or without ``stop_node``).
    """
    return (
        f_bound,
        n_head,
        sources,
        width,
        relax.move_k,
        np.ascontiguousarray(relax.move_d[:, 0]),
        np.ascontiguousarray(relax.move_d[:, 1]),
        relax.move_cost,
        relax.move_ptr,
        stop_node,
        stop_factor if np.isfinite(stop_factor) else 1.0,
    )


@njit(cache=True)
def relaxed_dijkstra(
    f_bound, n_head, seeds, width, move_k, move_di, move_dj, move_cost, move_ptr, stop_node, stop_factor
):
    """Distances to the seeds over the relaxed (cell, heading) graph [s], possibly truncated.

    Without truncation (``stop_node < 0``) the distances are exact. Otherwise the search stops once
    ``stop_node`` is settled at ``d`` and every node closer than ``D = stop_factor * d`` too; every
    other unblocked node gets ``D``. That is still consistent: a node left at ``D`` has a
    successor-side neighbour ``n'`` only if its tentative ``d(n') + c`` was queued, so
    ``D <= c + d(n')``; and ``D <= c + D``. The 5-D search rarely needs values beyond a small
    multiple of the start's, so the truncation saves most of the work on large maps.

    Args:
        f_bound: ``(N * K,)`` footprint bounds (index ``cell * K + k``; ``inf`` = blocked).
        n_head: number of headings K.
        seeds: node indices ``cell * K + k`` at distance 0.
        width: padded grid width [cells].
        move_k: heading before each move (moves sorted by the heading after).
        move_di: robot 1's column offset of each move [cells].
        move_dj: robot 1's row offset of each move [cells].
        move_cost: cost factor of each move (times the larger footprint bound) [s].
        move_ptr: ``(K + 1,)`` start of the moves ending at each heading.
        stop_node: node whose settling starts the truncation (< 0: none).
        stop_factor: ``D / d(stop_node)`` (>= 1).

    Returns:
        ``(N * K,)`` distances (``inf`` where the goal cannot be reached) and ``D`` (``inf`` when
        not truncated).
    """
    dist = np.full(f_bound.size, np.inf)
    hk = np.empty(1 << 16)
    hv = np.empty(1 << 16, dtype=np.int64)
    size = 0
    for s in seeds:
        if f_bound[s] != np.inf and dist[s] > 0.0:
            dist[s] = 0.0
            hk, hv, size = _push(hk, hv, size, 0.0, s)
    limit = np.inf
    while size > 0:
        if hk[0] > limit:
            break
        d, u, size = _pop(hk, hv, size)
        if d > dist[u]:
            continue
        if u == stop_node:
            limit = stop_factor * d + 1e-9
        k2 = u % n_head
        cell2 = u // n_head
        f2 = f_bound[u]
        for m in range(move_ptr[k2], move_ptr[k2 + 1]):
            v = (cell2 - move_di[m] - move_dj[m] * width) * n_head + move_k[m]
            f = f_bound[v]
            if f == np.inf:
                continue
            nd = d + move_cost[m] * (f if f > f2 else f2)
            if nd < dist[v]:
                dist[v] = nd
                hk, hv, size = _push(hk, hv, size, nd, v)
    if size > 0:  # truncated
        for v in range(dist.size):
            if dist[v] > limit and f_bound[v] != np.inf:
                dist[v] = limit
        return dist, limit
    return dist, np.inf


@njit(cache=True)
def _bucket_of(d, inv_width):
    return np.int64(d * inv_width)


@njit(cache=True)
def bucket_dijkstra(  # long: one compiled (numba) loop
    f_bound,
    n_head,
    seeds,
    width,
    move_k,
    move_di,
    move_dj,
    move_cost,
    move_ptr,
    stop_node,
    stop_factor,
    bucket_width,
    n_buckets,
):
    """:func:`relaxed_dijkstra` with a circular bucket queue (Dial's algorithm): same output.

    Every edge costs at least ``bucket_width`` [s], so an edge out of a node whose distance lies in
    bucket ``b = floor(d / bucket_width)`` lands in bucket ``b + 1`` or later: the nodes of the
    lowest non-empty bucket are final, in any order, and each node's distance is the same minimum
    over the same settled neighbours as in the heap version (the same floating-point values). A
    bucket is a linked list of entries in a pool that reuses the slots of processed entries, and
    ``n_buckets`` (a power of two) must exceed the largest edge cost over ``bucket_width`` plus 1.
    No heap, so each node costs a few sequential reads instead of a sift through a large heap.

    Args:
        f_bound: ``(N * K,)`` footprint bounds (index ``cell * K + k``; ``inf`` = blocked).
        n_head: number of headings K.
        seeds: node indices ``cell * K + k`` at distance 0.
        width: padded grid width [cells].
        move_k: heading before each move (moves sorted by the heading after).
        move_di: robot 1's column offset of each move [cells].
        move_dj: robot 1's row offset of each move [cells].
        move_cost: cost factor of each move (times the larger footprint bound) [s].
        move_ptr: ``(K + 1,)`` start of the moves ending at each heading.
        stop_node: node whose settling starts the truncation (< 0: none).
        stop_factor: ``D / d(stop_node)`` (>= 1).
        bucket_width: at most the smallest edge cost [s] (> 0).
        n_buckets: number of circular buckets (a power of two).

    Returns:
        ``(N * K,)`` distances and ``D`` (``inf`` when not truncated), as :func:`relaxed_dijkstra`.
    """
    dist = np.full(f_bound.size, np.inf)
    done = np.zeros(f_bound.size, dtype=np.bool_)
    head = np.full(n_buckets, -1, dtype=np.int64)
    mask = n_buckets - 1
    cap = 1 << 16
    e_node = np.empty(cap, dtype=np.int64)
    e_next = np.empty(cap, dtype=np.int64)
    free = -1
    fresh = 0
    live = 0
    inv = 1.0 / bucket_width
    for s in seeds:
        if f_bound[s] != np.inf and dist[s] > 0.0:
            dist[s] = 0.0
            e_node[fresh] = s
            e_next[fresh] = head[0]
            head[0] = fresh
            fresh += 1
            live += 1
    limit = np.inf
    b = 0
    while live > 0:
        if b * bucket_width > limit:
            break
        slot = b & mask
        while head[slot] >= 0:
            e = head[slot]
            head[slot] = e_next[e]
            u = e_node[e]
            e_next[e] = free
            free = e
            live -= 1
            if done[u] or _bucket_of(dist[u], inv) != b:
                continue
            done[u] = True
            d = dist[u]
            if u == stop_node:
                limit = stop_factor * d + 1e-9
            k2 = u % n_head
            cell2 = u // n_head
            f2 = f_bound[u]
            for m in range(move_ptr[k2], move_ptr[k2 + 1]):
                v = (cell2 - move_di[m] - move_dj[m] * width) * n_head + move_k[m]
                f = f_bound[v]
                if f == np.inf:
                    continue
                nd = d + move_cost[m] * (f if f > f2 else f2)
                if nd < dist[v]:
                    dist[v] = nd
                    if free >= 0:
                        e = free
                        free = e_next[e]
                    else:
                        if fresh == cap:
                            cap *= 2
                            grown = np.empty(cap, dtype=np.int64)
                            grown[:fresh] = e_node[:fresh]
                            e_node = grown
                            grown = np.empty(cap, dtype=np.int64)
                            grown[:fresh] = e_next[:fresh]
                            e_next = grown
                        e = fresh
                        fresh += 1
                    nb = _bucket_of(nd, inv) & mask
                    e_node[e] = v
                    e_next[e] = head[nb]
                    head[nb] = e
                    live += 1
        b += 1
    if live > 0:  # truncated
        for v in range(dist.size):
            if dist[v] > limit and f_bound[v] != np.inf:
                dist[v] = limit
        return dist, limit
    return dist, np.inf
