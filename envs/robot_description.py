"""The Nao H25 V5 parameter data: joint and sensor names, limits, servo options, head camera.

Everything here comes from ``assets/nao_h25_v50.json`` (numbers from the ros-naoqi URDF, see
``assets/ATTRIBUTION.md``) or is a fixed fact of the simulated robot (the head camera's mount and
intrinsics). ``envs.robot_mjcf`` turns it into an MJCF body tree; ``envs.robot`` is the public
entry point that re-exports it.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs.errors import ConfigError

DATA_PATH = Path(__file__).parent / "assets" / "nao_h25_v50.json"


@functools.lru_cache(maxsize=1)
def load_description() -> dict[str, Any]:
    """Loads the Nao parameter data (joints, links, frames, FSR frames).

    Returns:
        The parsed JSON document (cached; do not mutate).
    """
    with DATA_PATH.open() as f:
        return json.load(f)


JOINT_NAMES: tuple[str, ...] = tuple(j["name"] for j in load_description()["joints"])
"""The 26 joints, in the data's (and the model's) tree order."""
COUPLED_JOINT = "RHipYawPitch"
"""The joint that mirrors ``LHipYawPitch`` through an equality constraint (not actuated)."""
ACTUATED_JOINT_NAMES: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n != COUPLED_JOINT)
"""The 25 actuated joints: the action and encoder order of the environment."""
SITE_NAMES: tuple[str, ...] = (
    "torso_site",
    "imu",
    "l_sole",
    "r_sole",
    "l_grasp",
    "r_grasp",
    "head_camera",
    "gaze",
)
"""Named sites of every robot (prefixed in scenes, e.g. ``r1/l_sole``)."""
FSR_NAMES: tuple[str, ...] = (
    "LFsrFL",
    "LFsrFR",
    "LFsrRL",
    "LFsrRR",
    "RFsrFL",
    "RFsrFR",
    "RFsrRL",
    "RFsrRR",
)
"""Foot force sensors: left foot front-left, front-right, rear-left, rear-right, then the right."""

CAMERA_WIDTH = 320
"""Default head camera image width [px]."""
CAMERA_HEIGHT = 240
"""Default head camera image height [px]."""
CAMERA_FOVY_DEG = 45.0
"""Head camera vertical field of view [deg] (58 deg horizontal at 4:3)."""
CAMERA_PITCH_DEG = 10.0
"""Downward pitch of the head camera mount [deg], so the other robot and the floor are in view."""
CAMERA_POS_IN_HEAD = (0.045, 0.0, 0.14)
"""Position of the head camera's optical centre in the ``Head`` link frame [m]."""

LEG_JOINT_KEYS = ("Hip", "Knee", "Ankle")
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
HAND_JOINTS = ("LHand", "RHand")


@dataclass(frozen=True)
class NaoModelOptions:
    """Servo and contact parameters of the generated Nao.

    Attributes:
        leg_kp: position gain of the leg servos [N m/rad].
        arm_kp: position gain of the shoulder, elbow and wrist servos [N m/rad].
        head_kp: position gain of the head servos [N m/rad].
        hand_kp: position gain of the hand (gripper) servos [N m/rad].
        force_scale: servo torque limit as a multiple of the URDF effort [-]; the efforts are the
            motors' nominal torques, stall torque is several times higher (NOTES.md).
        leg_armature: reflected rotor inertia of the leg joints [kg m^2].
        arm_armature: reflected rotor inertia of the arm and head joints [kg m^2].
        hand_armature: reflected rotor inertia of the hand joints [kg m^2].
        leg_damping: viscous damping of the leg joints [N m s/rad].
        arm_damping: viscous damping of the arm, head and hand joints [N m s/rad].
        foot_friction: sliding friction coefficient of the feet [-].
        marking_strips: add the black tape strips that give the visual tracker texture.
        printed_details: add dark and light patches (visual only) like the real Nao's printed
            shell details on the torso, head, arms and camera, for more tracker features.
    """

    leg_kp: float = 120.0
    arm_kp: float = 25.0
    head_kp: float = 10.0
    hand_kp: float = 5.0
    force_scale: float = 2.0
    leg_armature: float = 0.01
    arm_armature: float = 0.005
    hand_armature: float = 0.002
    leg_damping: float = 0.3
    arm_damping: float = 0.1
    foot_friction: float = 1.0
    marking_strips: bool = True
    printed_details: bool = True

    def __post_init__(self) -> None:
        for name in (
            "leg_kp",
            "arm_kp",
            "head_kp",
            "hand_kp",
            "force_scale",
            "leg_armature",
            "arm_armature",
            "hand_armature",
            "foot_friction",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"NaoModelOptions.{name} must be a positive number, got {value!r}")
        for name in ("leg_damping", "arm_damping"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"NaoModelOptions.{name} must be >= 0, got {value!r}")


def joint_group(name: str) -> str:
    """Names the servo group of a joint.

    Args:
        name: joint name from ``JOINT_NAMES``.

    Returns:
        One of ``"leg"``, ``"head"``, ``"hand"``, ``"arm"``.
    """
    if name in HEAD_JOINTS:
        return "head"
    if name in HAND_JOINTS:
        return "hand"
    if any(key in name for key in LEG_JOINT_KEYS):
        return "leg"
    return "arm"


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Joint position limits of the 26 joints, in ``JOINT_NAMES`` order.

    Returns:
        ``(lower, upper)`` arrays [rad].
    """
    joints = load_description()["joints"]
    return (
        np.array([j["lower"] for j in joints], dtype=float),
        np.array([j["upper"] for j in joints], dtype=float),
    )


def joint_velocity_limits() -> np.ndarray:
    """Joint velocity limits of the 26 joints, in ``JOINT_NAMES`` order [rad/s]."""
    return np.array([j["velocity"] for j in load_description()["joints"]], dtype=float)


def joint_efforts() -> np.ndarray:
    """URDF efforts (nominal torques) of the 26 joints, in ``JOINT_NAMES`` order [N m]."""
    return np.array([j["effort"] for j in load_description()["joints"]], dtype=float)


def camera_intrinsics(width: int = CAMERA_WIDTH, height: int = CAMERA_HEIGHT) -> np.ndarray:
    """Pinhole intrinsics of the head camera (the calibration a real Nao's camera comes with).

    OpenCV convention: pixel ``(u, v)`` with integer coordinates at pixel centres, ``v`` down.

    Args:
        width: image width [px].
        height: image height [px].

    Returns:
        ``K`` (3 x 3) [px].
    """
    f = 0.5 * height / math.tan(math.radians(CAMERA_FOVY_DEG) / 2)
    return np.array([[f, 0.0, 0.5 * width - 0.5], [0.0, f, 0.5 * height - 0.5], [0.0, 0.0, 1.0]])


CAMERA_CV_FROM_SITE = np.diag([1.0, -1.0, -1.0])
"""Rotation from the OpenCV camera frame (x right, y down, z forward) to the ``head_camera`` site's
frame (MuJoCo's camera convention: x right, y up, looking along -z)."""
