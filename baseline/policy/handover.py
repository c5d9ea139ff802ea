"""Handing a map-frame plan to the two walking controllers, with the map-to-odometry correction.

Map -> each controller's odometry (``E F^-1``: its estimate and the pair's best pose agree now),
then into the controller's commanded frame (``commands_from_odometry``), so that the footsteps
close the loop on where the robot really is. On a handover while walking, the correction that
accumulated since the last one (the fused pose's visual corrections) is brought in along the new
trajectory over ``correction_time``, not at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.se2 import compose, compose_rows, difference, inverse


class Handover:
    """The map-to-odometry corrections of the two robots' handovers.

    Args:
        correction_time: the plan time over which a handover brings a new correction in [s].
        correction_carry: a blend starts from the correction the previous blend has reached
            (True) or from that blend's target (False).
        mirrored_gait: robot 2 starts with the foot opposite to robot 1's.

    Attributes:
        blends: per robot, the last handover's blend ``(from, to, start time [s])``.
    """

    def __init__(self, correction_time: float, correction_carry: bool, mirrored_gait: bool) -> None:
        self.correction_time = correction_time
        self.correction_carry = correction_carry
        self.mirrored_gait = mirrored_gait
        self.blends: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}

    def hand(
        self,
        trajectory: Any,
        already: float,
        continuing: bool,
        now: float,
        walkers: dict[str, Any],
        estimates: dict[str, Any],
        best: dict[str, np.ndarray],
    ) -> float:
        """Hands each robot its pelvis trajectory, from now on, in its controller's frame.

        The controllers take a trajectory over ``handover()`` from now, executing the old one
        meanwhile when walking: the new one is handed from the plan state due then, so that the
        plan's clock runs on without a jump back.

        Args:
            trajectory: the plan's timed trajectory (map frame).
            already: the plan time that is due now [s].
            continuing: the controllers are executing this trajectory's time line (a retrack, a
                spliced replan); False for a fresh plan, which starts where the robots stand.
            now: the policy's time [s].
            walkers: per robot, its ``WalkingController``.
            estimates: per robot, the controller's last ``BaseEstimate`` (None before the first).
            best: per robot, the pair's best pose in the map frame [m, m, rad].

        Returns:
            The policy time at which the plan's time 0 falls [s].
        """
        delay, spliced = walkers["r1"].handover()
        times = trajectory.times
        first = already + (delay if spliced and continuing else 0.0)
        keep = times >= min(first, float(times[-1])) - 1e-9
        plan_start = now + delay - float(times[keep][0])
        start = now + delay
        lead = None
        for a, poses in (("r1", trajectory.robot1), ("r2", trajectory.robot2)):
            walker, est = walkers[a], estimates[a]
            if est is None:
                local = poses[keep] - poses[keep][0]
            else:
                to_odom = compose(est.torso_planar, inverse(best[a]))
                maps = self._corrections(a, to_odom, times[keep], start, continuing and spliced)
                local = walker.commands_from_odometry(compose_rows(maps, poses[keep]), est)
            walker.set_trajectory(times[keep] - times[keep][0], local, lead=lead)
            if self.mirrored_gait and walker.lead is not None:
                # Facing each other, robot 2 leads with the foot on robot 1's lead side of the
                # world: both shift their weight the same way, and the pair sways as one.
                lead = "right" if walker.lead == "left" else "left"
        return plan_start

    def _corrections(
        self, agent: str, to_odom: np.ndarray, times: np.ndarray, start: float, blend_in: bool
    ) -> np.ndarray:
        """The map-to-odometry correction along the handed samples (N, 3), the blend recorded."""
        blend = self.correction_time
        held = self.blends.get(agent)
        if blend_in and held is not None and blend > 0:
            old = self.due(held, start)
            w = np.clip((times - times[0]) / blend, 0.0, 1.0)
            d = difference(old, to_odom)
            maps = old[None, :] + w[:, None] * d[None, :]
        else:
            old = to_odom
            maps = np.repeat(to_odom[None, :], int(times.size), axis=0)
        self.blends[agent] = (old, to_odom, start)
        return maps

    def due(self, held: tuple[np.ndarray, np.ndarray, float], at: float) -> np.ndarray:
        """The correction a handover's blend has reached at ``at`` [s] (its target uncarried)."""
        base, target, start = held
        if not self.correction_carry:
            return target
        w = min(max((at - start) / self.correction_time, 0.0), 1.0)
        return base + w * difference(base, target)
