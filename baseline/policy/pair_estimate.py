"""The pair's pose in the map frame from both robots' fused odometry and the visual feedback."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from envs.se2 import compose, inverse, wrap_angle


def mean_pose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The mean of two planar poses (x, y, yaw): positions averaged, yaw on the circle."""
    yaw = float(a[2]) + 0.5 * float(np.arctan2(np.sin(b[2] - a[2]), np.cos(b[2] - a[2])))
    return np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), yaw])


class PairEstimate:
    """Where the two robots are: each one's fused pose and robot 2 as robot 1's camera measures it.

    Robot 2 walks backward, where its own odometry is weakest; while the visual feedback sees it,
    robot 1's fused pose composed with the synchronised offset and the displacement measured over
    the last ``vf_window`` seconds places it better than robot 2's own fusion.

    Args:
        start_r2: robot 2's synchronised start pose in the map frame (robot 1's start frame) [m, rad].
        pair_estimate: ``"robot1"`` or ``"mean"`` (``ScriptedPolicyOptions.pair_estimate``).
        robot2_yaw: ``"visual"``, ``"planned"`` or ``"own"`` (``ScriptedPolicyOptions.robot2_yaw``).
        vf_window: how long a visual-feedback displacement counts [s].

    Attributes:
        fused: per robot, the fused torso pose (x, y, yaw) in the map frame [m, m, rad].
        vf_result: the last visual-feedback result (None before the first).
        vf_recent: ``(time [s], displacement)`` of the valid results within ``vf_window``.
    """

    def __init__(self, start_r2: np.ndarray, pair_estimate: str, robot2_yaw: str, vf_window: float) -> None:
        self.start_r2 = np.asarray(start_r2, dtype=float)
        self.pair_estimate = pair_estimate
        self.robot2_yaw = robot2_yaw
        self.vf_window = vf_window
        self.fused: dict[str, np.ndarray] = {"r1": np.zeros(3), "r2": self.start_r2.copy()}
        self.vf_result: Any = None
        self.vf_recent: list[tuple[float, np.ndarray]] = []

    def add_visual_feedback(self, time: float, result: Any) -> None:
        """A new visual-feedback frame replaces the last measurement; an invalid one drops it.

        Args:
            time: the frame's time [s].
            result: a ``VisualFeedbackResult`` (``valid``, ``displacement``).
        """
        self.vf_result = result
        if result.valid:
            self.vf_recent.append((time, np.array(result.displacement, dtype=float)))
        horizon = time - self.vf_window
        self.vf_recent = [(t, d) for t, d in self.vf_recent if t >= horizon]

    def poses(self, planned_relative_yaw: Callable[[], float]) -> tuple[np.ndarray, np.ndarray]:
        """Robot 1's pose and robot 2's best estimate in the map frame [m, m, rad].

        Args:
            planned_relative_yaw: robot 2's yaw minus robot 1's on the plan now [rad] (called for
                ``robot2_yaw="planned"`` only).
        """
        r1 = self.fused["r1"]
        vf = self.vf_result
        if vf is not None and vf.valid and self.vf_recent:
            shift = np.mean([d for _, d in self.vf_recent], axis=0)
            if self.pair_estimate == "mean":
                # Robot 2's own fused pose places robot 1 too, through the measured offset: the
                # two robots' estimates drift apart, and their mean halves independent drifts.
                offset = compose(self.start_r2, shift)
                r1 = mean_pose(r1, compose(self.fused["r2"], inverse(offset)))
            r2 = compose(compose(r1, self.start_r2), shift)
            if self.robot2_yaw == "own":
                r2[2] = self.fused["r2"][2]
            elif self.robot2_yaw == "planned":
                r2[2] = wrap_angle(float(r1[2]) + planned_relative_yaw())
            return r1, r2
        return r1, self.fused["r2"]
