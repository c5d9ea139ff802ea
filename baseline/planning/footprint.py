"""Planar kinematics and footprint of the robot-table-robot system (Sec. 2.1, pivot model).

A configuration is ``(x_r1, y_r1, theta_r1, rel_ob, rel_r2)`` [m, m, rad, rad, rad]:

* ``(x_r1, y_r1, theta_r1)`` is robot 1's pelvis pose; robot 1 faces ``theta_r1``.
* Robot 1's pivot (middle of its hands) lies ``pivot_ahead_of_pelvis`` ahead of its pelvis.
* The table yaw is ``theta_ob = theta_r1 + rel_ob``; the table centre lies ``grasp_half_length``
  beyond pivot 1 along ``theta_ob``, and robot 2's pivot as far again.
* Robot 2's pelvis lies ``pivot_ahead_of_pelvis`` from pivot 2 along ``theta_ob + rel_r2``; robot 2
  faces back towards the table, so its yaw is ``theta_r2 = theta_ob + rel_r2 + pi``.

With ``rel_ob = rel_r2 = 0`` this is the nominal carrying configuration of ``envs.geometry``: the
pair pose (table centre, yaw from robot 1 towards robot 2) has yaw ``theta_r1``. The 5-D state of
Eq. 2 is ``(x_r1, y_r1, theta_r1, theta_ob, theta_r2)`` with absolute angles.

The footprint is three oriented rectangles: each robot's bounding rectangle, stretched forward to its
pivot so that the arms are covered, and the table top stretched to both grasp lines (handles).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from baseline.planning.errors import InvalidOptions
from envs import geometry
from envs.se2 import wrap_angles


@dataclass(frozen=True)
class FootprintOptions:
    """Dimensions of the planar system model.

    Attributes:
        pivot_ahead_of_pelvis: distance from a pelvis to its pivot along its heading [m].
        grasp_half_length: distance from the table centre to each pivot [m].
        robot_length: robot rectangle length along its heading, centred on the pelvis [m].
        robot_width: robot rectangle width (arms included) [m].
        table_length: table rectangle length along the carrying axis [m].
        table_width: table rectangle width [m].
        padding: extra margin added on every side of every rectangle [m].
    """

    pivot_ahead_of_pelvis: float = geometry.PIVOT_AHEAD_OF_PELVIS
    grasp_half_length: float = geometry.GRASP_HALF_LENGTH
    robot_length: float = geometry.ROBOT_FOOTPRINT_LENGTH
    robot_width: float = geometry.ROBOT_FOOTPRINT_WIDTH
    table_length: float = 2.0 * geometry.GRASP_HALF_LENGTH
    table_width: float = geometry.TABLE_TOP_WIDTH
    padding: float = 0.0

    def __post_init__(self) -> None:
        for name in ("grasp_half_length", "robot_length", "robot_width", "table_length", "table_width"):
            if not getattr(self, name) > 0.0:
                raise InvalidOptions(f"FootprintOptions.{name} must be > 0, got {getattr(self, name)}")
        if self.pivot_ahead_of_pelvis < 0.0 or self.padding < 0.0:
            raise InvalidOptions("FootprintOptions.pivot_ahead_of_pelvis and padding must be >= 0")

    @property
    def pelvis_to_table_centre(self) -> float:
        """Pelvis-to-table-centre distance in the nominal configuration [m]."""
        return self.pivot_ahead_of_pelvis + self.grasp_half_length

    @property
    def pelvis_clearance(self) -> float:
        """Radius of the disc around a pelvis that its rectangle always covers [m]."""
        return min(self.robot_length / 2.0, self.robot_width / 2.0) + self.padding


class SystemPoses(NamedTuple):
    """Poses of the parts of the system; arrays with a trailing axis of 3 (x, y, yaw) or 2 (x, y)."""

    robot1: np.ndarray
    table: np.ndarray
    robot2: np.ndarray
    pivot1: np.ndarray
    pivot2: np.ndarray


def system_poses(config: np.ndarray, options: FootprintOptions) -> SystemPoses:
    """Forward kinematics of the pivot model.

    Args:
        config: configurations ``(..., 5)``: x_r1 [m], y_r1 [m], theta_r1, rel_ob, rel_r2 [rad].
        options: system dimensions.

    Returns:
        The poses of both pelvises, the table centre and both pivots.
    """
    config = np.asarray(config, dtype=float)
    x, y, th1, rel_ob, rel_r2 = (config[..., i] for i in range(5))
    d = options.pivot_ahead_of_pelvis
    g = options.grasp_half_length
    th_ob = th1 + rel_ob
    phi = th_ob + rel_r2
    p1 = np.stack([x + d * np.cos(th1), y + d * np.sin(th1)], axis=-1)
    u_ob = np.stack([np.cos(th_ob), np.sin(th_ob)], axis=-1)
    centre = p1 + g * u_ob
    p2 = centre + g * u_ob
    r2 = p2 + d * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    return SystemPoses(
        robot1=np.stack([x, y, wrap_angles(th1)], axis=-1),
        table=np.concatenate([centre, wrap_angles(th_ob)[..., None]], axis=-1),
        robot2=np.concatenate([r2, wrap_angles(phi + np.pi)[..., None]], axis=-1),
        pivot1=p1,
        pivot2=p2,
    )


def config_to_state5(config: np.ndarray, options: FootprintOptions) -> np.ndarray:
    """Convert configurations to the 5-D state of Eq. 2 with absolute, wrapped angles.

    Args:
        config: configurations ``(..., 5)`` as in :func:`system_poses`.
        options: system dimensions.

    Returns:
        ``(..., 5)``: x_r1 [m], y_r1 [m], theta_r1, theta_ob, theta_r2 [rad].
    """
    config = np.asarray(config, dtype=float)
    th1 = config[..., 2]
    th_ob = th1 + config[..., 3]
    th_r2 = th_ob + config[..., 4] + np.pi
    return np.stack(
        [config[..., 0], config[..., 1], wrap_angles(th1), wrap_angles(th_ob), wrap_angles(th_r2)],
        axis=-1,
    )


def config_from_pair_pose(pose: tuple[float, float, float], options: FootprintOptions) -> np.ndarray:
    """Nominal configuration whose table centre is at a pair pose.

    Args:
        pose: table centre ``(x [m], y [m], yaw [rad])``, yaw from robot 1 towards robot 2.
        options: system dimensions.

    Returns:
        Configuration ``(5,)`` with both relative angles zero.
    """
    x, y, yaw = (float(v) for v in pose)
    r = options.pelvis_to_table_centre
    return np.array([x - r * np.cos(yaw), y - r * np.sin(yaw), yaw, 0.0, 0.0])


def footprint_rectangles(config: np.ndarray, options: FootprintOptions) -> np.ndarray:
    """Oriented rectangles covering the system.

    Args:
        config: configurations ``(..., 5)`` as in :func:`system_poses`.
        options: system dimensions.

    Returns:
        ``(..., 3, 5)`` rows ``(cx [m], cy [m], yaw [rad], half_length [m], half_width [m])`` for
        robot 1, the table and robot 2.
    """
    poses = system_poses(config, options)
    d = options.pivot_ahead_of_pelvis
    half_rl = options.robot_length / 2.0
    # Robot rectangle from its back edge to its pivot, so that the arms are covered.
    front = max(d, half_rl)
    shift = (front - half_rl) / 2.0
    hl_robot = (front + half_rl) / 2.0 + options.padding
    hw_robot = options.robot_width / 2.0 + options.padding
    rows = []
    for pose in (poses.robot1, poses.robot2):
        yaw = pose[..., 2]
        rows.append(
            np.stack(
                [
                    pose[..., 0] + shift * np.cos(yaw),
                    pose[..., 1] + shift * np.sin(yaw),
                    yaw,
                    np.full_like(yaw, hl_robot),
                    np.full_like(yaw, hw_robot),
                ],
                axis=-1,
            )
        )
    tab = poses.table
    rows.insert(
        1,
        np.stack(
            [
                tab[..., 0],
                tab[..., 1],
                tab[..., 2],
                np.full_like(tab[..., 2], options.table_length / 2.0 + options.padding),
                np.full_like(tab[..., 2], options.table_width / 2.0 + options.padding),
            ],
            axis=-1,
        ),
    )
    return np.stack(rows, axis=-2)


def rectangle_corners(rects: np.ndarray) -> np.ndarray:
    """Corners of oriented rectangles.

    Args:
        rects: ``(..., 5)`` rows as returned by :func:`footprint_rectangles`.

    Returns:
        ``(..., 4, 2)`` corner coordinates [m], counter-clockwise.
    """
    rects = np.asarray(rects, dtype=float)
    c, s = np.cos(rects[..., 2]), np.sin(rects[..., 2])
    hl, hw = rects[..., 3], rects[..., 4]
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    ax = signs[:, 0] * hl[..., None]
    ay = signs[:, 1] * hw[..., None]
    x = rects[..., 0, None] + ax * c[..., None] - ay * s[..., None]
    y = rects[..., 1, None] + ax * s[..., None] + ay * c[..., None]
    return np.stack([x, y], axis=-1)
