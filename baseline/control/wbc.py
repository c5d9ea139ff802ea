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

from baseline.control import _kernels as _k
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


def _row_buffers(m1: int, m2: int, width: int) -> tuple[np.ndarray, ...]:
    """Preallocated ``(J1, v1, J2, v2, lower, upper)`` for the kernel, ``width`` columns wide."""
    return (
        np.zeros((m1, width)),
        np.zeros(m1),
        np.zeros((m2, width)),
        np.zeros(m2),
        np.zeros(width),
        np.zeros(width),
    )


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
    ) -> None:  # long: the task stack, task by task (Eq. 16-17)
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
        nv = model.nv
        fid = self.kin.frame_id
        frames = (o.left_sole, o.right_sole, o.left_hand, o.right_hand, o.torso)
        for name in frames:
            fid(name)  # unknown frame names fail here, with the name
        ja = model.joints[model.getJointId(self.coupling.joint_a)]
        jb = model.joints[model.getJointId(self.coupling.joint_b)]
        self._hyp = np.array([ja.idx_v, jb.idx_v], dtype=np.int64)
        self._posture_idx_all = np.arange(nv - 6, dtype=np.int64)
        self._posture_idx_hands = np.flatnonzero(~self._arm_mask).astype(np.int64)
        # Constant inputs of the row kernel, in the order of its slots.
        self._support = np.array([self.kin.frame_support(name) for name in frames])
        self._frame_views = tuple(v for name in frames for v in self.kin.frame_views(name))
        par = np.zeros(_k.N_PARAMS)
        par[_k.P_COM_GAIN], par[_k.P_FOOT_GAIN], par[_k.P_HAND_GAIN] = o.com_gain, o.foot_gain, o.hand_gain
        par[_k.P_TORSO_GAIN], par[_k.P_POSTURE_GAIN] = o.torso_gain, o.posture_gain
        par[_k.P_HAND_W], par[_k.P_HAND_OW] = o.hand_weight, o.hand_orientation_weight
        par[_k.P_TORSO_W], par[_k.P_CHEST_W] = o.torso_weight, o.chest_weight
        par[_k.P_POSTURE_W], par[_k.P_COUPLING_GAIN] = o.posture_weight, self.coupling.gain
        par[_k.P_RHO_I], par[_k.P_RHO_S], par[_k.P_DT] = o.damper.rho_i, o.damper.rho_s, o.dt
        self._par = par
        self._all_cols = np.arange(nv, dtype=np.int64)
        self._passive_qdot = np.zeros(self._passive.size)
        self._no_passive = np.zeros(0, dtype=np.int64)
        # Preallocated rows: full width for levels(), active columns for step().
        m2 = 12 + 6 + nv
        self._full = _k.RowBuffers(*_row_buffers(16, m2, nv), self._passive_qdot)
        self._act = _k.RowBuffers(*_row_buffers(16, m2, self._active.size), self._passive_qdot)
        self._layouts: dict[tuple[int, bool], _k.RowLayout] = {}
        self._dummy_p, self._dummy_R = np.zeros(3), np.asfortranarray(np.eye(3))  # layouts of pin.SE3

    def __deepcopy__(self, memo: dict) -> WholeBodyController:
        # The kernel reads Pinocchio's buffers through views: a copy is built anew on its own data
        # (its proxsuite QPs start cold), then put at the same configuration.
        limits = self.damper.qdot_max / self.options.velocity_scale
        new = WholeBodyController(self.kin.model.copy(), limits, self.options)
        new.kin.update(self.kin.q.copy())
        memo[id(self)] = new
        return new

    def _rows(
        self, q: np.ndarray, ref: WbcReference, hands: bool, cols: np.ndarray, out: tuple, passive
    ) -> int:
        """Run the kinematics at ``q`` and write both levels' rows on ``cols`` into ``out``."""
        kin = self.kin
        kin.update(q)
        if hands:
            lh, rh = ref.left_hand, ref.right_hand
            lh_p, lh_R, rh_p, rh_R = lh.translation, lh.rotation, rh.translation, rh.rotation
        else:
            lh_p = rh_p = self._dummy_p
            lh_R = rh_R = self._dummy_R
        lf, rf = ref.left_sole, ref.right_sole
        d = self.damper
        state = _k.RobotState(
            kin.q, kin.joint_jacobians, kin.com_jacobian_view, kin.com_view, self._frame_views
        )
        refs = _k.TaskReferences(
            _f64(ref.com), _f64(ref.com_vel), lf.translation, lf.rotation, _f64(ref.left_sole_twist),
            rf.translation, rf.rotation, _f64(ref.right_sole_twist), _f64(ref.torso_rotation), hands,
            lh_p, lh_R, rh_p, rh_R, _f64(ref.hand_twist), _f64(ref.chest_velocity), _f64(ref.posture),
        )  # fmt: skip
        key = (id(cols), hands)
        layout = self._layouts.get(key)
        if layout is None:  # one per (columns, hand tasks): built once
            posture_idx = self._posture_idx_hands if hands else self._posture_idx_all
            layout = _k.RowLayout(self._par, self._hyp, self._support, cols, posture_idx, d.q_min, d.q_max,
                                  d.qdot_max, passive)  # fmt: skip
            self._layouts[key] = layout
        return _k.build_rows(state, refs, layout, out)

    def levels(self, q: np.ndarray, ref: WbcReference) -> tuple[TaskRows, TaskRows]:
        """Build both levels' rows at the configuration ``q`` (runs the kinematics).

        The rows are those of the task classes (``ComTask``, ``FrameTask``, ``CouplingTask``,
        ``PostureTask``; a test checks they agree), written by one numba kernel into preallocated
        arrays (returned as views, overwritten by the next call): this runs every 10 ms tick and
        Python overhead dominates it.
        """
        hands = ref.left_hand is not None and ref.right_hand is not None
        J1, v1, J2, v2 = self._full[:4]
        m2 = self._rows(q, ref, hands, self._all_cols, self._full, self._no_passive)
        return TaskRows(J1, v1), TaskRows(J2[:m2], v2[:m2])

    def step(self, q: np.ndarray, ref: WbcReference, hand_task: bool = True) -> WbcResult:
        """Solve one tick at the commanded configuration ``q`` and integrate it over ``dt``.

        Args:
            q: commanded configuration (nq,): free flyer ``x y z qx qy qz qw`` then the joints.
            ref: the tick's references.
            hand_task: include the hand tasks (the Fig. 10 comparison switches them off).

        Returns:
            The new commanded configuration, the velocity and the QP's report.
        """
        hands = hand_task and ref.left_hand is not None and ref.right_hand is not None
        # Active columns only: the passive joints' velocities come out of the same kernel.
        J1, v1, J2, v2, lower, upper, _ = self._act
        m2 = self._rows(q, ref, hands, self._active, self._act, self._passive)
        res = self.qp.solve(J1, v1, J2[:m2], v2[:m2], lower, upper)
        model = self.kin.model
        qdot, step = _k.assemble_velocity(
            res.qdot, self._active, self._passive, self._passive_qdot, model.nv, self.options.dt
        )
        return WbcResult(pin.integrate(model, self.kin.q, step), qdot, res)


def _f64(x) -> np.ndarray:
    """``x`` as a float64 array (no copy when it already is one)."""
    return x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, dtype=np.float64)
