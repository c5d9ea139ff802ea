"""Floating-base estimation from what a Nao measures: encoders, IMU roll/pitch and the foot FSRs.

The support foot is assumed flat on the floor (z = 0) at an anchored planar pose. The torso's
orientation is the IMU's roll and pitch with the yaw that puts the support sole at its anchored yaw;
its position is what the leg kinematics put under the anchored sole. When the load moves to the
other foot (FSRs), that foot's current estimated pose becomes its anchor: this is leg odometry (it
drifts with slip, as on the robot). No simulator state is read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from baseline.errors import EstimationError, OptionsError
from baseline.locomotion.footsteps import LEFT, RIGHT

FSR_FRAMES = (
    ("LFsrFL", "LFsrFR", "LFsrRL", "LFsrRR"),
    ("RFsrFL", "RFsrFR", "RFsrRL", "RFsrRR"),
)
"""FSR frames of the Pinocchio model, in the observation's order (left foot, then right)."""


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


def planar_yaw(rotation: np.ndarray) -> float:
    """Heading of a rotation's x axis in the floor plane [rad]."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


@dataclass(frozen=True)
class EstimatorOptions:
    """Options of :class:`BaseEstimator`.

    Attributes:
        contact_threshold: FSR load above which a foot counts as in contact [N].
        switch_ratio: share of the total load the other foot needs to become the support [-].
        gyro_yaw: integrate the gyro for the torso yaw (the soles rock and slip in yaw, which
            the leg kinematics cannot see); otherwise the yaw that keeps the support sole at its
            anchored heading.
        dt: control period, for the gyro integration [s].
        left_sole: sole frame names.
        right_sole: sole frame name.
    """

    contact_threshold: float = 3.0
    switch_ratio: float = 0.7
    gyro_yaw: bool = True
    dt: float = 0.01
    left_sole: str = "l_sole"
    right_sole: str = "r_sole"

    def __post_init__(self) -> None:
        if self.contact_threshold <= 0.0 or not 0.5 <= self.switch_ratio < 1.0:
            raise OptionsError("EstimatorOptions needs contact_threshold > 0 and switch_ratio in [0.5, 1)")


@dataclass(frozen=True)
class BaseEstimate:
    """The estimated robot state in the odometry (world) frame.

    Attributes:
        q: configuration (nq,): free flyer ``x y z qx qy qz qw`` then the joints.
        support: the anchored foot, ``"left"`` or ``"right"``.
        contact: ``(left, right)`` FSR contact flags.
        com: estimated centre of mass (3,) [m].
        cop: centre of pressure from the FSRs (2,) [m] (the support sole's centre without load).
        load: ``(left, right)`` total FSR forces [N].
    """

    q: np.ndarray
    support: str
    contact: tuple[bool, bool]
    com: np.ndarray
    cop: np.ndarray
    load: tuple[float, float]

    @property
    def torso_planar(self) -> np.ndarray:
        """Odometry ``(x, y, yaw)`` of the torso [m, rad]."""
        quat = pin.Quaternion(self.q[6], self.q[3], self.q[4], self.q[5])
        return np.array([self.q[0], self.q[1], planar_yaw(quat.toRotationMatrix())])


class BaseEstimator:
    """Leg-odometry floating-base estimator.

    Args:
        model: the robot's Pinocchio free-flyer model.
        options: estimator options; defaults to :class:`EstimatorOptions`.
    """

    def __init__(self, model: pin.Model, options: EstimatorOptions | None = None) -> None:
        self.options = options if options is not None else EstimatorOptions()
        self.model = model
        self.data = model.createData()
        self._soles = (model.getFrameId(self.options.left_sole), model.getFrameId(self.options.right_sole))
        self._fsr = [[model.getFrameId(n) for n in names] for names in FSR_FRAMES]
        self._anchor = {LEFT: np.zeros(3), RIGHT: np.zeros(3)}
        self._support = LEFT

    def _local(self, joints: np.ndarray) -> None:
        q = pin.neutral(self.model)
        q[7:] = joints
        pin.framesForwardKinematics(self.model, self.data, q)
        pin.centerOfMass(self.model, self.data, q, False)

    def _base(self, roll: float, pitch: float, side: str) -> tuple[np.ndarray, np.ndarray]:
        sole = self.data.oMf[self._soles[0 if side == LEFT else 1]]
        tilt = rpy_matrix(roll, pitch, 0.0)
        anchor = self._anchor[side]
        yaw = self._yaw if self.options.gyro_yaw else anchor[2] - planar_yaw(tilt @ sole.rotation)
        rot = rpy_matrix(roll, pitch, yaw)
        pos = np.array([anchor[0], anchor[1], 0.0]) - rot @ sole.translation
        return rot, pos

    def reset(self, joints: np.ndarray, roll_pitch: np.ndarray, fsr: np.ndarray) -> BaseEstimate:
        """Start the odometry with the torso at ``(0, 0)``, heading 0, the lower sole on the floor.

        Args:
            joints: the 26 joint angles (``JOINT_NAMES`` order) [rad].
            roll_pitch: IMU torso roll and pitch [rad].
            fsr: the 8 FSR forces [N].
        """
        self._local(np.asarray(joints, dtype=float))
        tilt = rpy_matrix(float(roll_pitch[0]), float(roll_pitch[1]), 0.0)
        soles = [self.data.oMf[f] for f in self._soles]
        for side, s in zip((LEFT, RIGHT), soles, strict=True):
            p = tilt @ s.translation
            self._anchor[side] = np.array([p[0], p[1], planar_yaw(tilt @ s.rotation)])
        load = np.asarray(fsr, dtype=float)
        self._support = LEFT if load[:4].sum() >= load[4:].sum() else RIGHT
        self._yaw = 0.0
        return self.update(joints, roll_pitch, fsr)

    def update(
        self,
        joints: np.ndarray,
        roll_pitch: np.ndarray,
        fsr: np.ndarray,
        gyro: np.ndarray | None = None,
    ) -> BaseEstimate:
        """Estimate the floating base from one tick's measurements.

        Args:
            joints: the 26 joint angles [rad].
            roll_pitch: IMU torso roll and pitch [rad].
            fsr: the 8 FSR forces [N].
            gyro: torso angular velocity in the IMU (torso) frame [rad/s]; integrated for the yaw.

        Raises:
            EstimationError: on non-finite measurements.
        """
        joints = np.asarray(joints, dtype=float)
        fsr = np.asarray(fsr, dtype=float)
        if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(fsr)) and np.all(np.isfinite(roll_pitch))):
            raise EstimationError("non-finite encoder, IMU or FSR measurement")
        roll, pitch = float(roll_pitch[0]), float(roll_pitch[1])
        if gyro is not None and self.options.gyro_yaw:
            rate = rpy_matrix(roll, pitch, self._yaw) @ np.asarray(gyro, dtype=float)
            self._yaw += self.options.dt * float(rate[2])
        self._local(joints)
        load = (float(fsr[:4].sum()), float(fsr[4:].sum()))
        total = load[0] + load[1]
        other = RIGHT if self._support == LEFT else LEFT
        other_load = load[1] if other == RIGHT else load[0]
        if total > self.options.contact_threshold and other_load > self.options.switch_ratio * total:
            # Hand the anchor over to the newly loaded foot at its current estimated pose.
            rot, pos = self._base(roll, pitch, self._support)
            sole = self.data.oMf[self._soles[0 if other == LEFT else 1]]
            p = pos + rot @ sole.translation
            self._anchor[other] = np.array([p[0], p[1], planar_yaw(rot @ sole.rotation)])
            self._support = other
        rot, pos = self._base(roll, pitch, self._support)
        q = np.empty(self.model.nq)
        q[:3] = pos
        q[3:7] = pin.Quaternion(rot).coeffs()
        q[7:] = joints
        com = pos + rot @ self.data.com[0]
        cop = self._cop(rot, pos, fsr)
        thr = self.options.contact_threshold
        return BaseEstimate(q, self._support, (load[0] > thr, load[1] > thr), com, cop, load)

    def _cop(self, rot: np.ndarray, pos: np.ndarray, fsr: np.ndarray) -> np.ndarray:
        frames = self._fsr[0] + self._fsr[1]
        total = float(fsr.sum())
        if total < self.options.contact_threshold:
            sole = self.data.oMf[self._soles[0 if self._support == LEFT else 1]]
            return (pos + rot @ sole.translation)[:2]
        pts = np.array([self.data.oMf[f].translation for f in frames])
        world = pos + pts @ rot.T
        return (fsr @ world[:, :2]) / total
