"""Velocity tasks of the whole-body QP on a Pinocchio free-flyer model.

A task is a pair ``(J, v)``: the Jacobian of a quantity with respect to the generalised velocity and the
velocity wanted for it, ``v = v_ref + gain * error``. Frame quantities live in the world-aligned frame
at the frame's origin (Pinocchio's ``LOCAL_WORLD_ALIGNED``): linear velocity of the origin, angular
velocity in world axes, and the orientation error is ``log3(R_ref R^T)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from baseline.errors import OptionsError

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TaskRows(NamedTuple):
    """Rows ``J qdot = v`` of one task."""

    J: np.ndarray
    v: np.ndarray


class Kinematics:
    """Pinocchio model and data with the quantities the tasks need, updated once per tick.

    Args:
        model: a ``pinocchio.Model`` with a free-flyer root.
    """

    def __init__(self, model: pin.Model) -> None:
        if model.joints[1].shortname() != "JointModelFreeFlyer":
            raise OptionsError("the whole-body model needs a free-flyer root joint")
        self.model = model
        self.data = model.createData()
        self.q = pin.neutral(model)
        self._frames: dict[str, int] = {}
        # Views of Pinocchio's buffers, filled in place by every update (read by the numba kernels
        # without a Python attribute access per tick): the joints' world Jacobians (6, nv), the CoM
        # Jacobian (3, nv) and the CoM (3,).
        self.joint_jacobians = self.data.J
        self.com_jacobian_view = self.data.Jcom
        self.com_view = self.data.com[0]

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of ``name``."""
        if name not in self._frames:
            if not self.model.existFrame(name):
                raise OptionsError(f"the robot model has no frame named {name!r}")
            self._frames[name] = self.model.getFrameId(name)
        return self._frames[name]

    def update(self, q: np.ndarray) -> None:
        """Compute kinematics, joint Jacobians and the CoM at configuration ``q`` (nq,)."""
        self.q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        # Uses the joint Jacobians above and also updates data.com[0].
        pin.jacobianCenterOfMass(self.model, self.data, False)

    def __deepcopy__(self, memo: dict) -> Kinematics:
        # The views above point into this object's Pinocchio data: a copy needs its own.
        new = Kinematics(self.model.copy())
        new.update(self.q.copy())
        memo[id(self)] = new
        return new

    def frame_views(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """Views of a frame's world position (3,) and rotation (3, 3), refreshed by :meth:`update`."""
        M = self.data.oMf[self.frame_id(frame)]
        return M.translation, M.rotation

    def frame_support(self, frame: str) -> np.ndarray:
        """Mask (nv,) of the velocity columns of the joints that move ``frame`` (its supports)."""
        mask = np.zeros(self.model.nv, dtype=np.bool_)
        for jid in self.model.supports[self.model.frames[self.frame_id(frame)].parentJoint]:
            if jid > 0:
                j = self.model.joints[jid]
                mask[j.idx_v : j.idx_v + j.nv] = True
        return mask

    def pose(self, frame: str) -> pin.SE3:
        """World pose of a frame (after :meth:`update`)."""
        return self.data.oMf[self.frame_id(frame)]

    def frame_jacobian(self, frame: str) -> np.ndarray:
        """6 x nv world-aligned Jacobian of a frame (linear rows first)."""
        return pin.getFrameJacobian(self.model, self.data, self.frame_id(frame), _LWA)

    @property
    def com(self) -> np.ndarray:
        """Centre of mass [m]."""
        return self.data.com[0]

    @property
    def com_jacobian(self) -> np.ndarray:
        """3 x nv Jacobian of the centre of mass."""
        return self.data.Jcom


def pose_error(current: pin.SE3, target: pin.SE3) -> np.ndarray:
    """World-aligned 6-D error ``(p_ref - p, log3(R_ref R^T))`` [m, rad]."""
    err = np.empty(6)
    err[:3] = target.translation - current.translation
    err[3:] = pin.log3(target.rotation @ current.rotation.T)
    return err


@dataclass(frozen=True)
class FrameTask:
    """Pose (or some of its rows) of one frame.

    Attributes:
        frame: frame name in the model (an MJCF site such as ``l_sole``).
        gain: error feedback gain [1/s].
        rows: which of the 6 rows (x, y, z, wx, wy, wz) the task keeps.
    """

    frame: str
    gain: float = 20.0
    rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def compute(self, kin: Kinematics, target: pin.SE3, twist: np.ndarray | None = None) -> TaskRows:
        """Task rows towards ``target`` with feed-forward ``twist`` (6,) [m/s, rad/s]."""
        J = kin.frame_jacobian(self.frame)
        v = self.gain * pose_error(kin.pose(self.frame), target)
        if twist is not None:
            v = v + twist
        idx = list(self.rows)
        return TaskRows(J[idx], v[idx])


@dataclass(frozen=True)
class ComTask:
    """Centre-of-mass position.

    Attributes:
        gain: error feedback gain [1/s].
    """

    gain: float = 20.0

    def compute(self, kin: Kinematics, target: np.ndarray, velocity: np.ndarray | None = None) -> TaskRows:
        """Task rows towards the CoM ``target`` (3,) with feed-forward ``velocity`` [m/s]."""
        v = self.gain * (np.asarray(target) - kin.com)
        if velocity is not None:
            v = v + velocity
        return TaskRows(kin.com_jacobian, v)


@dataclass(frozen=True)
class CouplingTask:
    """Equal velocities (and positions) of two joints: the Nao's single hip yaw-pitch motor.

    Attributes:
        joint_a: first joint name.
        joint_b: second joint name.
        gain: error feedback gain [1/s].
    """

    joint_a: str = "LHipYawPitch"
    joint_b: str = "RHipYawPitch"
    gain: float = 20.0

    def compute(self, kin: Kinematics) -> TaskRows:
        """One row ``qdot_a - qdot_b = -gain (q_a - q_b)``."""
        m = kin.model
        ja, jb = m.joints[m.getJointId(self.joint_a)], m.joints[m.getJointId(self.joint_b)]
        J = np.zeros((1, m.nv))
        J[0, ja.idx_v] = 1.0
        J[0, jb.idx_v] = -1.0
        err = kin.q[ja.idx_q] - kin.q[jb.idx_q]
        return TaskRows(J, np.array([-self.gain * err]))


@dataclass(frozen=True)
class PostureTask:
    """Joint positions towards a reference (a regulariser of the redundancy).

    Attributes:
        gain: error feedback gain [1/s].
    """

    gain: float = 5.0

    def compute(self, kin: Kinematics, q_ref: np.ndarray, mask: np.ndarray) -> TaskRows:
        """Rows for the joints where ``mask`` (nv - 6,) is true, towards ``q_ref`` (nq - 7,)."""
        nv = kin.model.nv
        idx = np.flatnonzero(mask)
        J = np.zeros((idx.size, nv))
        J[np.arange(idx.size), 6 + idx] = 1.0
        v = self.gain * (np.asarray(q_ref)[idx] - kin.q[7 + idx])
        return TaskRows(J, v)


def stack(tasks: list[tuple[TaskRows, float]]) -> TaskRows:
    """Stack weighted tasks into one least-squares block ``(w J, w v)``."""
    J = np.vstack([w * t.J for t, w in tasks])
    v = np.concatenate([w * t.v for t, w in tasks])
    return TaskRows(J, v)
