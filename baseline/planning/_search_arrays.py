"""The growable arrays of one ARA* search, as the compiled kernel (:mod:`._kernel`) takes them."""

from __future__ import annotations

import numpy as np

from baseline.planning import _kernel as kern

INITIAL_CAPACITY = 1 << 13
"""States a search allocates room for before its arrays first grow."""


class SearchArrays:
    """Growable arrays of one search (ids are dense, ``0 .. n - 1``; see :mod:`._kernel`)."""

    def __init__(self, max_slots: int, capacity: int | None = None) -> None:
        capacity = INITIAL_CAPACITY if capacity is None else capacity
        self.max_slots = max_slots
        self.states = np.empty(capacity, dtype=kern.STATE_DTYPE)
        self.s_fp = np.empty(capacity, dtype=np.int32)
        self.s_base = np.empty(capacity, dtype=np.int64)
        # Successor blocks are only allocated for expanded states (about half of the created).
        self.sc_id = np.empty(capacity * max_slots // 2, dtype=np.int32)
        self.sc_cost = np.empty(capacity * max_slots // 2)
        self._alloc_hash(4 * capacity)
        self.heap = np.empty(2 * capacity, dtype=kern.HEAP_DTYPE)
        self.counters = np.zeros(5, dtype=np.int64)
        self.counters[kern.GOAL_ID] = -1
        self.best_g = np.array([np.inf])

    def _alloc_hash(self, size: int) -> None:
        self.ht = np.full(size, -1, dtype=np.int32)

    @staticmethod
    def _grown(a: np.ndarray, size: int, keep: int) -> np.ndarray:
        out = np.empty(size, dtype=a.dtype)
        out[:keep] = a[:keep]
        return out

    def add_state(self, key: int, h: float, flags: int) -> int:
        """Create a state (see :func:`._kernel.new_state`) with its per-state fields unset."""
        hslot = kern._hash_slot(self.ht, self.states, key)
        sid = kern.new_state(key, h, flags, self.states, self.ht, hslot, self.counters)
        self.s_fp[sid] = -1
        self.s_base[sid] = -1
        return sid

    def search_state(self) -> kern.SearchState:
        """The arrays as the kernel takes them (rebuilt after each :meth:`grow`)."""
        return kern.SearchState(
            self.states, self.s_fp, self.s_base, self.sc_id, self.sc_cost, self.ht, self.heap,
            self.counters, self.best_g,
        )  # fmt: skip

    def grow(self) -> None:
        """Enlarge whatever :func:`._kernel.improve_path` could overflow on its next expansion."""
        n = int(self.counters[kern.N_STATES])
        slots = self.max_slots
        cap = self.states.size
        if n + slots > cap:
            self.states = self._grown(self.states, 2 * cap, n)
            self.s_fp = self._grown(self.s_fp, 2 * cap, n)
            self.s_base = self._grown(self.s_base, 2 * cap, n)
        used = int(self.counters[kern.N_CACHE])
        if used + slots > self.sc_id.size:
            self.sc_id = self._grown(self.sc_id, 2 * self.sc_id.size, used)
            self.sc_cost = self._grown(self.sc_cost, 2 * self.sc_cost.size, used)
        if 4 * (n + slots) > self.ht.size:
            self._alloc_hash(2 * self.ht.size)
            kern.rehash(self.ht, self.states, n)
        self.ensure_heap(int(self.counters[kern.HEAP_SIZE]) + slots)

    def ensure_heap(self, size: int) -> None:
        """Make room for ``size`` open-list entries."""
        if size > self.heap.size:
            keep = int(self.counters[kern.HEAP_SIZE])
            self.heap = self._grown(self.heap, max(size, 2 * self.heap.size), keep)
