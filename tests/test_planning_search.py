"""Generic ARA* and Dijkstra on small graphs with known optima."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as sp_dijkstra

from baseline.planning.errors import InvalidOptions, PlanningError
from baseline.planning.search import AraOptions, SearchStatus, ara_star, dijkstra


class DictGraph:
    def __init__(self, edges, goal, h=None):
        self.edges = edges
        self.goal = goal
        self.h = h or {}

    def successors(self, node):
        return self.edges.get(node, [])

    def heuristic(self, node):
        return self.h.get(node, 0.0)

    def is_goal(self, node):
        return node == self.goal


def test_diamond_known_optimum():
    edges = {"s": [("a", 1.0), ("b", 4.0)], "a": [("g", 5.0), ("b", 1.0)], "b": [("g", 1.0)]}
    graph = DictGraph(edges, "g", {"s": 3.0, "a": 2.0, "b": 1.0})
    res = ara_star(graph, "s")
    assert res.status is SearchStatus.FOUND
    assert res.path == ("s", "a", "b", "g")
    assert res.cost == pytest.approx(3.0)
    assert res.epsilon == 1.0
    ref = dijkstra(graph, "s")
    assert ref.cost == pytest.approx(3.0) and ref.path == res.path


class GridGraph:
    """4/8-connected random grid with Euclidean heuristic (consistent)."""

    def __init__(self, free, goal, diag=True):
        self.free = free
        self.goal = goal
        self.moves = [(1, 0), (-1, 0), (0, 1), (0, -1)]
        if diag:
            self.moves += [(1, 1), (1, -1), (-1, 1), (-1, -1)]

    def successors(self, node):
        i, j = node
        for di, dj in self.moves:
            a, b = i + di, j + dj
            if 0 <= a < self.free.shape[0] and 0 <= b < self.free.shape[1] and self.free[a, b]:
                yield (a, b), math.hypot(di, dj) * (1.0 + 0.1 * ((a * 7 + b * 3) % 5))

    def heuristic(self, node):
        return math.hypot(node[0] - self.goal[0], node[1] - self.goal[1])

    def is_goal(self, node):
        return node == self.goal


def scipy_optimum(graph, start):
    n0, n1 = graph.free.shape
    rows, cols, vals = [], [], []
    for i in range(n0):
        for j in range(n1):
            if not graph.free[i, j]:
                continue
            for (a, b), c in graph.successors((i, j)):
                rows.append(i * n1 + j)
                cols.append(a * n1 + b)
                vals.append(c)
    mat = csr_matrix((vals, (rows, cols)), shape=(n0 * n1, n0 * n1))
    dist = sp_dijkstra(mat, indices=start[0] * n1 + start[1])
    return dist[graph.goal[0] * n1 + graph.goal[1]]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_grids_match_scipy_and_respect_bounds(seed):
    rng = np.random.default_rng(seed)
    free = rng.random((18, 22)) > 0.3
    free[0, 0] = free[-1, -1] = True
    graph = GridGraph(free, (17, 21))
    opt = scipy_optimum(graph, (0, 0))
    res = ara_star(graph, (0, 0), AraOptions(initial_epsilon=3.0, epsilon_step=0.5))
    ref = dijkstra(graph, (0, 0))
    if not np.isfinite(opt):
        assert res.status is SearchStatus.NO_PATH and ref.status is SearchStatus.NO_PATH
        assert res.path == ()
        return
    assert ref.cost == pytest.approx(opt)
    assert res.cost == pytest.approx(opt)
    for it in res.iterations:
        assert it.cost <= it.epsilon * opt + 1e-9
        assert it.cost <= it.bound * opt + 1e-9
    costs = [it.cost for it in res.iterations]
    assert costs == sorted(costs, reverse=True)


def test_no_path_and_trivial_start():
    graph = DictGraph({"s": [("a", 1.0)]}, "g")
    assert ara_star(graph, "s").status is SearchStatus.NO_PATH
    assert dijkstra(graph, "s").status is SearchStatus.NO_PATH
    res = ara_star(DictGraph({}, "s"), "s")
    assert res.status is SearchStatus.FOUND and res.path == ("s",) and res.cost == 0.0


def test_timeout_before_first_solution():
    ticks = iter(range(1000))
    graph = GridGraph(np.ones((30, 30), bool), (29, 29))
    res = ara_star(graph, (0, 0), AraOptions(time_limit=3.0), clock=lambda: float(next(ticks)))
    assert res.status is SearchStatus.TIMEOUT and res.path == ()


def test_options_are_validated():
    with pytest.raises(InvalidOptions, match="initial_epsilon"):
        AraOptions(initial_epsilon=0.5)
    with pytest.raises(PlanningError, match="epsilon_step"):
        AraOptions(epsilon_step=0.0)
    assert AraOptions(initial_epsilon=3.0, epsilon_step=1.0).schedule() == [3.0, 2.0, 1.0]
