"""Recovery of a pair that cannot follow a plan: stops, straight sweeps out and to the goal, head scans.

The sweeps are pure functions of the pair's estimated table pose and its costmap
(:func:`free_sweep_to`, :func:`clear_move`); :class:`RecoveryBehaviours` holds the behaviours that
walk them, stop the pair or turn its heads, as methods of the policy that composes the stages
(``ScriptedPolicy`` inherits them and owns the state they act on).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from baseline.planning import first_collision
from baseline.planning.trajectory import direct_trajectory
from baseline.policy.status import AGENTS, Phase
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


class RecoveryBehaviours:
    """The policy's recovery behaviours: arrival corrections, tilt reflex, moves, head scans, stop.

    A mixin of ``ScriptedPolicy``: the methods act on its state (``status``, ``walkers``, ``plan``,
    ``time``, the hold and correction counters) and call its handover (``_follow``), costmap and
    planning (``_costmap``, ``_plan_fresh``).
    """

    def _correct_arrival(self) -> None:
        """Arrived where the estimate says the table is off the goal: walk the rest straight.

        The lattice ends a plan on its own cells and headings, and the controllers walk it on leg
        odometry between hand-overs, so the pair can stop short of the goal although the fused
        pose knows it. Up to ``arrival_corrections`` times, the table's estimated pose is
        interpolated straight to the goal (when that sweep is free in the costmap), else planned
        afresh.
        """
        if self._corrections >= self.options.arrival_corrections:
            return
        table = self.table_estimate()
        dist, yaw = arrival_error(table, self.plan_goal)
        if dist <= self.options.arrival_tolerance[0] and yaw <= self.options.arrival_tolerance[1]:
            return
        self._corrections += 1
        self._last_check = self.time
        direct = free_sweep_to(table, self.plan_goal, self._costmap(), self.planner_options)
        if direct is None:
            self._plan_fresh()
            return
        self._follow(direct, 0.0, continuing=False)
        self.status.phase = Phase.WALKING

    def _check_tilt(self, observations: dict[str, Any]) -> None:
        """The safety reflex: walking, a torso tilt beyond ``tilt_stop`` stops the pair."""
        limit = self.options.tilt_stop
        if limit is None or self.status.phase != Phase.WALKING:
            return
        tilt = max(float(np.max(np.abs(observations[a]["torso_rp"]))) for a in AGENTS)
        if tilt > limit:
            self._stop(f"torso tilt {tilt:.3f} rad beyond {limit} rad: standing {self.options.tilt_hold} s")
            self._hold_until = self.time + self.options.tilt_hold

    def _reposition(self, costmap: Any, moves: Any) -> bool:
        """A stopped pair that cannot plan walks the table straight to a nearby pose and tries again.

        Two cases (``backoff_moves``, ``scan_moves``): the pair's footprint touches an obstacle,
        so no plan can start there (a stop close to an obstacle that moved onto the path, or one
        the cameras saw late); or no path exists on the map, which may still hold obstacles
        where the cameras have not looked again (an obstacle's old place after it moved): turning
        shows them that part of the room. The table's estimated pose is moved by each move in turn
        (in its own frame); the first straight sweep that stays clear (but for its first samples,
        while it leaves an obstacle) is walked, and a fresh plan follows once it is done (the pair
        stays in the ``stopped`` phase meanwhile). At most ``reposition_attempts`` per episode.

        Returns:
            Whether a move was started.
        """
        if self.status.repositions >= self.options.reposition_attempts:
            return False
        found = clear_move(self.table_estimate(), moves, costmap, self.planner_options)
        if found is None:
            return False
        move, direct = found
        self.status.repositions += 1
        self._follow(direct, 0.0, continuing=False)
        delay, _ = self.walkers["r1"].handover()
        self._hold_until = self.time + delay + float(direct.times[-1]) + 1.0
        self.status.reason += f"; moving the table by {move}"
        return True

    def _scan_heads(self) -> bool:
        """A stopped pair with no path turns both heads through ``head_scan`` and plans again.

        The stand is held meanwhile (``_hold_until``); :meth:`_aim_heads` sets the heads' yaw in
        the controllers' posture references, and the mapper and odometry take the camera from
        the encoders as always. At most ``head_scans`` per episode.

        Returns:
            Whether a scan was started.
        """
        o = self.options
        if not o.head_scan or self.status.head_scans >= o.head_scans or self.head_scan.active:
            return False
        self.status.head_scans += 1
        self._start_head_scan()
        self.status.reason += "; turning the heads"
        return True

    def _start_head_scan(self) -> None:
        """Starts turning the heads through ``head_scan`` now and holds the stand until it ends."""
        self._hold_until = self.head_scan.begin(self.time)

    def _stop(self, reason: str) -> None:
        """Stand still.

        Walking, at the executed trajectory's pose due when the footprints being kept are stepped
        (the controllers keep those, Sec. 5.2); otherwise where the robots are commanded now. Already
        stopped, keep standing (a new hold would splice the kept footsteps again).
        """
        already = self.status.phase == Phase.STOPPED
        walking = self.status.phase == Phase.WALKING and self.plan is not None
        self.status.phase = Phase.STOPPED
        self.status.reason = reason
        if already:
            return
        delay, spliced = self.walkers["r1"].handover()
        if walking and spliced:
            # Where the trajectory being executed is due when the kept footprints are stepped.
            holds = {a: self.walkers[a].trajectory_torso(self.walkers[a].time + delay) for a in AGENTS}
        else:
            holds = {a: self.walkers[a].commanded_torso() for a in AGENTS}
        for a in AGENTS:
            self.walkers[a].set_trajectory(np.array([0.0, 2.0]), np.stack([holds[a], holds[a]]))
