"""Numba kernel of ARA* on the state lattice (the hot loop of :class:`LatticePlanner`).

The algorithm is the one of :func:`baseline.planning.search.ara_star` (Likhachev et al., 2003),
specialised to the lattice so that successor generation, the swept-cell cost reads and the open
list run compiled. The expansion order, the states created and the results are those of the
reference; what the kernel adds is bookkeeping that saves memory traffic:

* States get integer ids lazily, through an open-addressing hash table on the packed key
  ``((cell * K + k) * J2 + ab)``, and live in one 32-byte record each (:data:`STATE_DTYPE`: g, h,
  key, parent, flags and slot), so that relaxing an edge touches one cache line of the successor.
* Cell costs are read as small integer *codes* (the rank of the cost among the map's distinct
  values, so that the largest code is the largest cost), in a row-wise sparse table of window
  maxima: the largest cost under a set of cells is the largest of two reads per horizontal run.
  The reads of a primitive are a branch-free max-reduction that the compiler vectorises.
* Each expanded state owns a block of its successors' ids and edge costs, so the re-expansions of
  later ARA* iterations cost no cost reads. An edge's cost is only read when it could improve its
  successor: every edge costs at least ``g(p) * F`` (``F`` the start footprint's cost, part of
  every sweep), so an edge into a known state whose g is already at most ``g(s) + g(p) * F`` is
  left unread (it cannot lower that g now, and is looked at again if ``s`` is re-expanded with a
  smaller g). Skipping it changes nothing in the search.

Arrays are allocated by the caller; when they are about to overflow, :func:`improve_path` returns
``GROW`` before touching anything and the caller enlarges them and calls again.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

SIZE_EXEMPT = "numba kernels"


class CellCosts(NamedTuple):
    """The costmap as the kernel reads it.

    Attributes:
        table: flat row-wise sparse table of cell-cost codes (level ``m`` from ``m * cells``).
        values: cost [dimensionless] of each code.
        lethal: code of a lethal cell (the largest code).
        width: padded grid width [cells].
    """

    table: np.ndarray
    values: np.ndarray
    lethal: int
    width: int


class GoalTest(NamedTuple):
    """What satisfies the goal.

    Attributes:
        mask: per cell, whether robot 1's cell satisfies the goal.
        heading: goal heading index.
        combo: goal relative-angle combo.
    """

    mask: np.ndarray
    heading: int
    combo: int


class HeuristicTerms(NamedTuple):
    """The terms of a state's heuristic (:func:`state_heuristic`) [s].

    Attributes:
        robot1: robot 1's 2-D grid term, per cell.
        robot2: robot 2's grid term (read if ``parts``).
        table: the table centre's grid term (read if ``parts``).
        robot2_offsets: flat offset of robot 2's cell from robot 1's, per combo.
        table_offsets: flat offset of the table centre's cell, per combo.
        parts: whether to read ``robot2`` and ``table``.
        heading_cost: (x, y, heading) term, index ``cell * heading_stride + k``.
        heading_stride: the number of headings, or 0 to turn ``heading_cost`` off.
        turn_add: per heading step, added to the grid term.
        turn_min: per heading step, lower bound of the turning cost.
        n_head: number of headings.
    """

    robot1: np.ndarray
    robot2: np.ndarray
    table: np.ndarray
    robot2_offsets: np.ndarray
    table_offsets: np.ndarray
    parts: bool
    heading_cost: np.ndarray
    heading_stride: int
    turn_add: float
    turn_min: float
    n_head: int


class Primitives(NamedTuple):
    """The motion primitives and the cells they read.

    Attributes:
        n_comb: number of relative-angle combos.
        comb_ptr: first primitive of each combo (heading-major).
        di: end column offset of each primitive [cells].
        dj: end row offset [cells].
        nk: end heading.
        nab: end relative-angle combo.
        cost: Eq. 3 cost [s].
        sweep_ptr: first read of each primitive's swept cells (start footprint included).
        sweep_off: flat table offsets of those reads.
        footprint_ptr: first read of each combo's footprint.
        footprint_off: flat table offsets of those reads.
        max_slots: largest number of primitives of a combo.
    """

    n_comb: int
    comb_ptr: np.ndarray
    di: np.ndarray
    dj: np.ndarray
    nk: np.ndarray
    nab: np.ndarray
    cost: np.ndarray
    sweep_ptr: np.ndarray
    sweep_off: np.ndarray
    footprint_ptr: np.ndarray
    footprint_off: np.ndarray
    max_slots: int


class SearchState(NamedTuple):
    """The search's arrays, updated in place (the caller enlarges them on ``GROW``).

    Attributes:
        states: state records (:data:`STATE_DTYPE`).
        s_fp: per state, its footprint's code (-1: not read yet).
        s_base: per state, the start of its block in ``sc_id``/``sc_cost`` (-1: none yet).
        sc_id: successor id of each (state, slot) (``UNKNOWN``, ``DEAD`` or an id).
        sc_cost: edge cost of each (state, slot) [s] (< 0: not read yet).
        ht: hash table of state ids (-1: empty), a power of two in size.
        heap: open list (:data:`HEAP_DTYPE`).
        counters: ``N_STATES``, ``HEAP_SIZE``, ``EXPANSIONS``, ``GOAL_ID``, ``N_CACHE``.
        best_g: one-element array, the best goal's g [s].
    """

    states: np.ndarray
    s_fp: np.ndarray
    s_base: np.ndarray
    sc_id: np.ndarray
    sc_cost: np.ndarray
    ht: np.ndarray
    heap: np.ndarray
    counters: np.ndarray
    best_g: np.ndarray


OPEN = 1
CLOSED = 2
INCONS = 4
GOAL = 8
"""State flags; GOAL marks a state that satisfies the goal (set when the state is created)."""

DONE, BUDGET, GROW = 0, 1, 2
"""Return codes of :func:`improve_path`."""

N_STATES, HEAP_SIZE, EXPANSIONS, GOAL_ID, N_CACHE = 0, 1, 2, 3, 4
"""Indices into the ``counters`` array (``N_CACHE``: successor-cache entries in use)."""

DEAD = -1
"""Successor-cache id of an edge that does not exist (lethal sweep or hopeless successor)."""

UNKNOWN = -2
"""Successor-cache id of an edge not looked at yet."""

STATE_DTYPE = np.dtype(
    [("g", np.float64), ("h", np.float64), ("key", np.int64), ("parent", np.int32), ("info", np.int32)],
    align=True,
)
"""One search state (32 bytes): cost-to-come g [s], heuristic h [s], packed lattice key, parent id
(-1: none) and ``info = slot << 8 | flags`` (slot: the parent's primitive slot that reached it)."""

HEAP_DTYPE = np.dtype([("f", np.float64), ("h", np.float64), ("id", np.int64)], align=True)
"""One open-list entry: key ``f = g + eps h`` [s], tie-break h [s] (smaller first), then state id."""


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
def _hash_slot(table, states, key):
    """Slot of ``key`` in the open-addressing ``table`` of state ids: its id, or an empty (-1) slot.

    The table stores ids only (4 bytes a slot); a probe compares the key of the state it holds,
    a record the caller reads next anyway.
    """
    m = table.size - 1
    i = np.int64(_mix(key) & np.uint64(m))
    while True:
        sid = table[i]
        if sid < 0 or states[sid].key == key:
            return i
        i = (i + 1) & m


@njit(cache=True)
def rehash(table, states, n):
    """Insert states ``0 .. n-1`` into an empty table of ids."""
    for s in range(n):
        table[_hash_slot(table, states, states[s].key)] = s


@njit(cache=True)
def _less(heap, a, b):
    if heap[a].f != heap[b].f:
        return heap[a].f < heap[b].f
    if heap[a].h != heap[b].h:
        return heap[a].h < heap[b].h
    return heap[a].id < heap[b].id


@njit(cache=True)
def heap_push(heap, counters, f, h, sid):
    """Push ``(f, h, sid)`` on the 4-ary min-heap (capacity is checked by the caller)."""
    i = counters[HEAP_SIZE]
    counters[HEAP_SIZE] = i + 1
    while i > 0:
        parent = (i - 1) >> 2
        e = heap[parent]
        if f < e.f or (f == e.f and (h < e.h or (h == e.h and sid < e.id))):
            heap[i].f, heap[i].h, heap[i].id = e.f, e.h, e.id
            i = parent
        else:
            break
    heap[i].f = f
    heap[i].h = h
    heap[i].id = sid


@njit(cache=True)
def _heap_pop(heap, counters):
    size = counters[HEAP_SIZE] - 1
    counters[HEAP_SIZE] = size
    last = heap[size]
    f, h, sid = last.f, last.h, last.id
    i = 0
    while True:
        first = 4 * i + 1
        if first >= size:
            break
        child = first
        end = min(first + 4, size)
        for q in range(first + 1, end):
            if _less(heap, q, child):
                child = q
        e = heap[child]
        if e.f < f or (e.f == f and (e.h < h or (e.h == h and e.id < sid))):
            heap[i].f, heap[i].h, heap[i].id = e.f, e.h, e.id
            i = child
        else:
            break
    heap[i].f = f
    heap[i].h = h
    heap[i].id = sid


@njit(cache=True)
def new_state(key, h, flags, states, table, hslot, counters):
    """Create the state with ``key`` in the empty hash slot ``hslot`` (g = inf, no parent).

    Returns:
        Its id.
    """
    sid = counters[N_STATES]
    counters[N_STATES] = sid + 1
    table[hslot] = sid
    st = states[sid]
    st.key = key
    st.g = np.inf
    st.h = h
    st.parent = -1
    st.info = flags
    return sid


@njit(cache=True)
def max_code(cell, lo, hi, offsets, table):
    """Largest code of the sparse ``table`` read at ``cell + offsets[lo:hi]`` (0 if none)."""
    m = table[0] * 0
    for q in range(lo, hi):
        v = table[cell + offsets[q]]
        m = v if v > m else m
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
def state_heuristic(cell, k, c, goal_k, terms):
    """Heuristic of the state (robot 1's cell, heading ``k``, combo ``c``) [s]; ``inf`` if hopeless.

    The largest of the (x, y, heading) term ``heading_cost[cell * heading_stride + k]`` (a stride
    of 0 with a zero array turns it off), robot 1's grid term with the heading term and, if
    ``parts``, robot 2's grid term and the table centre's grid term, each read at that part's
    (rounded) cell (:class:`HeuristicTerms`).
    """
    (hgrid, hgrid2, hgridc, o2_off, oc_off, parts, h3, h3_stride, c_add, c_max, n_head) = terms
    h = h3[cell * h3_stride + k]
    if h == np.inf:
        return h
    h1 = heuristic_value(hgrid[cell], k, goal_k, n_head, c_add, c_max)
    if h1 > h:
        h = h1
    if parts:
        h2 = hgrid2[cell + o2_off[c]]
        if h2 > h:
            h = h2
        hc = hgridc[cell + oc_off[c]]
        if hc > h:
            h = hc
    return h


@njit(cache=True)
def improve_path(eps, max_expansions, costs, goal, terms, prims, search):  # long: one compiled (numba) loop
    """One ImprovePath of ARA*, for at most ``max_expansions`` expansions.

    Args:
        eps: heuristic inflation.
        max_expansions: expansion budget of this call.
        costs: the cell costs (:class:`CellCosts`).
        goal: what satisfies the goal (:class:`GoalTest`).
        terms: the heuristic's terms (:class:`HeuristicTerms`).
        prims: the motion primitives (:class:`Primitives`).
        search: the search's arrays, updated in place (:class:`SearchState`).

    Returns:
        ``DONE`` when the best goal's g is at most the smallest key in OPEN (or OPEN is empty),
        ``BUDGET`` when the expansion budget ran out, ``GROW`` when an array must be enlarged.
    """
    table, values, lethal, width = costs
    goal_mask, goal_k, goal_ab = goal
    n_head = terms.n_head
    (n_comb, comb_ptr, p_di, p_dj, p_nk, p_nab, p_cost, sw_ptr, sw_off, fp_ptr, fp_off, max_slots) = prims
    states, s_fp, s_base, sc_id, sc_cost, ht, heap, counters, best_g = search
    done = 0
    while True:
        if counters[HEAP_SIZE] == 0:
            return DONE
        top = heap[0].id
        topf = heap[0].f
        st = states[top]
        if (st.info & OPEN) == 0 or topf != st.g + eps * st.h:
            _heap_pop(heap, counters)
            continue
        if counters[GOAL_ID] >= 0 and best_g[0] <= topf:
            return DONE
        if done >= max_expansions:
            return BUDGET
        n = counters[N_STATES]
        if (
            n + max_slots > states.size
            or counters[HEAP_SIZE] + max_slots > heap.size
            or 4 * (n + max_slots) > ht.size
            or counters[N_CACHE] + max_slots > sc_id.size
        ):
            return GROW
        _heap_pop(heap, counters)
        st.info = (st.info & ~OPEN) | CLOSED
        done += 1
        counters[EXPANSIONS] += 1

        key = st.key
        ab = key % n_comb
        rest = key // n_comb
        k = rest % n_head
        cell = rest // n_head
        c = k * n_comb + ab
        fpc = s_fp[top]
        if fpc < 0:
            fpc = max_code(cell, fp_ptr[c], fp_ptr[c + 1], fp_off, table)
            s_fp[top] = fpc
        if fpc == lethal:
            continue
        fpv = values[fpc]
        gs = st.g
        base = comb_ptr[c]
        n_here = comb_ptr[c + 1] - base
        blk = s_base[top]
        if blk < 0:
            blk = counters[N_CACHE]
            counters[N_CACHE] = blk + n_here
            s_base[top] = blk
            for q in range(n_here):
                sc_id[blk + q] = UNKNOWN
                sc_cost[blk + q] = -1.0
        for slot in range(n_here):
            idx = blk + slot
            sid = sc_id[idx]
            if sid == DEAD:
                continue
            p = base + slot
            if sid == UNKNOWN:
                ncell = cell + p_di[p] + p_dj[p] * width
                nkey = (ncell * n_head + p_nk[p]) * n_comb + p_nab[p]
                hslot = _hash_slot(ht, states, nkey)
                if ht[hslot] >= 0:
                    sid = ht[hslot]
                    sc_id[idx] = sid
                else:
                    hs = state_heuristic(ncell, p_nk[p], p_nk[p] * n_comb + p_nab[p], goal_k, terms)
                    if hs == np.inf:
                        sc_id[idx] = DEAD
                        continue
                    m = max_code(cell, sw_ptr[p], sw_ptr[p + 1], sw_off, table)
                    if m < fpc:
                        m = fpc
                    if m == lethal:
                        sc_id[idx] = DEAD
                        continue
                    flags = 0
                    if goal_mask[ncell] and p_nk[p] == goal_k and p_nab[p] == goal_ab:
                        flags = GOAL
                    sid = new_state(nkey, hs, flags, states, ht, hslot, counters)
                    s_fp[sid] = -1
                    s_base[sid] = -1
                    sc_id[idx] = sid
                    sc_cost[idx] = p_cost[p] * values[m]
            succ = states[sid]
            cost = sc_cost[idx]
            if cost < 0.0:
                # Every edge costs at least g(p) * F: one that cannot improve its successor now
                # is not read (it is looked at again if this state is re-expanded).
                if succ.g <= gs + p_cost[p] * fpv:
                    continue
                m = max_code(cell, sw_ptr[p], sw_ptr[p + 1], sw_off, table)
                if m < fpc:
                    m = fpc
                if m == lethal:
                    sc_id[idx] = DEAD
                    continue
                cost = p_cost[p] * values[m]
                sc_cost[idx] = cost
            ng = gs + cost
            if ng < succ.g:
                succ.g = ng
                succ.parent = top
                info = succ.info
                if (info & GOAL) != 0 and ng < best_g[0]:
                    best_g[0] = ng
                    counters[GOAL_ID] = sid
                if (info & CLOSED) == 0:
                    succ.info = (slot << 8) | (info & 0xFF) | OPEN
                    heap_push(heap, counters, ng + eps * succ.h, succ.h, sid)
                else:
                    succ.info = (slot << 8) | (info & 0xFF) | INCONS


@njit(cache=True)
def reopen(eps, states, heap, counters):
    """Start a new ARA* iteration: OPEN <- OPEN u INCONS with keys for ``eps``, CLOSED <- {}.

    Returns:
        The smallest ``g + h`` over the new OPEN (``inf`` if empty), for the suboptimality bound.
    """
    counters[HEAP_SIZE] = 0
    lower = np.inf
    for s in range(counters[N_STATES]):
        st = states[s]
        info = st.info
        if info & (OPEN | INCONS):
            st.info = (info & ~(CLOSED | INCONS)) | OPEN
            heap_push(heap, counters, st.g + eps * st.h, st.h, s)
            if st.g + st.h < lower:
                lower = st.g + st.h
        else:
            st.info = info & ~(OPEN | CLOSED | INCONS)
    return lower


@njit(cache=True)
def open_lower_bound(states, counters):
    """Smallest ``g + h`` over OPEN u INCONS (``inf`` if empty)."""
    lower = np.inf
    for s in range(counters[N_STATES]):
        st = states[s]
        if st.info & (OPEN | INCONS):
            v = st.g + st.h
            if v < lower:
                lower = v
    return lower
