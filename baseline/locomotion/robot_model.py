"""The controllers' view of the Nao model: servo gains, joint order, the carried load.

What the walking controller needs of the robot's model besides Pinocchio's: the servos' gains and
damping (for the compliance feed-forward), the 26 model joints from the 25 encoders (the two hip
yaw-pitch joints share one motor), and the table's share as point loads at the grasps.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from envs.robot import JOINT_NAMES, NaoModelOptions, joint_group

N_JOINTS = 26
COUPLED_INDEX = 8  # RHipYawPitch in JOINT_NAMES: not in the action (one motor with LHipYawPitch)
ACTUATED = np.array([i for i in range(N_JOINTS) if i != COUPLED_INDEX])
"""Model joint indices of the 25 actuated joints (the action and encoder order)."""


def servo_gains(options: NaoModelOptions) -> tuple[np.ndarray, np.ndarray]:
    """Position gains and joint damping (26,) of the servos, ``JOINT_NAMES`` order."""
    kp = {"leg": options.leg_kp, "arm": options.arm_kp, "head": options.head_kp,
          "hand": options.hand_kp}  # fmt: skip
    groups = [joint_group(n) for n in JOINT_NAMES]
    gains = np.array([kp[g] for g in groups])
    gains[COUPLED_INDEX] = 0.0  # driven through the coupling by LHipYawPitch's servo
    damping = np.array([options.leg_damping if g == "leg" else options.arm_damping for g in groups])
    return gains, damping


def with_hand_loads(model: pin.Model, mass_per_hand: float, frames=("l_grasp", "r_grasp")) -> pin.Model:
    """A copy of ``model`` carrying a point load at each grasp frame (a share of the table) [kg]."""
    loaded = model.copy()
    if mass_per_hand <= 0.0:
        return loaded
    for name in frames:
        frame = loaded.frames[loaded.getFrameId(name)]
        load = pin.Inertia.FromSphere(mass_per_hand, 0.01)
        loaded.inertias[frame.parentJoint] = loaded.inertias[frame.parentJoint] + frame.placement.act(load)
    return loaded


def joints_from_observation(joint_pos: np.ndarray) -> np.ndarray:
    """The 26 joint angles from the 25 encoders (RHipYawPitch mirrors LHipYawPitch)."""
    q = np.empty(N_JOINTS)
    q[ACTUATED] = np.asarray(joint_pos, dtype=float)
    q[COUPLED_INDEX] = q[2]
    return q
