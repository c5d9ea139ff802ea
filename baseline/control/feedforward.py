"""Servo-compliance compensation: expected joint torques turned into position-target offsets.

A position servo ``tau = kp (target - q) - d qdot`` with a soft ``kp`` sags by ``tau / kp`` under
load: a stance knee of the crouched Nao loses about a centimetre of foot placement per step. The
expected joint torques of the commanded motion come from the floating-base inverse dynamics
(Pinocchio's RNEA) with the contact wrenches that balance its base rows: the whole wrench on the
stance sole in single support, shared between the soles in double support by the planned load
split. The offset ``(tau + d qdot) / kp`` is added to the target so the servo lands on the command.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from baseline.errors import OptionsError

_LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class FeedforwardOptions:
    """Options of :class:`ComplianceCompensation`.

    Attributes:
        scale: share of the expected sag compensated [-].
        max_offset: bound of every offset [rad].
        dynamic: include velocities and accelerations (otherwise gravity only).
        ankles: compensate the ankles too. Off by default: the ankle torque is set by where the
            centre of pressure actually is, which the static model does not know.
        left_sole: sole frame names.
        right_sole: sole frame name.
    """

    scale: float = 1.0
    max_offset: float = 0.15
    dynamic: bool = True
    ankles: bool = False
    left_sole: str = "l_sole"
    right_sole: str = "r_sole"

    def __post_init__(self) -> None:
        if not 0.0 <= self.scale <= 2.0 or self.max_offset < 0.0:
            raise OptionsError("FeedforwardOptions needs scale in [0, 2] and max_offset >= 0")


class ComplianceCompensation:
    """Joint-target offsets that cancel the servos' load sag.

    Args:
        model: the robot's Pinocchio free-flyer model.
        kp: servo position gain per joint (nv - 6,) [N m/rad]; 0 for an unactuated joint whose
            torque is carried by ``coupled`` instead.
        damping: joint viscous damping (nv - 6,) [N m s/rad].
        coupled: ``(driven, driver)`` joint indices: the driver's servo also carries the driven
            joint's torque (the Nao's hip yaw-pitch pair).
        options: defaults to :class:`FeedforwardOptions`.
    """

    def __init__(
        self,
        model: pin.Model,
        kp: np.ndarray,
        damping: np.ndarray,
        coupled: tuple[int, int] | None = (8, 2),
        options: FeedforwardOptions | None = None,
    ) -> None:
        self.options = options if options is not None else FeedforwardOptions()
        self.model = model
        self.data = model.createData()
        nj = model.nv - 6
        self.kp = np.asarray(kp, dtype=float)
        self.damping = np.asarray(damping, dtype=float)
        if self.kp.shape != (nj,) or self.damping.shape != (nj,):
            raise OptionsError(f"kp and damping must have shape ({nj},)")
        self.coupled = coupled
        names = list(model.names)[2:]
        self._mask = np.array([self.options.ankles or "Ankle" not in n for n in names], dtype=float)
        self._feet = (model.getFrameId(self.options.left_sole), model.getFrameId(self.options.right_sole))

    def torques(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, left_share: float) -> np.ndarray:
        """Expected joint torques (nv - 6,) [N m] with ``left_share`` of the load on the left sole."""
        m, d = self.model, self.data
        if not self.options.dynamic:
            v = np.zeros(m.nv)
            a = np.zeros(m.nv)
        tau = pin.rnea(m, d, q, v, a)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = [pin.getFrameJacobian(m, d, f, _LOCAL) for f in self._feet]
        share = min(max(float(left_share), 0.0), 1.0)
        weights = (share, 1.0 - share)
        # Base rows: tau_base = sum J_i[:, :6]^T f_i. Weighted minimum-norm split of the wrenches.
        A = np.hstack([J[0][:, :6].T, J[1][:, :6].T])
        W = np.repeat(np.maximum(np.array(weights), 1e-4), 6)
        AW = A * W
        f = W * (A.T @ np.linalg.solve(AW @ A.T, tau[:6]))
        joint_tau = tau[6:] - J[0][:, 6:].T @ f[:6] - J[1][:, 6:].T @ f[6:]
        return joint_tau

    def offsets(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, left_share: float) -> np.ndarray:
        """Target offsets (nv - 6,) [rad] that cancel the expected sag."""
        tau = self.torques(q, v, a, left_share)
        if self.options.dynamic:
            tau = tau + self.damping * np.asarray(v)[6:]
        if self.coupled is not None:
            driven, driver = self.coupled
            tau[driver] += tau[driven]
            tau[driven] = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.where(self.kp > 0.0, tau / self.kp, 0.0)
        lim = self.options.max_offset
        return np.clip(self.options.scale * self._mask * off, -lim, lim)
