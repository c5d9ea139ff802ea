"""The 2-D Dijkstra heuristic of Eq. 4, seeded at the goal (Sec. 2.4, 5.2).

The search runs forward, from the start towards the goal, so a grid of distances *to the goal* is the
consistent heuristic, and it stays valid for any new start state: replanning from a state ahead on
the trajectory reuses it as long as the map and the goal are unchanged (the benefit the paper claims
in Sec. 5.2). The paper's "expanded from goal to start" would need the grid seeded at the start.

The grid is weighted by the cell costs of Eq. 5, as seen by robot 1's footprint: the weight of a
cell is the largest cell cost within ``r`` of it (``r`` a little less than ``pelvis_clearance``).
Admissibility: robot 1's pelvis moves along straight segments (or short arcs) between lattice
points, and its rectangle covers the disc of radius ``pelvis_clearance`` around it, so every cell
within a cell of the pelvis path has a weight at most the Eq. 4 factor of the primitive (the largest
cost over its swept cells). An 8-connected grid path that stays within a cell of the segment is
at most ``sqrt(4 - 2 sqrt 2)`` (about 1.082) times longer. Dividing the weighted grid distance by
that factor and by ``v1_max`` (times the smallest difficulty factor) gives a consistent lower bound
of the Eq. 4 cost to the goal.

The planner also runs the same weighted Dijkstra for robot 2's pelvis and for the table centre
(seeded at their goal positions), read at each part's rounded cell, and takes the largest of the
terms; their scales come from the primitive table so that rounding cannot break consistency
(``planner._part_offsets``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

OCTILE_OVER_EUCLID = math.sqrt(4.0 - 2.0 * math.sqrt(2.0))
"""Largest ratio of the 8-connected grid distance to the Euclidean distance."""


@njit(cache=True)
def _push(hk, hv, size, key, val):
    if size >= hk.size:
        nk = np.empty(hk.size * 2, dtype=hk.dtype)
        nv = np.empty(hv.size * 2, dtype=hv.dtype)
        nk[:size] = hk[:size]
        nv[:size] = hv[:size]
        hk, hv = nk, nv
    i = size
    hk[i] = key
    hv[i] = val
    while i > 0:
        parent = (i - 1) >> 1
        if hk[parent] > hk[i] or (hk[parent] == hk[i] and hv[parent] > hv[i]):
            hk[parent], hk[i] = hk[i], hk[parent]
            hv[parent], hv[i] = hv[i], hv[parent]
            i = parent
        else:
            break
    return hk, hv, size + 1


@njit(cache=True)
def _pop(hk, hv, size):
    key = hk[0]
    val = hv[0]
    size -= 1
    hk[0] = hk[size]
    hv[0] = hv[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        right = left + 1
        if right < size and (hk[right] < hk[left] or (hk[right] == hk[left] and hv[right] < hv[left])):
            child = right
        if hk[child] < hk[i] or (hk[child] == hk[i] and hv[child] < hv[i]):
            hk[child], hk[i] = hk[i], hk[child]
            hv[child], hv[i] = hv[i], hv[child]
            i = child
        else:
            break
    return key, val, size


@njit(cache=True)
def grid_dijkstra(weights: np.ndarray, sources: np.ndarray, resolution: float) -> np.ndarray:
    """Weighted distances to the nearest source over an 8-connected grid.

    A step between neighbours costs its length times the larger of the two cells' weights.

    Args:
        weights: ``(ny, nx)`` cell weights (>= 0); ``inf`` cells are never entered.
        sources: ``(S,)`` flat (row-major) indices of the source cells (distance 0).
        resolution: cell size [m].

    Returns:
        ``(ny, nx)`` weighted distances [m]; ``inf`` where unreachable.
    """
    ny, nx = weights.shape
    flat = weights.ravel()
    dist = np.full(ny * nx, np.inf)
    hk = np.empty(max(16, 4 * sources.size), dtype=np.float64)
    hv = np.empty(hk.size, dtype=np.int64)
    size = 0
    for s in sources:
        if dist[s] > 0.0:
            dist[s] = 0.0
            hk, hv, size = _push(hk, hv, size, 0.0, s)
    diag = resolution * math.sqrt(2.0)
    di = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    dj = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    w = np.array([resolution, resolution, resolution, resolution, diag, diag, diag, diag])
    while size > 0:
        d, u, size = _pop(hk, hv, size)
        if d > dist[u]:
            continue
        uj = u // nx
        ui = u - uj * nx
        for n in range(8):
            vi = ui + di[n]
            vj = uj + dj[n]
            if vi < 0 or vi >= nx or vj < 0 or vj >= ny:
                continue
            v = vj * nx + vi
            wv = flat[v]
            if wv == np.inf:
                continue
            wu = flat[u]
            nd = d + w[n] * (wv if wv > wu else wu)
            if nd < dist[v]:
                dist[v] = nd
                hk, hv, size = _push(hk, hv, size, nd, v)
    return dist.reshape(ny, nx)
