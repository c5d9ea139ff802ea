"""Generic best-first searches: ARA* (Likhachev, Gordon and Thrun, 2003) and Dijkstra.

These know nothing about robots: a graph is any object with ``successors``, ``heuristic`` and
``is_goal``. They are the reference implementations, tested on small graphs with known optima; the
lattice planner runs the same ARA* in a compiled kernel (:mod:`baseline.planning._kernel`), and the
tests check both against each other and against :func:`dijkstra` on the lattice.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass
from enum import Enum
from typing import Generic, Protocol, TypeVar

from baseline.planning.errors import InvalidOptions

N = TypeVar("N", bound=Hashable)


class Graph(Protocol[N]):
    """An implicit directed graph with non-negative edge costs."""

    def successors(self, node: N) -> Iterable[tuple[N, float]]:
        """Successors of ``node`` with the edge costs."""
        ...

    def heuristic(self, node: N) -> float:
        """A consistent lower bound of the cost from ``node`` to a goal."""
        ...

    def is_goal(self, node: N) -> bool:
        """Whether ``node`` is a goal."""
        ...


class SearchStatus(str, Enum):
    """Outcome of a search."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class AraOptions:
    """Options of ARA*.

    Attributes:
        initial_epsilon: heuristic inflation of the first search (>= 1).
        epsilon_step: decrease of epsilon between iterations (> 0).
        time_limit: wall-clock budget [s].
    """

    initial_epsilon: float = 3.0
    epsilon_step: float = 0.5
    time_limit: float = 5.0

    def __post_init__(self) -> None:
        if not self.initial_epsilon >= 1.0:
            raise InvalidOptions(f"initial_epsilon must be >= 1, got {self.initial_epsilon}")
        if not self.epsilon_step > 0.0:
            raise InvalidOptions(f"epsilon_step must be > 0, got {self.epsilon_step}")
        if not self.time_limit > 0.0:
            raise InvalidOptions(f"time_limit must be > 0, got {self.time_limit}")

    def schedule(self) -> list[float]:
        """The epsilons of the successive iterations, ending with 1."""
        eps, out = self.initial_epsilon, []
        while eps > 1.0 + 1e-12:
            out.append(eps)
            eps = eps - self.epsilon_step
        out.append(1.0)
        return out


@dataclass(frozen=True)
class SearchIteration:
    """Statistics of one ARA* iteration.

    Attributes:
        epsilon: heuristic inflation of the iteration.
        bound: proven suboptimality bound of its solution (<= epsilon).
        cost: cost of the best solution after the iteration (``inf`` if none).
        expansions: expansions during the iteration.
        time: time since the search started, at the end of the iteration [s].
    """

    epsilon: float
    bound: float
    cost: float
    expansions: int
    time: float


@dataclass(frozen=True)
class SearchResult(Generic[N]):
    """Result of a generic search.

    Attributes:
        status: FOUND, NO_PATH or TIMEOUT (no solution within the time limit).
        path: nodes from the start to the goal (empty if none).
        cost: path cost (``inf`` if none).
        epsilon: suboptimality bound of the path (``inf`` if none).
        iterations: per-iteration statistics.
    """

    status: SearchStatus
    path: tuple[N, ...]
    cost: float
    epsilon: float
    iterations: tuple[SearchIteration, ...]


def _trace(parent: dict, goal: N) -> tuple[N, ...]:
    path = [goal]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    return tuple(reversed(path))


def ara_star(
    graph: Graph[N],
    start: N,
    options: AraOptions | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> SearchResult[N]:  # long: the reference ARA* loop, whole as published
    """Anytime Repairing A*: a sequence of weighted A* searches that reuse earlier work.

    Args:
        graph: the graph; its heuristic must be consistent for the bounds to hold.
        start: start node.
        options: epsilon schedule and time limit.
        clock: time source [s].

    Returns:
        The best path found, with the bound of the last completed iteration.
    """
    options = options if options is not None else AraOptions()
    t0 = clock()
    tie = itertools.count()
    g: dict = {start: 0.0}
    parent: dict = {start: None}
    h: dict = {start: graph.heuristic(start)}
    best_goal, best_g = None, float("inf")
    if graph.is_goal(start):
        best_goal, best_g = start, 0.0
    open_set: set = {start}
    incons: set = set()
    iterations: list[SearchIteration] = []

    def key(n: N, eps: float) -> float:
        return g[n] + eps * h[n]

    for eps in options.schedule():
        closed: set = set()
        heap = [(key(n, eps), h[n], next(tie), n) for n in open_set | incons]
        open_set |= incons
        incons = set()
        heapq.heapify(heap)
        expansions = 0
        while heap:
            f, _, _, node = heap[0]
            if node not in open_set or f != key(node, eps):
                heapq.heappop(heap)
                continue
            if best_goal is not None and best_g <= f:
                break
            if clock() - t0 > options.time_limit:
                status = SearchStatus.FOUND if best_goal is not None else SearchStatus.TIMEOUT
                return _result(status, parent, best_goal, best_g, iterations)
            heapq.heappop(heap)
            open_set.discard(node)
            closed.add(node)
            expansions += 1
            for succ, cost in graph.successors(node):
                if cost < 0:
                    raise InvalidOptions(f"negative edge cost {cost}")
                new_g = g[node] + cost
                if new_g < g.get(succ, float("inf")):
                    if succ not in h:
                        h[succ] = graph.heuristic(succ)
                    g[succ] = new_g
                    parent[succ] = node
                    if new_g < best_g and graph.is_goal(succ):
                        best_goal, best_g = succ, new_g
                    if succ in closed:
                        incons.add(succ)
                    else:
                        open_set.add(succ)
                        heapq.heappush(heap, (key(succ, eps), h[succ], next(tie), succ))
        if best_goal is None:
            return _result(SearchStatus.NO_PATH, parent, None, best_g, iterations)
        lower = min((g[n] + h[n] for n in open_set | incons), default=float("inf"))
        bound = min(eps, best_g / lower) if lower > 0 else eps
        iterations.append(SearchIteration(eps, max(bound, 1.0), best_g, expansions, clock() - t0))
        if bound <= 1.0:
            break
    return _result(SearchStatus.FOUND, parent, best_goal, best_g, iterations)


def _result(
    status: SearchStatus, parent: dict, goal: N | None, cost: float, iterations: list[SearchIteration]
) -> SearchResult[N]:
    if goal is None:
        return SearchResult(status, (), float("inf"), float("inf"), tuple(iterations))
    eps = iterations[-1].bound if iterations else float("inf")
    return SearchResult(status, _trace(parent, goal), cost, eps, tuple(iterations))


def dijkstra(graph: Graph[N], start: N) -> SearchResult[N]:
    """Uniform-cost search that ignores the heuristic (the exhaustive reference).

    Args:
        graph: the graph (its heuristic is not used).
        start: start node.

    Returns:
        An optimal path to the nearest goal, or NO_PATH after exhausting the reachable graph.
    """
    tie = itertools.count()
    g: dict = {start: 0.0}
    parent: dict = {start: None}
    heap = [(0.0, next(tie), start)]
    done: set = set()
    expansions = 0
    while heap:
        d, _, node = heapq.heappop(heap)
        if node in done:
            continue
        done.add(node)
        expansions += 1
        if graph.is_goal(node):
            it = SearchIteration(1.0, 1.0, d, expansions, 0.0)
            return SearchResult(SearchStatus.FOUND, _trace(parent, node), d, 1.0, (it,))
        for succ, cost in graph.successors(node):
            nd = d + cost
            if nd < g.get(succ, float("inf")):
                g[succ] = nd
                parent[succ] = node
                heapq.heappush(heap, (nd, next(tie), succ))
    return SearchResult(SearchStatus.NO_PATH, (), float("inf"), float("inf"), ())
