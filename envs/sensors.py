"""What a real Nao senses: leg odometry from its encoders and FSRs, and its head RGB-D camera.

Planar poses are ``(x, y, yaw)`` arrays [m, m, rad].

This module holds the leg kinematics and odometry; the head camera's renderer is in
``envs.camera_rig`` (drawn on worker threads by ``envs.camera_worker``) and the env's compiled
per-tick observation in ``envs.proprio_kernels``. Their public names are re-exported here.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from envs.camera_rig import CULL_MARGIN, CameraFrame, CameraRig
from envs.camera_worker import CameraWorker
from envs.proprio_kernels import ODOMETRY_STATE, PROPRIO_WIDTH, proprio_kernel
from envs.robot_description import JOINT_NAMES
from envs.robot_mjcf import standalone_robot_mjcf
from envs.se2 import compose_floats, inverse_floats

__all__ = [
    "CULL_MARGIN",
    "ODOMETRY_STATE",
    "PROPRIO_WIDTH",
    "SWITCH_RATIO",
    "CameraFrame",
    "CameraRig",
    "CameraWorker",
    "LegKinematics",
    "LegOdometry",
    "joints_to_full",
    "leg_chains",
    "planar_from_matrix",
    "proprio_kernel",
]


def planar_from_matrix(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Projects a 3-D pose onto the floor: ``(x, y, yaw of the x axis)``."""
    return np.array([float(pos[0]), float(pos[1]), math.atan2(rot[1, 0], rot[0, 0])])


class LegKinematics:
    """Forward kinematics of one Nao from its encoders (a private MuJoCo model, no simulation)."""

    def __init__(self) -> None:
        self._model = _kinematic_model()
        self._data = mujoco.MjData(self._model)
        self._data.qpos[3] = 1.0
        self._soles = (self._model.site("l_sole").id, self._model.site("r_sole").id)
        left, right = self._soles
        step = right - left
        self._pick: Any = slice(left, right + 1, step) if step > 0 else np.array(self._soles)
        # Views into the private MjData (they stay valid: its arrays never move).
        self._qpos = self._data.qpos[7:]
        self._site_xpos = self._data.site_xpos
        self._site_xmat = self._data.site_xmat

    def torso_in_soles(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Planar pose of the torso in each sole's frame.

        Args:
            joints: the 26 joint angles (``JOINT_NAMES`` order) [rad].

        Returns:
            ``(torso in left sole, torso in right sole)`` planar poses.
        """
        left, right = self.torso_in_soles_tuple(joints)
        return np.array(left), np.array(right)

    def torso_in_soles_tuple(self, joints: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``torso_in_soles`` as plain float tuples (the env's per-tick path: no small arrays)."""
        self._qpos[:] = joints
        mujoco.mj_kinematics(self._model, self._data)
        (lx, ly, _), (rx, ry, _) = self._site_xpos[self._pick].tolist()
        lrot, rrot = self._site_xmat[self._pick].tolist()
        return (
            inverse_floats(lx, ly, math.atan2(lrot[3], lrot[0])),
            inverse_floats(rx, ry, math.atan2(rrot[3], rrot[0])),
        )


_KIN_MODEL: list[Any] = []


def _kinematic_model() -> Any:
    if not _KIN_MODEL:
        _KIN_MODEL.append(mujoco.MjModel.from_xml_string(standalone_robot_mjcf()))
    return _KIN_MODEL[0]


SWITCH_RATIO = 1.5
"""The leg odometry's support hysteresis: the other foot takes over at this load ratio [-]."""


class LegOdometry:
    """Firmware-style odometry: dead reckoning of the torso through the support foot.

    The support foot is the one whose FSRs carry more weight (with hysteresis). Its pose in the
    odometry frame is frozen while it supports; the torso pose follows from the encoders. Sliding
    feet are invisible to it and leg flexibility makes it drift, as on the real robot.

    Args:
        switch_ratio: the other foot becomes the support when it carries this many times the load
            of the current one [-].
    """

    def __init__(self, switch_ratio: float = SWITCH_RATIO) -> None:
        self.switch_ratio = switch_ratio
        self._kin = LegKinematics()
        self.kinematics = self._kin
        """The encoder kinematics this odometry integrates."""
        self.support = 0
        self._foot: tuple[float, ...] = (0.0, 0.0, 0.0)
        self._pose: tuple[float, ...] = (0.0, 0.0, 0.0)

    @property
    def pose(self) -> np.ndarray:
        """The torso pose in the odometry frame (a copy)."""
        return np.array(self._pose)

    def reset(self, joints: np.ndarray) -> np.ndarray:
        """Starts the odometry frame at the current torso pose.

        Args:
            joints: the 26 joint angles [rad].

        Returns:
            The torso pose in the odometry frame (zero).
        """
        return np.array(self.reset_tuple(self._kin.torso_in_soles_tuple(joints)))

    def update(self, joints: np.ndarray, left_force: float, right_force: float) -> np.ndarray:
        """Advances the odometry by one tick.

        Args:
            joints: the 26 measured joint angles [rad].
            left_force: total FSR force under the left foot [N].
            right_force: total FSR force under the right foot [N].

        Returns:
            The torso pose in the odometry frame.
        """
        in_soles = self._kin.torso_in_soles_tuple(joints)
        return np.array(self.update_tuple(in_soles, left_force, right_force))

    def reset_tuple(self, in_soles: tuple[tuple[float, ...], tuple[float, ...]]) -> tuple[float, ...]:
        """``reset`` from ``LegKinematics.torso_in_soles_tuple`` output (the env's fast path)."""
        self.support = 0
        self._pose = (0.0, 0.0, 0.0)
        self._foot = compose_floats(self._pose, inverse_floats(*in_soles[self.support]))
        return self._pose

    def update_tuple(
        self, in_soles: tuple[tuple[float, ...], tuple[float, ...]], left_force: float, right_force: float
    ) -> tuple[float, ...]:
        """``update`` from ``LegKinematics.torso_in_soles_tuple`` output (the env's fast path)."""
        forces = (left_force, right_force)
        support = self.support
        other = 1 - support
        if forces[other] > self.switch_ratio * forces[support] + 1e-6:
            # Hand the odometry over to the new support foot at the current torso pose.
            self._foot = compose_floats(self._pose, inverse_floats(*in_soles[other]))
            self.support = support = other
        self._pose = compose_floats(self._foot, in_soles[support])
        return self._pose


def joints_to_full(actuated: np.ndarray) -> np.ndarray:
    """Expands 25 actuated joint values to the 26 joints (RHipYawPitch = LHipYawPitch).

    Args:
        actuated: values in ``ACTUATED_JOINT_NAMES`` order.

    Returns:
        Values in ``JOINT_NAMES`` order.
    """
    full = np.empty(len(JOINT_NAMES))
    full[:8] = actuated[:8]
    full[8] = actuated[2]
    full[9:] = actuated[8:]
    return full


def leg_chains() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The torso-to-sole chains of the private kinematic model, for ``proprio_kernel``.

    Returns:
        ``(links (2, m, 14) [body pos 3, body quat 4, joint pos 3, joint axis 3, joint qpos0],
        joints (2, m) index into the 26 joints (``JOINT_NAMES``) or -1, lengths (2,),
        soles (2, 7) [site pos 3, site quat 4])``, left leg first.
    """
    model = _kinematic_model()
    chains = []
    for name in ("l_sole", "r_sole"):
        site = model.site(name).id
        body = int(model.site_bodyid[site])
        bodies = []
        while body != 1:  # up to the torso (the free body)
            if model.body_jntnum[body] > 1:
                raise ValueError(f"leg body {model.body(body).name} has more than one joint")
            bodies.append(body)
            body = int(model.body_parentid[body])
        chains.append((site, bodies[::-1]))
    m = max(len(b) for _, b in chains)
    links = np.zeros((2, m, 14))
    joints = np.full((2, m), -1, dtype=np.int64)
    lengths = np.zeros(2, dtype=np.int64)
    soles = np.zeros((2, 7))
    for leg, (site, bodies) in enumerate(chains):
        lengths[leg] = len(bodies)
        soles[leg, 0:3] = model.site_pos[site]
        soles[leg, 3:7] = model.site_quat[site]
        for k, b in enumerate(bodies):
            links[leg, k, 0:3] = model.body_pos[b]
            links[leg, k, 3:7] = model.body_quat[b]
            if model.body_jntnum[b] == 1:
                j = int(model.body_jntadr[b])
                if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ValueError(f"leg joint {model.joint(j).name} is not a hinge")
                links[leg, k, 7:10] = model.jnt_pos[j]
                links[leg, k, 10:13] = model.jnt_axis[j]
                adr = int(model.jnt_qposadr[j])
                links[leg, k, 13] = model.qpos0[adr]
                joints[leg, k] = adr - 7  # the free joint takes qpos[0:7]
    return links, joints, lengths, soles
