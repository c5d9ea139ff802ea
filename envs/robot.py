"""The Nao H25 V5 model, generated from its parameter data for MuJoCo and Pinocchio alike.

One description, ``assets/nao_h25_v50.json`` (numbers from the ros-naoqi URDF, see
``assets/ATTRIBUTION.md``), is turned into an MJCF body tree (``envs.robot_mjcf``). The same MJCF
(with a free joint and no scene) feeds Pinocchio's MJCF reader, so simulation and control share one
source of truth.

Model facts (see ``NaoModelOptions``):
    * 26 joints in the data's order, 25 actuated: ``RHipYawPitch`` mirrors ``LHipYawPitch`` through
      a joint equality (one motor drives both on the real robot).
    * Position servos whose torque is limited to ``force_scale`` times the URDF efforts, with joint
      armature and damping (the nearly massless hand links need armature to stay stable).
    * Box feet matching the FSR rectangle, capsules for limbs, a box torso, a sphere head, an RGB-D
      camera (the paper's Xtion) on top of the head, black marking strips on the body.

The model is split by concern: ``envs.robot_description`` (names, limits, servo options, camera),
``envs.robot_visuals`` (marks and meshes), ``envs.robot_mjcf`` (the MJCF text); this module builds
the models (``build_pinocchio_model``, ``nominal_posture``) and re-exports the public names.
"""

from __future__ import annotations

import functools
import os
import tempfile
from typing import Any

import numpy as np

from envs.robot_description import (
    ACTUATED_JOINT_NAMES,
    CAMERA_CV_FROM_SITE,
    CAMERA_FOVY_DEG,
    CAMERA_HEIGHT,
    CAMERA_PITCH_DEG,
    CAMERA_POS_IN_HEAD,
    CAMERA_WIDTH,
    COUPLED_JOINT,
    DATA_PATH,
    FSR_NAMES,
    HAND_JOINTS,
    HEAD_JOINTS,
    JOINT_NAMES,
    LEG_JOINT_KEYS,
    SITE_NAMES,
    NaoModelOptions,
    camera_intrinsics,
    joint_efforts,
    joint_group,
    joint_limits,
    joint_velocity_limits,
    load_description,
)
from envs.robot_mjcf import (
    BODY_RGBA,
    COLLISION_GROUP,
    robot_actuators_xml,
    robot_assets_xml,
    robot_body_xml,
    robot_defaults_xml,
    robot_equality_xml,
    robot_sensors_xml,
    rpy_to_quat,
    standalone_robot_mjcf,
)
from envs.robot_visuals import BODY_CAP_RINGS, BODY_SLICES, MARK_BLACK, XTION, MarkBox, link_marks

__all__ = [
    "ACTUATED_JOINT_NAMES",
    "BODY_CAP_RINGS",
    "BODY_RGBA",
    "BODY_SLICES",
    "CAMERA_CV_FROM_SITE",
    "CAMERA_FOVY_DEG",
    "CAMERA_HEIGHT",
    "CAMERA_PITCH_DEG",
    "CAMERA_POS_IN_HEAD",
    "CAMERA_WIDTH",
    "COLLISION_GROUP",
    "COUPLED_JOINT",
    "DATA_PATH",
    "FSR_NAMES",
    "HAND_JOINTS",
    "HEAD_JOINTS",
    "JOINT_NAMES",
    "LEG_JOINT_KEYS",
    "MARK_BLACK",
    "SITE_NAMES",
    "XTION",
    "MarkBox",
    "NaoModelOptions",
    "build_pinocchio_model",
    "camera_intrinsics",
    "joint_efforts",
    "joint_group",
    "joint_limits",
    "joint_velocity_limits",
    "link_marks",
    "load_description",
    "nominal_posture",
    "robot_actuators_xml",
    "robot_assets_xml",
    "robot_body_xml",
    "robot_defaults_xml",
    "robot_equality_xml",
    "robot_sensors_xml",
    "rpy_to_quat",
    "standalone_robot_mjcf",
]


def build_pinocchio_model(options: NaoModelOptions | None = None) -> Any:
    """Builds the Pinocchio model of one Nao from the same generated MJCF.

    The root is a free flyer (configuration ``x y z qx qy qz qw`` then the 26 joints in
    ``JOINT_NAMES`` order); every MJCF site is a Pinocchio frame of the same name.

    Args:
        options: servo parameters (they do not change kinematics or inertia).

    Returns:
        A ``pinocchio.Model``.
    """
    import pinocchio as pin

    xml = standalone_robot_mjcf(options)
    fd, path = tempfile.mkstemp(suffix=".xml", prefix="nao_")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        return pin.buildModelFromMJCF(path)
    finally:
        os.unlink(path)


@functools.lru_cache(maxsize=1)
def nominal_posture() -> np.ndarray:
    """The nominal carrying posture: 26 joint angles in ``JOINT_NAMES`` order [rad].

    Legs crouched with the feet flat under the hips (knees 1.0 rad, CoM about 0.26 m high); both
    grasp sites on the table's handle line, ``PIVOT_AHEAD_OF_PELVIS`` in front of the torso and
    ``HAND_HALF_SPACING`` to either side, found by damped least squares on the MuJoCo model.
    """
    import mujoco

    from envs.geometry import HAND_HALF_SPACING, PIVOT_AHEAD_OF_PELVIS

    model = mujoco.MjModel.from_xml_string(standalone_robot_mjcf())
    data = mujoco.MjData(model)
    q = np.zeros(len(JOINT_NAMES))
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    for side in "LR":
        q[idx[f"{side}HipPitch"]] = -0.5
        q[idx[f"{side}KneePitch"]] = 1.0
        q[idx[f"{side}AnklePitch"]] = -0.5
    rest = {
        "LShoulderPitch": 0.9, "LShoulderRoll": 0.0, "LElbowYaw": -1.2, "LElbowRoll": -0.6,
        "LWristYaw": 0.0, "LHand": 0.5,
        "RShoulderPitch": 0.9, "RShoulderRoll": 0.0, "RElbowYaw": 1.2, "RElbowRoll": 0.6,
        "RWristYaw": 0.0, "RHand": 0.5,
    }  # fmt: skip
    for name, value in rest.items():
        q[idx[name]] = value
    q_rest = q.copy()
    lower, upper = joint_limits()
    hand_z = -0.02  # grasp height relative to the torso frame [m]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        arm = [n for n in JOINT_NAMES if n.startswith(side.upper()) and joint_group(n) == "arm"]
        cols = np.array([idx[n] for n in arm])
        target = np.array([PIVOT_AHEAD_OF_PELVIS, sign * HAND_HALF_SPACING, hand_z])
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_grasp")
        jacp = np.zeros((3, model.nv))
        for _ in range(200):
            data.qpos[:3] = 0.0
            data.qpos[3:7] = (1, 0, 0, 0)
            data.qpos[7:] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            err = target - data.site_xpos[site]
            if np.linalg.norm(err) < 1e-10:
                break
            mujoco.mj_jacSite(model, data, jacp, None, site)
            J = jacp[:, 6 + cols]
            reg = 1e-3 * (q_rest[cols] - q[cols])
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), err - J @ reg) + reg
            q[cols] = np.clip(q[cols] + dq, lower[cols] + 0.05, upper[cols] - 0.05)
    return q
