"""Synchronised reflections (Sec. 4.2, Eqs. 8-10).

Each robot estimates the carried object's centre from its own hands (Eq. 8); the other robot's
odometry and estimate give where robot i should be (its reflection, Eq. 9); the difference between
that and robot i's own odometry (Eq. 10) becomes its chest velocity, truncated to (vx, vy, wz).

All poses are 4 x 4 transforms: hands in their robot's chest frame (from the joint encoders and the
robot model), robots in the world (fused odometry, lifted from ``(x, y, yaw)`` if need be).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from baseline.perception.errors import PerceptionConfigError
from baseline.perception.transforms import (
    ChestVelocity,
    Pose2D,
    check_transform,
    invert,
    log2d,
    midpoint,
    pose2d_from_transform,
    saturate_velocity,
    transform_from_pose2d,
)


class HandPoses(NamedTuple):
    """Both hands of one robot, each a 4 x 4 pose in that robot's chest frame [m]."""

    left: np.ndarray
    right: np.ndarray


class GraspOffsets(NamedTuple):
    """The object centre in each hand frame (``T_ob^h`` of Eq. 8), constant while grasped."""

    left: np.ndarray
    right: np.ndarray

    @staticmethod
    def from_configuration(hands: HandPoses, object_in_robot: np.ndarray) -> GraspOffsets:
        """Offsets from one known configuration (the nominal grasp).

        Both robots must describe the *same* physical object frame: for two robots facing each
        other across the table, the object's yaw is 0 in one chest frame and pi in the other
        (see :func:`pair_grasp_offsets`). With the same yaw in both, Eq. 9 puts each robot's
        reflection at the other robot's place.

        Args:
            hands: hand poses in the robot's chest frame at that configuration.
            object_in_robot: the object centre's pose in the same chest frame (4 x 4).
        """
        T = check_transform(object_in_robot, "object_in_robot")
        return GraspOffsets(
            invert(check_transform(hands.left, "hands.left")) @ T,
            invert(check_transform(hands.right, "hands.right")) @ T,
        )


def pair_grasp_offsets(
    hands_r1: HandPoses, hands_r2: HandPoses, chest_to_centre: float
) -> tuple[GraspOffsets, GraspOffsets]:
    """Grasp offsets of two robots facing each other, the object centre between them.

    The object frame's x axis points from robot 1 to robot 2: yaw 0 in robot 1's chest frame,
    pi in robot 2's; the centre is ``chest_to_centre`` [m] ahead of each chest, at the mean height
    of that robot's hands.

    Args:
        hands_r1: robot 1's hands in its chest frame at the nominal grasp.
        hands_r2: robot 2's hands in its chest frame at the nominal grasp.
        chest_to_centre: distance from each chest frame to the object centre [m].
    """
    out = []
    for hands, yaw in ((hands_r1, 0.0), (hands_r2, np.pi)):
        T = transform_from_pose2d((chest_to_centre, 0.0, yaw))
        T[2, 3] = 0.5 * (hands.left[2, 3] + hands.right[2, 3])
        out.append(GraspOffsets.from_configuration(hands, T))
    return out[0], out[1]


@dataclass(frozen=True)
class ReflectionOptions:
    """Options of the reflection synchronisation.

    Attributes:
        gain: proportional gain from the reflection error to the chest velocity [1/s].
        max_linear_speed: saturation of the linear velocity [m/s].
        max_angular_speed: saturation of the yaw rate [rad/s].
    """

    gain: float = 1.0
    max_linear_speed: float = 0.05
    max_angular_speed: float = 0.2

    def __post_init__(self) -> None:
        if self.gain < 0 or self.max_linear_speed <= 0 or self.max_angular_speed <= 0:
            raise PerceptionConfigError(
                "gain must be >= 0 and the speed limits > 0, got "
                f"{self.gain}, {self.max_linear_speed}, {self.max_angular_speed}"
            )


@dataclass(frozen=True)
class ReflectionResult:
    """Reflection of robot i.

    Attributes:
        object_in_robot: the object centre estimated from robot i's hands (Eq. 8), chest frame.
        reflected_pose: where robot i should be, in the world (Eq. 9) (4 x 4).
        error_world: ``e_pi = T_pi^o (T_ri^o)^-1`` (Eq. 10) (4 x 4).
        error: the same error seen from robot i's chest frame, on the ground: ``(dx, dy, dyaw)``
            [m, m, rad] that robot i should travel.
        velocity: the truncated chest velocity (vx, vy, wz) in robot i's chest frame.
    """

    object_in_robot: np.ndarray
    reflected_pose: np.ndarray
    error_world: np.ndarray
    error: Pose2D
    velocity: ChestVelocity


def object_from_hands(hands: HandPoses, grasp: GraspOffsets) -> np.ndarray:
    """Eq. 8: midpoint of the two hand-based estimates of the object centre (4 x 4)."""
    return midpoint(
        check_transform(hands.right, "hands.right") @ grasp.right,
        check_transform(hands.left, "hands.left") @ grasp.left,
    )


class Reflection:
    """Reflection synchronisation of robot i against robot j.

    Args:
        grasp_i: robot i's object-in-hand offsets.
        grasp_j: robot j's object-in-hand offsets.
        options: gains and limits (defaults: :class:`ReflectionOptions`).
    """

    def __init__(
        self,
        grasp_i: GraspOffsets,
        grasp_j: GraspOffsets,
        options: ReflectionOptions | None = None,
    ) -> None:
        self.options = options if options is not None else ReflectionOptions()
        self.grasp_i = GraspOffsets(*(check_transform(T, "grasp_i") for T in grasp_i))
        self.grasp_j = GraspOffsets(*(check_transform(T, "grasp_j") for T in grasp_j))

    def update(
        self,
        hands_i: HandPoses,
        hands_j: HandPoses,
        pose_i: np.ndarray | Pose2D | tuple,
        pose_j: np.ndarray | Pose2D | tuple,
    ) -> ReflectionResult:
        """Reflection error and chest velocity of robot i.

        Args:
            hands_i: robot i's hands in its chest frame.
            hands_j: robot j's hands in its chest frame.
            pose_i: robot i's chest pose in the world: 4 x 4, or planar ``(x, y, yaw)``.
            pose_j: robot j's chest pose in the world, same convention.

        Returns:
            The reflected pose, the error and the chest velocity of robot i.
        """
        ob_i = object_from_hands(hands_i, self.grasp_i)
        ob_j = object_from_hands(hands_j, self.grasp_j)
        return self.update_objects(ob_i, ob_j, pose_i, pose_j)

    def update_objects(
        self,
        ob_i: np.ndarray,
        ob_j: np.ndarray,
        pose_i: np.ndarray | Pose2D | tuple,
        pose_j: np.ndarray | Pose2D | tuple,
    ) -> ReflectionResult:
        """:meth:`update` from the object's poses already taken from the hands (Eq. 8).

        Args:
            ob_i: the object in robot i's chest frame (``object_from_hands`` with ``grasp_i``).
            ob_j: the object in robot j's chest frame (with ``grasp_j``).
            pose_i: robot i's chest pose in the world: 4 x 4, or planar ``(x, y, yaw)``.
            pose_j: robot j's chest pose in the world, same convention.

        Returns:
            The reflected pose, the error and the chest velocity of robot i.
        """
        T_i = _as_transform(pose_i, "pose_i")
        T_j = _as_transform(pose_j, "pose_j")
        reflected = T_j @ ob_j @ invert(ob_i)  # Eq. 9
        error_world = reflected @ invert(T_i)  # Eq. 10
        # The same error in robot i's frame: T_i^-1 e T_i = T_i^-1 T_pi.
        error = pose2d_from_transform(invert(T_i) @ reflected)
        opts = self.options
        xi = opts.gain * log2d(error)
        return ReflectionResult(
            object_in_robot=ob_i,
            reflected_pose=reflected,
            error_world=error_world,
            error=error,
            velocity=saturate_velocity(xi, opts.max_linear_speed, opts.max_angular_speed),
        )


def _as_transform(pose: np.ndarray | Pose2D | tuple, name: str) -> np.ndarray:
    arr = np.asarray(pose, dtype=float)
    if arr.shape == (3,):
        return transform_from_pose2d(arr)
    return check_transform(arr, name)
