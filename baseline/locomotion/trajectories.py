"""Timed pelvis trajectories: straight/turn primitives and the pair's per-robot pelvis paths.

The pair's planner works on the table centre (``envs.geometry``: robot 1 behind it facing +x, robot
2 ahead of it facing robot 1). Each robot's controller wants its own pelvis trajectory in its own
odometry frame (its torso pose at reset), which :func:`robot_pelvis_trajectory` provides.
"""

from __future__ import annotations

import math

import numpy as np

from baseline.errors import TrajectoryError
from envs.geometry import PELVIS_TO_TABLE_CENTRE


def straight_trajectory(
    goal: tuple[float, float, float], speed: float = 0.1, turn_rate: float = 0.3, samples: int = 50
) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation from the origin to ``goal`` ``(x, y, yaw)`` at the given rates.

    Args:
        goal: final pelvis pose [m, m, rad].
        speed: planar speed [m/s].
        turn_rate: yaw rate [rad/s].
        samples: number of samples.

    Returns:
        ``(times (N,), poses (N, 3))``.
    """
    if speed <= 0.0 or turn_rate <= 0.0:
        raise TrajectoryError(f"speed and turn_rate must be > 0, got {speed}, {turn_rate}")
    dist = math.hypot(goal[0], goal[1])
    duration = max(dist / speed, abs(goal[2]) / turn_rate, 0.5)
    times = np.linspace(0.0, duration, samples)
    return times, np.outer(times / duration, np.asarray(goal, dtype=float))


def robot_pelvis_trajectory(
    times: np.ndarray, table_poses: np.ndarray, robot: int, offset: float = PELVIS_TO_TABLE_CENTRE
) -> tuple[np.ndarray, np.ndarray]:
    """A robot's pelvis trajectory, in its start frame, from the table-centre path (world).

    Args:
        times: sample times (N,) [s].
        table_poses: table-centre poses ``(x, y, yaw)`` (N, 3), yaw from robot 1 to robot 2.
        robot: 0 for robot 1 (behind the table, facing it), 1 for robot 2 (facing robot 1).
        offset: pelvis-to-table-centre distance [m].

    Returns:
        ``(times, poses)`` with ``poses[0] == (0, 0, 0)``.
    """
    poses = np.asarray(table_poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or robot not in (0, 1):
        raise TrajectoryError(f"need table poses (N, 3) and robot 0 or 1, got {poses.shape}, {robot}")
    sign = -1.0 if robot == 0 else 1.0
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + sign * offset * np.cos(poses[:, 2])
    out[:, 1] = poses[:, 1] + sign * offset * np.sin(poses[:, 2])
    out[:, 2] = poses[:, 2] + (0.0 if robot == 0 else math.pi)
    start = out[0].copy()
    c, s = math.cos(start[2]), math.sin(start[2])
    rel = out - start
    local = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], rel[:, 2]])
    return np.asarray(times, dtype=float), local
