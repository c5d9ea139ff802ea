"""The whole-body QP of one robot (Eq. 16) with the Eq. 17 bounds, solved once per control tick.

Level 1 (locomotion): the CoM, both soles (6-D each) and the hip yaw-pitch coupling row. Level 2
(synchronisation): both hands (6-D, orientation rows weighted down: the Nao's arm has 5 joints), the
torso orientation (the paper's pelvis task: on the Nao the pelvis and the chest are the same rigid
body), the chest's planar velocity ``(vx, vy, wz) = a1 r_s + a2 r_v`` and, weighted far below, a
posture regulariser that keeps the redundant joints (head, wrists, hands, arms without a hand task)
at the nominal posture. The velocity is integrated into the commanded configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from baseline.control._kernels import pose_rows
from baseline.control.cascade import CascadeOptions, CascadeResult, TwoLevelQP
from baseline.control.limits import DamperOptions, VelocityDamper
from baseline.control.tasks import (
    ComTask,
    CouplingTask,
    FrameTask,
    Kinematics,
    PostureTask,
    TaskRows,
)
from baseline.errors import OptionsError

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class WbcOptions:
    """Options of :class:`WholeBodyController`.

    Attributes:
        dt: control period [s].
        com_gain: CoM error gain [1/s].
        foot_gain: sole pose error gain [1/s].
        hand_gain: hand pose error gain [1/s].
        torso_gain: torso orientation error gain [1/s].
        posture_gain: posture error gain [1/s].
        hand_weight: weight of the hand position rows.
        hand_orientation_weight: weight of the hand orientation rows.
        torso_weight: weight of the torso orientation rows.
        chest_weight: weight of the chest velocity rows.
        posture_weight: weight of the posture rows.
        velocity_scale: fraction of the data's joint velocity limits used as ``qdot^+``.
        damper: Eq. 17 options.
        cascade: QP options.
        left_sole: frame names of the tasks.
        right_sole: frame name.
        left_hand: frame name.
        right_hand: frame name.
        torso: frame name.
        passive_joints: joints left out of the QP (no task of Eq. 16 moves them): they follow the
            posture reference. Fewer variables make both dense QP levels cheaper.
    """

    dt: float = 0.01
    com_gain: float = 30.0
    foot_gain: float = 30.0
    hand_gain: float = 20.0
    torso_gain: float = 10.0
    posture_gain: float = 5.0
    hand_weight: float = 1.0
    hand_orientation_weight: float = 0.05
    torso_weight: float = 0.3
    chest_weight: float = 0.1
    posture_weight: float = 0.02
    velocity_scale: float = 0.8
    damper: DamperOptions = field(default_factory=DamperOptions)
    cascade: CascadeOptions = field(default_factory=CascadeOptions)
    left_sole: str = "l_sole"
    right_sole: str = "r_sole"
    left_hand: str = "l_grasp"
    right_hand: str = "r_grasp"
    torso: str = "torso_site"
    passive_joints: tuple[str, ...] = ("HeadYaw", "HeadPitch", "LHand", "RHand")

    def __post_init__(self) -> None:
        if not 0.0 < self.dt <= 0.1:
            raise OptionsError(f"WbcOptions.dt must be in (0, 0.1] s, got {self.dt}")
        if not 0.0 < self.velocity_scale <= 1.0:
            raise OptionsError(f"WbcOptions.velocity_scale must be in (0, 1], got {self.velocity_scale}")


@dataclass(frozen=True)
class WbcReference:
    """References of one tick, in the world (odometry) frame.

    Attributes:
        com: CoM position (3,) [m].
        com_vel: CoM velocity (3,) [m/s].
        left_sole: left sole pose.
        right_sole: right sole pose.
        left_sole_twist: left sole velocity (6,) [m/s, rad/s].
        right_sole_twist: right sole velocity (6,).
        torso_rotation: wanted torso orientation (3, 3).
        left_hand: left grasp pose, or ``None`` for no hand task (arms hold the posture).
        right_hand: right grasp pose, or ``None``.
        hand_twist: feed-forward velocity of both hands (6,) (the planned frame's motion).
        chest_velocity: ``(vx, vy, wz)`` of the torso [m/s, rad/s]: ``a1 r_s + a2 r_v`` plus the
            planned motion.
        posture: joint reference (26,) [rad].
    """

    com: np.ndarray
    com_vel: np.ndarray
    left_sole: pin.SE3
    right_sole: pin.SE3
    left_sole_twist: np.ndarray
    right_sole_twist: np.ndarray
    torso_rotation: np.ndarray
    left_hand: pin.SE3 | None
    right_hand: pin.SE3 | None
    hand_twist: np.ndarray
    chest_velocity: np.ndarray
    posture: np.ndarray


@dataclass(frozen=True)
class WbcResult:
    """One tick of the whole-body controller.

    Attributes:
        q: commanded configuration after the tick (nq,).
        qdot: generalised velocity (nv,).
        qp: the cascade's result (status, task errors, iterations).
    """

    q: np.ndarray
    qdot: np.ndarray
    qp: CascadeResult


class WholeBodyController:
    """Eq. 16 with Eq. 17 for one robot, on its Pinocchio model.

    Args:
        model: the robot's Pinocchio free-flyer model (``envs.robot.build_pinocchio_model``).
        velocity_limits: joint velocity limits (nv - 6,) [rad/s].
        options: controller options; defaults to :class:`WbcOptions`.
    """

    def __init__(
        self,
        model: pin.Model,
        velocity_limits: np.ndarray,
        options: WbcOptions | None = None,
    ) -> None:
        self.options = options if options is not None else WbcOptions()
        o = self.options
        self.kin = Kinematics(model)
        nj = model.nv - 6
        limits = np.asarray(velocity_limits, dtype=float)
        if limits.shape != (nj,):
            raise OptionsError(f"velocity_limits must have shape ({nj},), got {limits.shape}")
        self.damper = VelocityDamper(
            model.lowerPositionLimit[7:],
            model.upperPositionLimit[7:],
            o.velocity_scale * limits,
            o.damper,
        )
        names = list(model.names)[2:]
        unknown = [n for n in o.passive_joints if n not in names]
        if unknown:
            raise OptionsError(f"WbcOptions.passive_joints: unknown joints {unknown}")
        passive = np.array([n in o.passive_joints for n in names], dtype=bool)
        self._active = np.r_[np.arange(6), 6 + np.flatnonzero(~passive)]
        self._passive = 6 + np.flatnonzero(passive)
        self.qp = TwoLevelQP(self._active.size, o.cascade)
        self.com_task = ComTask(o.com_gain)
        self.feet = (FrameTask(o.left_sole, o.foot_gain), FrameTask(o.right_sole, o.foot_gain))
        self.hands = (FrameTask(o.left_hand, o.hand_gain), FrameTask(o.right_hand, o.hand_gain))
        self.torso_task = FrameTask(o.torso, o.torso_gain, rows=(3, 4, 5))
        self.chest_task = FrameTask(o.torso, 0.0, rows=(0, 1, 5))
        self.coupling = CouplingTask()
        self.posture_task = PostureTask(o.posture_gain)
        self._arm_mask = np.array(
            [("Shoulder" in n or "Elbow" in n) for n in list(model.names)[2:]], dtype=bool
        )
        self._lower = np.full(model.nv, -np.inf)
        self._upper = np.full(model.nv, np.inf)
        nv = model.nv
        self._J1 = np.zeros((16, nv))
        self._v1 = np.zeros(16)
        self._J2 = np.zeros((12 + 6 + nv, nv))
        self._v2 = np.zeros(12 + 6 + nv)
        fid = self.kin.frame_id
        self._fid_lf, self._fid_rf = fid(o.left_sole), fid(o.right_sole)
        self._fid_lh, self._fid_rh = fid(o.left_hand), fid(o.right_hand)
        self._fid_torso = fid(o.torso)
        ja = model.joints[model.getJointId(self.coupling.joint_a)]
        jb = model.joints[model.getJointId(self.coupling.joint_b)]
        self._hyp = np.array([ja.idx_v, jb.idx_v])
        self._hand_w = np.array([o.hand_weight] * 3 + [o.hand_orientation_weight] * 3)
        self._ones6 = np.ones(6)
        self._posture_idx_all = np.arange(nv - 6)
        self._posture_idx_hands = np.flatnonzero(~self._arm_mask)

    def levels(self, q: np.ndarray, ref: WbcReference) -> tuple[TaskRows, TaskRows]:
        """Build both levels' rows at the configuration ``q`` (runs the kinematics).

        The rows are those of the task classes (``ComTask``, ``FrameTask``, ``CouplingTask``,
        ``PostureTask``; a test checks they agree), written into preallocated arrays: this runs
        every 10 ms tick and Python overhead dominates it.
        """
        o = self.options
        kin = self.kin
        kin.update(q)
        model, data = kin.model, kin.data
        J1, v1 = self._J1, self._v1
        J1[0:3] = data.Jcom
        v1[0:3] = ref.com_vel + o.com_gain * (ref.com - data.com[0])
        for k, (fid, target, twist) in enumerate(
            (
                (self._fid_lf, ref.left_sole, ref.left_sole_twist),
                (self._fid_rf, ref.right_sole, ref.right_sole_twist),
            )
        ):
            r = 3 + 6 * k
            M = data.oMf[fid]
            pose_rows(
                pin.getFrameJacobian(model, data, fid, _LWA), M.translation, M.rotation,
                target.translation, target.rotation, np.asarray(twist, dtype=float),
                o.foot_gain, self._ones6, J1[r : r + 6], v1[r : r + 6],
            )  # fmt: skip
        J1[15, self._hyp] = (1.0, -1.0)
        v1[15] = -self.coupling.gain * (q[7 + self._hyp[0] - 6] - q[7 + self._hyp[1] - 6])
        J2, v2 = self._J2, self._v2
        row = 0
        hands = ref.left_hand is not None and ref.right_hand is not None
        if hands:
            twist = np.asarray(ref.hand_twist, dtype=float)
            for fid, target in ((self._fid_lh, ref.left_hand), (self._fid_rh, ref.right_hand)):
                M = data.oMf[fid]
                pose_rows(
                    pin.getFrameJacobian(model, data, fid, _LWA), M.translation, M.rotation,
                    target.translation, target.rotation, twist, o.hand_gain, self._hand_w,
                    J2[row : row + 6], v2[row : row + 6],
                )  # fmt: skip
                row += 6
        Jt = pin.getFrameJacobian(model, data, self._fid_torso, _LWA)
        rot_err = pin.log3(np.asarray(ref.torso_rotation) @ data.oMf[self._fid_torso].rotation.T)
        J2[row : row + 3] = o.torso_weight * Jt[3:]
        v2[row : row + 3] = o.torso_weight * o.torso_gain * rot_err
        row += 3
        J2[row : row + 3] = o.chest_weight * Jt[[0, 1, 5]]
        v2[row : row + 3] = o.chest_weight * np.asarray(ref.chest_velocity, dtype=float)
        row += 3
        # The posture regulariser holds the arms only when no hand task drives them.
        idx = self._posture_idx_hands if hands else self._posture_idx_all
        n = idx.size
        J2[row : row + n] = 0.0
        J2[row + np.arange(n), 6 + idx] = o.posture_weight
        v2[row : row + n] = o.posture_weight * o.posture_gain * (np.asarray(ref.posture)[idx] - q[7 + idx])
        row += n
        return TaskRows(J1, v1), TaskRows(J2[:row], v2[:row])

    def step(self, q: np.ndarray, ref: WbcReference, hand_task: bool = True) -> WbcResult:
        """Solve one tick at the commanded configuration ``q`` and integrate it over ``dt``.

        Args:
            q: commanded configuration (nq,): free flyer ``x y z qx qy qz qw`` then the joints.
            ref: the tick's references.
            hand_task: include the hand tasks (the Fig. 10 comparison switches them off).

        Returns:
            The new commanded configuration, the velocity and the QP's report.
        """
        if not hand_task:
            ref = _without_hands(ref)
        level1, level2 = self.levels(q, ref)
        bounds = self.damper.discrete_bounds(np.asarray(q)[7:], self.options.dt)
        self._lower[6:] = bounds.lower
        self._upper[6:] = bounds.upper
        a = self._active
        res = self.qp.solve(
            level1.J[:, a], level1.v, level2.J[:, a], level2.v, self._lower[a], self._upper[a]
        )
        qdot = np.zeros(self.kin.model.nv)
        qdot[a] = res.qdot
        p = self._passive
        o = self.options
        wanted = o.posture_gain * (np.asarray(ref.posture)[p - 6] - np.asarray(q)[p + 1])
        qdot[p] = np.clip(wanted, self._lower[p], self._upper[p])
        q_next = pin.integrate(self.kin.model, np.asarray(q, dtype=float), qdot * o.dt)
        return WbcResult(q_next, qdot, res)


def _without_hands(ref: WbcReference) -> WbcReference:
    from dataclasses import replace

    return replace(ref, left_hand=None, right_hand=None)
