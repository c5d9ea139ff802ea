"""The robot's own kinematic model, as the scripted pipeline uses it (Pinocchio, from ``envs.robot``).

A real controller has its robot's URDF; this stage answers the questions the other stages ask of
it, from encoder angles only: where the head camera and the hands are in the chest (torso) frame,
and where the chest is in the world given a planar pose estimate and the IMU's roll and pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from envs.robot import CAMERA_CV_FROM_SITE, build_pinocchio_model


@dataclass(frozen=True)
class ChestKinematics:
    """Poses in the chest (torso) frame for one configuration.

    Attributes:
        camera: OpenCV camera frame (x right, y down, z forward) in the chest frame (4 x 4).
        left_hand: left grasp frame in the chest frame (4 x 4).
        right_hand: right grasp frame in the chest frame (4 x 4).
        height: chest height above the lower sole [m].
    """

    camera: np.ndarray
    left_hand: np.ndarray
    right_hand: np.ndarray
    height: float


class RobotKinematics:
    """Forward kinematics of one Nao from its 26 joint angles.

    Args:
        model: the Pinocchio model; ``envs.robot.build_pinocchio_model()`` by default.
    """

    def __init__(self, model: pin.Model | None = None) -> None:
        self.model = model if model is not None else build_pinocchio_model()
        self.data = self.model.createData()
        names = ("head_camera", "l_grasp", "r_grasp", "l_sole", "r_sole")
        self._frames = [self.model.getFrameId(n, pin.FrameType.OP_FRAME) for n in names]
        self._q = pin.neutral(self.model)

    def chest(self, joints: np.ndarray) -> ChestKinematics:
        """Camera, hands and chest height in the chest frame.

        Args:
            joints: the 26 joint angles (``envs.robot.JOINT_NAMES`` order) [rad].

        Returns:
            The poses.
        """
        self._q[7:] = joints
        pin.framesForwardKinematics(self.model, self.data, self._q)
        cam, lh, rh, ls, rs = (self.data.oMf[f] for f in self._frames)
        camera = np.eye(4)
        camera[:3, :3] = cam.rotation @ CAMERA_CV_FROM_SITE
        camera[:3, 3] = cam.translation
        height = -min(ls.translation[2], rs.translation[2])
        return ChestKinematics(camera, lh.homogeneous.copy(), rh.homogeneous.copy(), float(height))


def chest_in_world(pose: np.ndarray, roll: float, pitch: float, height: float) -> np.ndarray:
    """The chest frame in the world from a planar pose, the IMU tilt and the chest height.

    Args:
        pose: planar chest pose ``(x, y, yaw)`` [m, m, rad].
        roll: IMU roll [rad].
        pitch: IMU pitch [rad].
        height: chest height above the floor [m].

    Returns:
        A 4 x 4 transform.
    """
    cy, sy = math.cos(pose[2]), math.sin(pose[2])
    yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = yaw @ pin.rpy.rpyToMatrix(roll, pitch, 0.0)
    T[:3, 3] = (pose[0], pose[1], height)
    return T
