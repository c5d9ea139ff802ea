"""Small rigid-transform helpers shared by the perception and synchronisation stages.

Conventions: a homogeneous transform ``T_a_b`` (4 x 4) maps coordinates in frame ``b`` to frame
``a`` (the pose of ``b`` in ``a``). A planar pose is ``(x, y, yaw)`` [m, m, rad]. Camera frames
follow OpenCV (x right, y down, z forward); :data:`MUJOCO_FROM_OPENCV` converts to MuJoCo's camera
frame (x right, y up, looking along -z).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from baseline.perception.errors import PerceptionInputError
from envs.se2 import wrap_angle

MUJOCO_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
"""Pose of an OpenCV camera frame in the MuJoCo camera frame at the same place (4 x 4)."""


class Pose2D(NamedTuple):
    """A planar pose or displacement.

    Attributes:
        x: position along x [m].
        y: position along y [m].
        yaw: heading about the vertical axis [rad], wrapped to [-pi, pi).
    """

    x: float
    y: float
    yaw: float


class ChestVelocity(NamedTuple):
    """Desired horizontal chest velocity, in the chest frame (the truncated r_ch of Sec. 4.2).

    Attributes:
        vx: forward velocity [m/s].
        vy: leftward velocity [m/s].
        wz: yaw rate [rad/s].
    """

    vx: float
    vy: float
    wz: float

    def scaled(self, factor: float) -> ChestVelocity:
        """Return the velocity multiplied by ``factor``."""
        return ChestVelocity(self.vx * factor, self.vy * factor, self.wz * factor)


def check_transform(T: np.ndarray, name: str) -> np.ndarray:
    """Return ``T`` as a float (4, 4) array; raise if the shape is wrong or a value not finite."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise PerceptionInputError(f"{name} must be a 4x4 homogeneous transform, got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise PerceptionInputError(f"{name} contains NaN or infinite values")
    return T


def make_transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a 4 x 4 transform from a rotation (3, 3) and a translation (3,) [m]."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (uses the transpose of the rotation)."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def rot_z(yaw: float) -> np.ndarray:
    """Rotation (3, 3) about z by ``yaw`` [rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform_from_pose2d(pose: Pose2D | np.ndarray | tuple, z: float = 0.0) -> np.ndarray:
    """Lift a planar pose ``(x, y, yaw)`` to a 4 x 4 transform at height ``z`` [m]."""
    x, y, yaw = (float(v) for v in pose)
    return make_transform(rot_z(yaw), np.array([x, y, z]))


def pose2d_from_transform(T: np.ndarray) -> Pose2D:
    """Project a 4 x 4 transform onto the ground plane: ``(x, y, yaw of the x axis)``."""
    yaw = float(np.arctan2(T[1, 0], T[0, 0]))
    return Pose2D(float(T[0, 3]), float(T[1, 3]), wrap_angle(yaw))


def compose2d(a: Pose2D | tuple, b: Pose2D | tuple) -> Pose2D:
    """Planar composition ``a * b``."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return Pose2D(
        float(a[0] + c * b[0] - s * b[1]),
        float(a[1] + s * b[0] + c * b[1]),
        wrap_angle(a[2] + b[2]),
    )


def invert2d(a: Pose2D | tuple) -> Pose2D:
    """Planar inverse."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return Pose2D(float(-c * a[0] - s * a[1]), float(s * a[0] - c * a[1]), wrap_angle(-a[2]))


def log2d(a: Pose2D | tuple) -> np.ndarray:
    """Planar twist ``(vx, vy, wz)`` reaching ``a`` from the identity in unit time (SE(2) log)."""
    theta = wrap_angle(a[2])
    if abs(theta) < 1e-9:
        return np.array([a[0], a[1], theta])
    half = 0.5 * theta
    cot = half / np.tan(half)
    V_inv = np.array([[cot, half], [-half, cot]])
    v = V_inv @ np.array([a[0], a[1]])
    return np.array([v[0], v[1], theta])


def adjoint2d(a: Pose2D | tuple) -> np.ndarray:
    """Adjoint (3, 3) of a planar pose: maps twists in frame ``b`` to frame ``a`` for ``T_a_b``."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return np.array([[c, -s, a[1]], [s, c, -a[0]], [0.0, 0.0, 1.0]])


def slerp_rotation(Ra: np.ndarray, Rb: np.ndarray, alpha: float) -> np.ndarray:
    """Rotation ``alpha`` of the way from ``Ra`` to ``Rb`` along the geodesic."""
    R_rel = Ra.T @ Rb
    angle = float(np.arccos(min(max(0.5 * float(R_rel[0, 0] + R_rel[1, 1] + R_rel[2, 2] - 1.0), -1.0), 1.0)))
    if angle < 1e-12:
        return Ra.copy()
    w = np.array([R_rel[2, 1] - R_rel[1, 2], R_rel[0, 2] - R_rel[2, 0], R_rel[1, 0] - R_rel[0, 1]])
    norm = np.linalg.norm(w)
    if norm < 1e-9:
        # angle close to pi: axis from the symmetric part
        M = 0.5 * (R_rel + np.eye(3))
        axis = M[:, int(np.argmax(np.diag(M)))]
        axis = axis / np.linalg.norm(axis)
    else:
        axis = w / norm
    a = alpha * angle
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    R_step = np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)
    return Ra @ R_step


def midpoint(Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """Midpoint of two transforms (Eq. 8): mean translation, half-way rotation."""
    R = slerp_rotation(Ta[:3, :3], Tb[:3, :3], 0.5)
    return make_transform(R, 0.5 * (Ta[:3, 3] + Tb[:3, 3]))


def saturate_velocity(v: np.ndarray, v_max: float, w_max: float) -> ChestVelocity:
    """Scale the linear part of ``(vx, vy, wz)`` to ``v_max`` [m/s], clip ``wz`` to ``w_max``."""
    speed = float(np.hypot(v[0], v[1]))
    k = min(1.0, v_max / speed) if speed > 0 else 1.0
    return ChestVelocity(float(v[0] * k), float(v[1] * k), min(max(float(v[2]), -w_max), w_max))
