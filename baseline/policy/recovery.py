"""Recovery moves of a pair that cannot follow a plan: straight sweeps out and to the goal.

Pure functions of the pair's estimated table pose and its costmap; the policy walks what they
return (``ScriptedPolicy._reposition``, ``_correct_arrival``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baseline.planning import first_collision
from baseline.planning.trajectory import direct_trajectory
from envs.se2 import compose


def arrival_error(table: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """How far the table's estimated pose lies from the goal: ``(distance [m], |yaw| [rad])``."""
    dist = float(np.hypot(*(table[:2] - goal[:2])))
    yaw = abs(math.remainder(float(table[2] - goal[2]), math.tau))
    return dist, yaw


def free_sweep_to(table: np.ndarray, goal: np.ndarray, costmap: Any, planner_options: Any) -> Any:
    """The table interpolated straight to ``goal``, or None where the sweep touches an obstacle.

    Args:
        table: the table's estimated pose (x, y, yaw) [m, m, rad].
        goal: where it should go [m, m, rad].
        costmap: the planner's costmap.
        planner_options: ``PlannerOptions`` (footprint and timing).

    Returns:
        A ``Trajectory`` (primitives ``("direct",)``) or None.
    """
    o = planner_options
    direct = direct_trajectory(tuple(table), tuple(goal), o.footprint, o.trajectory)
    return None if first_collision(direct, costmap, o.footprint, 0) is not None else direct


def clear_move(
    table: np.ndarray, moves: Sequence[Sequence[float]], costmap: Any, planner_options: Any
) -> tuple[tuple[float, ...], Any] | None:
    """The first table move whose straight sweep stays clear, but while it leaves an obstacle.

    Each move ``(dx, dy, dyaw)`` is in the table's own frame [m, m, rad]. A sweep may touch
    obstacles only on its first samples (the pair may stand against one).

    Args:
        table: the table's estimated pose (x, y, yaw) [m, m, rad].
        moves: the moves to try, in turn.
        costmap: the planner's costmap.
        planner_options: ``PlannerOptions`` (footprint and timing).

    Returns:
        ``(move, trajectory)`` or None when every sweep collides.
    """
    o = planner_options
    for move in moves:
        target = compose(table, np.asarray(move, dtype=float))
        direct = direct_trajectory(tuple(table), tuple(target), o.footprint, o.trajectory)
        j, hit = 0, first_collision(direct, costmap, o.footprint, 0)
        while hit is not None and hit.index == j and j + 1 < len(direct):
            j += 1
            hit = first_collision(direct, costmap, o.footprint, j)
        if hit is None:
            return tuple(float(v) for v in move), direct
    return None
