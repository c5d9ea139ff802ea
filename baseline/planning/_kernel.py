"""Numba kernel of ARA* on the state lattice (the hot loop of :class:`LatticePlanner`).

The algorithm is the one of :func:`baseline.planning.search.ara_star` (Likhachev et al., 2003),
specialised to the lattice so that successor generation, the swept-cell collision check and the
open list run compiled. States get integer ids lazily, through an open-addressing hash table on
the packed key ``((cell * K + k) * J2 + ab)``. Successor ids and edge costs are cached per
(state, primitive slot), so the re-expansions of later ARA* iterations cost no collision checks.

Arrays are allocated by the caller; when they are about to overflow, :func:`improve_path` returns
``GROW`` before touching anything and the caller enlarges them and calls again.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OPEN = 1
CLOSED = 2
INCONS = 4
READY = 8
"""State flags; READY marks a state whose successor cache slots are initialised."""

DONE, BUDGET, GROW = 0, 1, 2
"""Return codes of :func:`improve_path`."""

N_STATES, HEAP_SIZE, EXPANSIONS, GOAL_ID = 0, 1, 2, 3
"""Indices into the ``counters`` array."""


@njit(cache=True)
def _mix(key):
    x = np.uint64(key)
    x ^= x >> np.uint64(33)
    x *= np.uint64(0xFF51AFD7ED558CCD)
    x ^= x >> np.uint64(33)
    x *= np.uint64(0xC4CEB9FE1A85EC53)
    x ^= x >> np.uint64(33)
    return x


@njit(cache=True)
def _hash_slot(ht_keys, key):
    mask = np.uint64(ht_keys.size - 1)
    i = np.int64(_mix(key) & mask)
    m = ht_keys.size - 1
    while True:
        k = ht_keys[i]
        if k == key or k == -1:
            return i
        i = (i + 1) & m


@njit(cache=True)
def rehash(ht_keys, ht_vals, skey, n):
    """Insert the keys of states ``0 .. n-1`` into an empty hash table."""
    for s in range(n):
        slot = _hash_slot(ht_keys, skey[s])
        ht_keys[slot] = skey[s]
        ht_vals[slot] = s


@njit(cache=True)
def _less(hf, hh, hid, a, b):
    if hf[a] != hf[b]:
        return hf[a] < hf[b]
    if hh[a] != hh[b]:
        return hh[a] < hh[b]
    return hid[a] < hid[b]


@njit(cache=True)
def _swap(hf, hh, hid, a, b):
    hf[a], hf[b] = hf[b], hf[a]
    hh[a], hh[b] = hh[b], hh[a]
    hid[a], hid[b] = hid[b], hid[a]


@njit(cache=True)
def _heap_push(hf, hh, hid, counters, f, h, sid):
    i = counters[HEAP_SIZE]
    counters[HEAP_SIZE] = i + 1
    hf[i] = f
    hh[i] = h
    hid[i] = sid
    while i > 0:
        parent = (i - 1) >> 1
        if _less(hf, hh, hid, i, parent):
            _swap(hf, hh, hid, i, parent)
            i = parent
        else:
            break


@njit(cache=True)
def _heap_pop(hf, hh, hid, counters):
    size = counters[HEAP_SIZE] - 1
    counters[HEAP_SIZE] = size
    _swap(hf, hh, hid, 0, size)
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and _less(hf, hh, hid, left + 1, left):
            child = left + 1
        if _less(hf, hh, hid, child, i):
            _swap(hf, hh, hid, child, i)
            i = child
        else:
            break


@njit(cache=True)
def get_state(key, h, skey, sg, sh, sparent, sslot, sflag, sfp, sc_id, n_slots, ht_keys, ht_vals, counters):
    """Id of the state with ``key``, created (g = inf) if new; capacity is checked by the caller."""
    slot = _hash_slot(ht_keys, key)
    if ht_keys[slot] == key:
        return ht_vals[slot]
    sid = counters[N_STATES]
    counters[N_STATES] = sid + 1
    ht_keys[slot] = key
    ht_vals[slot] = sid
    skey[sid] = key
    sg[sid] = np.inf
    sh[sid] = h
    sparent[sid] = -1
    sslot[sid] = -1
    sflag[sid] = 0
    sfp[sid] = -1.0
    return sid


@njit(cache=True)
def footprint_cost(cell, fp_lo, fp_hi, fp_off, cost):
    """Largest cell cost under a footprint (``inf`` if any cell is lethal)."""
    m = 0.0
    for q in range(fp_lo, fp_hi):
        v = cost[cell + fp_off[q]]
        if v > m:
            m = v
            if m == np.inf:
                break
    return m


@njit(cache=True)
def heuristic_value(hv, k, goal_k, n_head, c_add, c_max):
    """Heuristic of a state from its grid value ``hv`` [s] and heading index ``k``.

    ``max(hv + dk * c_add, dk * c_max)``, ``dk`` the number of heading steps left to turn.
    """
    dk = abs(k - goal_k)
    if n_head - dk < dk:
        dk = n_head - dk
    a = hv + dk * c_add
    b = dk * c_max
    return a if a > b else b


@njit(cache=True)
def state_heuristic(
    cell, k, c, goal_k, n_head, c_add, c_max, hgrid, hgrid2, hgridc, o2_off, oc_off, h3, h3_stride
):
    """Heuristic of the state (robot 1's cell, heading ``k``, combo ``c``) [s]; ``inf`` if hopeless.

    The largest of the (x, y, heading) term ``h3[cell * h3_stride + k]`` (``h3_stride = 0`` with a
    zero ``h3`` turns it off), robot 1's grid term with the heading term, robot 2's grid term and
    the table centre's grid term, each read at that part's (rounded) cell.
    """
    h = h3[cell * h3_stride + k]
    if h == np.inf:
        return h
    h1 = heuristic_value(hgrid[cell], k, goal_k, n_head, c_add, c_max)
    if h1 > h:
        h = h1
    h2 = hgrid2[cell + o2_off[c]]
    if h2 > h:
        h = h2
    hc = hgridc[cell + oc_off[c]]
    if hc > h:
        h = hc
    return h


@njit(cache=True)
def improve_path(
    eps,
    max_expansions,
    cost,
    width,
    goal_mask,
    goal_k,
    goal_ab,
    hgrid,
    hgrid2,
    hgridc,
    o2_off,
    oc_off,
    h3,
    h3_stride,
    c_add,
    c_max,
    n_head,
    n_comb,
    comb_ptr,
    p_di,
    p_dj,
    p_nk,
    p_nab,
    p_cost,
    sw_ptr,
    sw_off,
    fp_ptr,
    fp_off,
    n_slots,
    skey,
    sg,
    sh,
    sparent,
    sslot,
    sflag,
    sfp,
    sc_id,
    sc_cost,
    ht_keys,
    ht_vals,
    hf,
    hh,
    hid,
    counters,
    best_g,
):
    """One ImprovePath of ARA*, for at most ``max_expansions`` expansions.

    Returns:
        ``DONE`` when the best goal's g is at most the smallest key in OPEN (or OPEN is empty),
        ``BUDGET`` when the expansion budget ran out, ``GROW`` when an array must be enlarged.
    """
    done = 0
    while True:
        if counters[HEAP_SIZE] == 0:
            return DONE
        top = hid[0]
        topf = hf[0]
        if (sflag[top] & OPEN) == 0 or topf != sg[top] + eps * sh[top]:
            _heap_pop(hf, hh, hid, counters)
            continue
        if counters[GOAL_ID] >= 0 and best_g[0] <= topf:
            return DONE
        if done >= max_expansions:
            return BUDGET
        n = counters[N_STATES]
        if (
            n + n_slots > skey.size
            or counters[HEAP_SIZE] + n_slots > hf.size
            or 2 * (n + n_slots) > ht_keys.size
        ):
            return GROW
        _heap_pop(hf, hh, hid, counters)
        sflag[top] = (sflag[top] & ~OPEN) | CLOSED
        done += 1
        counters[EXPANSIONS] += 1

        key = skey[top]
        ab = key % n_comb
        rest = key // n_comb
        k = rest % n_head
        cell = rest // n_head
        c = k * n_comb + ab
        fpc = sfp[top]
        if fpc < 0.0:
            fpc = footprint_cost(cell, fp_ptr[c], fp_ptr[c + 1], fp_off, cost)
            sfp[top] = fpc
        if fpc == np.inf:
            continue
        gs = sg[top]
        base = comb_ptr[c]
        if (sflag[top] & READY) == 0:
            sflag[top] |= READY
            for q in range(n_slots):
                sc_id[top * n_slots + q] = -2
        for slot in range(comb_ptr[c + 1] - base):
            idx = top * n_slots + slot
            sid = sc_id[idx]
            if sid == -1:
                continue
            if sid == -2:
                p = base + slot
                m = fpc
                for q in range(sw_ptr[p], sw_ptr[p + 1]):
                    v = cost[cell + sw_off[q]]
                    if v > m:
                        m = v
                        if m == np.inf:
                            break
                if m == np.inf:
                    sc_id[idx] = -1
                    continue
                ncell = cell + p_di[p] + p_dj[p] * width
                hs = state_heuristic(
                    ncell,
                    p_nk[p],
                    p_nk[p] * n_comb + p_nab[p],
                    goal_k,
                    n_head,
                    c_add,
                    c_max,
                    hgrid,
                    hgrid2,
                    hgridc,
                    o2_off,
                    oc_off,
                    h3,
                    h3_stride,
                )
                if hs == np.inf:
                    sc_id[idx] = -1
                    continue
                nkey = (ncell * n_head + p_nk[p]) * n_comb + p_nab[p]
                sid = get_state(
                    nkey,
                    hs,
                    skey,
                    sg,
                    sh,
                    sparent,
                    sslot,
                    sflag,
                    sfp,
                    sc_id,
                    n_slots,
                    ht_keys,
                    ht_vals,
                    counters,
                )
                sc_id[idx] = sid
                sc_cost[idx] = p_cost[p] * m
            ng = gs + sc_cost[idx]
            if ng < sg[sid]:
                sg[sid] = ng
                sparent[sid] = top
                sslot[sid] = slot
                skk = skey[sid]
                sab = skk % n_comb
                srest = skk // n_comb
                if (
                    goal_mask[srest // n_head]
                    and srest % n_head == goal_k
                    and sab == goal_ab
                    and ng < best_g[0]
                ):
                    best_g[0] = ng
                    counters[GOAL_ID] = sid
                if (sflag[sid] & CLOSED) == 0:
                    sflag[sid] |= OPEN
                    _heap_push(hf, hh, hid, counters, ng + eps * sh[sid], sh[sid], sid)
                else:
                    sflag[sid] |= INCONS


@njit(cache=True)
def reopen(eps, sg, sh, sflag, hf, hh, hid, counters):
    """Start a new ARA* iteration: OPEN <- OPEN u INCONS with keys for ``eps``, CLOSED <- {}.

    Returns:
        The smallest ``g + h`` over the new OPEN (``inf`` if empty), for the suboptimality bound.
    """
    counters[HEAP_SIZE] = 0
    lower = np.inf
    for s in range(counters[N_STATES]):
        if sflag[s] & (OPEN | INCONS):
            sflag[s] = OPEN | (sflag[s] & READY)
            _heap_push(hf, hh, hid, counters, sg[s] + eps * sh[s], sh[s], s)
            if sg[s] + sh[s] < lower:
                lower = sg[s] + sh[s]
        else:
            sflag[s] = sflag[s] & READY
    return lower


@njit(cache=True)
def open_lower_bound(sg, sh, sflag, counters):
    """Smallest ``g + h`` over OPEN u INCONS (``inf`` if empty)."""
    lower = np.inf
    for s in range(counters[N_STATES]):
        if sflag[s] & (OPEN | INCONS):
            v = sg[s] + sh[s]
            if v < lower:
                lower = v
    return lower
