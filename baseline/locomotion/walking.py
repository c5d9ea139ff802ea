"""``WalkingController``: one robot's observations and references in, its 25 joint targets out.

Per 10 ms tick: estimate the floating base (encoders, IMU roll/pitch and gyro yaw, FSRs; never
simulator state), read the gait timeline (footsteps, swing feet, ZMP reference), step the ZMP preview
controller for the CoM, hold the hands in the planned walking frame (Sec. 4.1), solve the two-level
whole-body QP (Eq. 16-17) on the commanded configuration and integrate it into joint targets.

What makes the env's soft, under-damped servos walk (measured with ``benchmarks.walking``):
    * compliance feed-forward: the expected joint torques (RNEA with the planned contact split)
      divided by the servo gains are added to the targets, so the joints land where the QP wants
      them (without it a stance hip sags ~16 mrad and the robot falls within a few steps);
    * velocity damping through the targets (``velocity_damping``): the leg servos ring at ~17 Hz
      with a damping ratio of 0.14, which makes the feet chatter, slip and spin;
    * closing the pose on the leg odometry: after the plan, the remaining estimated error is
      walked off (``command_from_odometry``).
The IMU balance feedback of :class:`BalanceOptions` (tilt and rate into the stance ankles, CoM
offset) is available but off by default: with gyro-rate terms it made the feet vibrate and no gain
tried improved the walks above. The joint PID of Sec. 6.1 is an option (``pid``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from baseline.control.feedforward import ComplianceCompensation, FeedforwardOptions
from baseline.control.hands import HandStabilizer, mid_feet_frame
from baseline.control.pid import JointPid, PidOptions
from baseline.control.tasks import Kinematics
from baseline.control.wbc import WbcOptions, WbcReference, WbcResult, WholeBodyController
from baseline.errors import OptionsError, TrajectoryError
from baseline.locomotion.estimation import BaseEstimate, BaseEstimator, EstimatorOptions
from baseline.locomotion.footsteps import (
    LEFT,
    RIGHT,
    FootstepOptions,
    FootstepPlan,
    FootstepPlanner,
)
from baseline.locomotion.gait import GaitOptions, GaitState, GaitTimeline
from baseline.locomotion.preview import PreviewOptions, ZmpPreviewController
from baseline.locomotion.robot_model import (
    ACTUATED,
    COUPLED_INDEX,
    N_JOINTS,
    joints_from_observation,
    servo_gains,
)
from envs.robot import JOINT_NAMES, NaoModelOptions, joint_group
from envs.se2 import wrap_angles

_IDX = {"LHipRoll": 3, "LAnklePitch": 6, "LAnkleRoll": 7, "RHipRoll": 9, "RAnklePitch": 12,
        "RAnkleRoll": 13}  # fmt: skip


@dataclass(frozen=True)
class BalanceOptions:
    """IMU balance feedback added to the stance leg's joint targets (off by default).

    The torso's measured roll/pitch (wanted: upright) and rate feed the stance ankles: a forward
    lean lifts the toes' target (moves the centre of pressure forward), a lean to one side rolls
    the ankle against it; hip roll helps laterally. Measured: the gyro-rate terms excite a foot
    vibration on this model, and the CoM offset terms made the sagittal motion unstable; see the
    module notes for what the default walking relies on instead.

    Attributes:
        ankle_pitch_gain: ankle pitch offset per rad of torso pitch [-].
        ankle_roll_gain: ankle roll offset per rad of torso roll [-].
        ankle_pitch_damping: ankle pitch offset per rad/s of pitch rate [s].
        ankle_roll_damping: ankle roll offset per rad/s of roll rate [s].
        hip_roll_gain: hip roll offset per rad of torso roll [-].
        com_gain: share of the estimated CoM error (estimate minus command) taken off the CoM
            reference, per tick [-]: the commanded body moves against the measured deviation.
        com_damping: CoM reference offset per m/s of estimated CoM velocity error [s].
        com_offset_limit: bound of the horizontal CoM reference offset [m].
        max_offset: bound of every joint feedback offset [rad].
    """

    ankle_pitch_gain: float = 1.0
    ankle_roll_gain: float = 1.0
    ankle_pitch_damping: float = 0.05
    ankle_roll_damping: float = 0.05
    hip_roll_gain: float = 0.0
    com_gain: float = 0.0
    com_damping: float = 0.0
    com_offset_limit: float = 0.03
    max_offset: float = 0.15

    def __post_init__(self) -> None:
        if self.max_offset < 0.0:
            raise OptionsError(f"BalanceOptions.max_offset must be >= 0, got {self.max_offset}")


@dataclass(frozen=True)
class WalkingOptions:
    """Options of :class:`WalkingController`.

    Attributes:
        dt: control period [s].
        footsteps: footstep planner options (step time, limits).
        gait: swing height, ZMP placement.
        preview_horizon_steps: preview horizon in steps (the paper: 2).
        preview_r: jerk weight of the preview controller.
        wbc: whole-body QP options.
        estimator: floating-base estimator options.
        balance: IMU / CoM balance feedback, or ``None`` (the default: with damped servos the
            compliance compensation walks better without it; see the module notes).
        velocity_damping: leg joint-velocity error fed into the position targets [s], i.e. added
            servo damping ``kp * velocity_damping``. The env's leg servos (kp 120, armature 0.01,
            damping 0.3) ring at about 17 Hz with a damping ratio of 0.14 and the feet chatter
            on the floor; 0.015 s adds 1.8 N m s/rad, near critical damping. 0 disables it.
        arm_velocity_damping: the same for the arm joints (shoulders, elbows, wrists) [s].
        hand_task: hold the hands in the planned walking frame (Sec. 4.1); off, the arms hold the
            posture and follow the torso.
        hand_feedback: share of the measured hand deviation fed back into the hand targets [-]:
            the whole robot rocks on its soles (servo and contact compliance), which the commanded
            kinematics cannot see; the deviation is measured relative to the support sole from the
            encoders and the IMU (no drift of the odometry frame enters it). 0 by default: with the
            hands welded to the table (a closed chain through the other robot) it destabilises the
            pair; 1 suits a robot whose hands are free (``benchmarks.hands``).
        hand_feedback_time: time constant of the low-pass filter on that deviation [s].
        hand_feedback_lead: phase lead on the deviation (predicted that far ahead from its rate)
            against the arm servos' delay [s].
        hand_feedback_highpass: if > 0, measure the deviation in the odometry frame (the hands
            then also ignore where each foot really landed) and remove its slow part, the
            odometry-to-plan drift, with this time constant [s]; 0: relative to the support sole.
            The values a free robot uses and why are in docs/decisions.md.
        pid: joint PID options (Sec. 6.1), or ``None`` for none.
        pid_legs: apply the PID to the legs too (otherwise arms only).
        compliance: servo-sag compensation from the expected joint torques, or ``None``.
        servo: the servo gains the compensation assumes (the robot's spec, not simulator state).
        alpha: ``(a1, a2)`` mix of the reflection and the visual chest velocities, a1 + a2 = 1.
        delay_start: a trajectory handed over while standing starts when the first step does
            (``footsteps.initial_wait`` later), and later trajectories keep that delay. Without it
            the first steps catch up the wait's worth of motion (6 cm diagonal steps at the
            planner's 5 cm/s, which the pair does not survive), and every replacement jumps.
        table_yaw_share: share of the commanded table's relative yaw by which the hands turn
            about their pivot, when ``set_trajectory`` gets the table path [-].
        hands_follow_pelvis: with the hand task, hold the hands in the walking frame sideways only
            (the gait's sway, Sec. 4.1); along the walking direction they follow the commanded
            pelvis, as without the hand task.
    """

    dt: float = 0.01
    footsteps: FootstepOptions = field(default_factory=FootstepOptions)
    gait: GaitOptions = field(default_factory=GaitOptions)
    preview_horizon_steps: float = 2.0
    preview_r: float = 1e-7
    wbc: WbcOptions = field(default_factory=WbcOptions)
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    balance: BalanceOptions | None = None
    velocity_damping: float = 0.015
    arm_velocity_damping: float = 0.0
    hand_task: bool = True
    hand_feedback: float = 0.0
    hand_feedback_time: float = 0.03
    hand_feedback_lead: float = 0.05
    hand_feedback_highpass: float = 2.0
    pid: PidOptions | None = None
    pid_legs: bool = False
    compliance: FeedforwardOptions | None = field(default_factory=FeedforwardOptions)
    servo: NaoModelOptions = field(default_factory=NaoModelOptions)
    alpha: tuple[float, float] = (0.5, 0.5)
    delay_start: bool = True
    table_yaw_share: float = 1.0
    hands_follow_pelvis: bool = False

    def __post_init__(self) -> None:
        if abs(self.wbc.dt - self.dt) > 1e-12:
            raise OptionsError(f"WalkingOptions.dt {self.dt} differs from wbc.dt {self.wbc.dt}")
        a1, a2 = self.alpha
        if a1 < 0 or a2 < 0 or abs(a1 + a2 - 1.0) > 1e-9:
            raise OptionsError(f"WalkingOptions.alpha must be >= 0 and sum to 1, got {self.alpha}")


@dataclass(frozen=True)
class WalkingStep:
    """One tick of the walking controller.

    Attributes:
        action: the 25 joint targets [rad] (``ACTUATED_JOINT_NAMES`` order).
        estimate: the floating-base estimate of this tick.
        gait: the planned gait at this tick.
        wbc: the whole-body QP's result.
        com_ref: CoM reference (3,) [m].
        support_agrees: whether the FSR contacts agree with the planned support.
        time: controller time [s].
    """

    action: np.ndarray
    estimate: BaseEstimate
    gait: GaitState
    wbc: WbcResult
    com_ref: np.ndarray
    support_agrees: bool
    time: float


def _sole_se3(sole: np.ndarray) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, float(sole[3])), np.asarray(sole[:3], dtype=float))


def _interp_poses(times: np.ndarray, poses: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Poses ``(x, y, yaw)`` interpolated at ``at`` (held at the ends)."""
    yaw = np.unwrap(poses[:, 2])
    return np.column_stack([np.interp(at, times, poses[:, i]) for i in (0, 1)] + [np.interp(at, times, yaw)])


def _twist(a: np.ndarray, b: np.ndarray, dt: float) -> np.ndarray:
    v = np.zeros(6)
    v[:3] = (b[:3] - a[:3]) / dt
    v[5] = (b[3] - a[3]) / dt
    return v


class WalkingController:
    """Walking and whole-body control of one Nao.

    Args:
        model: the robot's Pinocchio model; built from ``envs.robot`` by default.
        options: controller options; defaults to :class:`WalkingOptions`.
        velocity_limits: joint velocity limits (26,) [rad/s]; the model data's by default.
    """

    def __init__(
        self,
        model: pin.Model | None = None,
        options: WalkingOptions | None = None,
        velocity_limits: np.ndarray | None = None,
    ) -> None:
        from envs import robot

        self.options = options if options is not None else WalkingOptions()
        self.model = model if model is not None else robot.build_pinocchio_model()
        limits = robot.joint_velocity_limits() if velocity_limits is None else velocity_limits
        self.wbc = WholeBodyController(self.model, limits, self.options.wbc)
        self.estimator = BaseEstimator(self.model, self.options.estimator)
        self.planner = FootstepPlanner(self.options.footsteps)
        self._pid: JointPid | None = None
        if self.options.pid is not None:
            mask = np.ones(N_JOINTS - 1, dtype=bool)
            if not self.options.pid_legs:
                mask[1:13] = False  # legs are action indices 2..12 (after the two head joints)
                mask[:2] = True
            self._pid = JointPid(N_JOINTS - 1, self.options.pid, mask)
        self._compliance: ComplianceCompensation | None = None
        if self.options.compliance is not None:
            kp, damping = servo_gains(self.options.servo)
            self._compliance = ComplianceCompensation(
                self.model, kp, damping, (COUPLED_INDEX, 2), self.options.compliance
            )
        self._qdot_prev = np.zeros(self.model.nv)
        self._measured = Kinematics(self.model)
        groups = [joint_group(n) for n in np.array(JOINT_NAMES)[ACTUATED]]
        self._leg_mask = np.array([g == "leg" for g in groups], dtype=float)
        self._arm_mask = np.array([g == "arm" for g in groups], dtype=float)
        self._hand_dev = np.zeros((2, 3))
        self._hand_dc = np.zeros((2, 3))
        self._hand_dc_init = False
        self.time = 0.0
        self._tick = 0

    # ------------------------------------------------------------------ references
    def reset(self, obs: dict) -> BaseEstimate:
        """Start from the robot's current measurements, standing, odometry at the torso.

        Args:
            obs: the robot's observation (``joint_pos``, ``torso_rp``, ``fsr`` are used).
        """
        joints = joints_from_observation(obs["joint_pos"])
        est = self.estimator.reset(joints, obs["torso_rp"], obs["fsr"])
        self.q_cmd = est.q.copy()
        # The commanded model starts upright: the IK works on the intended configuration.
        self.q_cmd[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0, 0, est.torso_planar[2])).coeffs()
        self.wbc.kin.update(self.q_cmd)
        kin = self.wbc.kin
        floor = min(
            kin.pose(self.options.wbc.left_sole).translation[2],
            kin.pose(self.options.wbc.right_sole).translation[2],
        )
        self.q_cmd[2] -= floor  # soles on the floor, z = 0
        kin.update(self.q_cmd)
        self.posture = joints.copy()
        self.com_height = float(kin.com[2])
        self.time = 0.0
        self._tick = 0
        lf = kin.pose(self.options.wbc.left_sole)
        rf = kin.pose(self.options.wbc.right_sole)
        self._initial_feet = (
            np.array([*lf.translation[:2], pin.rpy.matrixToRpy(lf.rotation)[2]]),
            np.array([*rf.translation[:2], pin.rpy.matrixToRpy(rf.rotation)[2]]),
        )
        self.preview = ZmpPreviewController(
            PreviewOptions(
                dt=self.options.dt,
                com_height=self.com_height,
                step_time=self.options.footsteps.step_time,
                horizon_steps=self.options.preview_horizon_steps,
                r=self.options.preview_r,
            )
        )
        self.preview.reset(kin.com[:2])
        self._com_ref = kin.com.copy()
        torso = est.torso_planar
        self.set_trajectory(np.array([0.0]), torso[None, :], stand=True)
        sole_l = np.array([*self._initial_feet[0][:2], 0.0, self._initial_feet[0][2]])
        sole_r = np.array([*self._initial_feet[1][:2], 0.0, self._initial_feet[1][2]])
        frame0 = mid_feet_frame(sole_l, sole_r)
        d0 = self.q_cmd[:2] - frame0.translation[:2]
        self._pelvis_ahead0 = float(frame0.rotation[0, 0] * d0[0] + frame0.rotation[1, 0] * d0[1])
        self.hands = HandStabilizer(
            frame0,
            kin.pose(self.options.wbc.left_hand).copy(),
            kin.pose(self.options.wbc.right_hand).copy(),
        )
        if self._pid is not None:
            self._pid.reset()
        self._hand_dev = np.zeros((2, 3))
        self._hand_dc = np.zeros((2, 3))
        self._hand_dc_init = False
        self._com_err: np.ndarray | None = None
        self._com_err_rate = np.zeros(2)
        self._last_estimate = est
        return est

    def set_trajectory(
        self,
        times: np.ndarray,
        poses: np.ndarray,
        stand: bool = False,
        table: np.ndarray | None = None,
        lead: str | None = None,
    ) -> FootstepPlan:
        """Follow a timed pelvis trajectory in the odometry frame, starting now.

        While walking, the footprints being stepped to and the next ``keep_steps`` are kept
        (Sec. 5.2); standing, the first step starts ``footsteps.initial_wait`` from now.

        Args:
            times: sample times (N,) [s]; ``times[0]`` is now.
            poses: pelvis ``(x, y, yaw)`` samples (N, 3) [m, m, rad].
            stand: ignore the trajectory and stand on the initial feet (used by :meth:`reset`).
            table: the commanded table-centre poses ``(x, y, yaw)`` (N, 3) in the same frame, or
                ``None`` (the table keeps its pose relative to the robot). The table's yaw relative
                to the pelvis (the planner's ``rel_ob`` / ``rel_r2``) turns the hands about their
                midpoint (the pivot), so that they follow the table rather than the robot's path.
                The Nao's 5-joint arms reach that yaw only by trading hand roll and pitch, which
                tilts the welded table, so ``None`` (hands in the walking frame, the compliant
                chain following) is the default; an option for stiffer arms (docs/decisions.md).
            lead: the foot that steps first when the robot starts walking (``"left"`` or
                ``"right"``; by default the side it first moves or turns to). Ignored while walking:
                the kept footprints set the alternation.

        Returns:
            The new footstep plan.
        """
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size == 0:
            raise TrajectoryError(f"times must be a non-empty 1-D array, got shape {times.shape}")
        poses = np.asarray(poses, dtype=float)
        if stand:
            left, right = self._initial_feet
            plan = self.planner.stand(left, right, self.time)
            self._delay = 0.0
            self._executed = None
        else:
            rel = self._table_yaw(poses, table)
            walking = self.time < self.plan.end_time
            # A trajectory still being executed (stepping, or standing through a pivot) is spliced.
            active = self._executing()
            if not active:
                self._delay = self.options.footsteps.initial_wait if self.options.delay_start else 0.0
            # A hold (a stop) applies at once: executing the old path first would walk past it.
            dev = np.abs(poses - poses[-1])
            dev[:, 2] = np.abs(wrap_angles(dev[:, 2]))
            delay = 0.0 if float(dev.max()) < 1e-6 else self._delay
            absolute = np.concatenate([[self.time], times - times[0] + self.time + delay])
            poses = np.concatenate([poses[:1], poses])
            rel = np.concatenate([rel[:1], rel])
            if active and delay > 0.0 and self._executed is not None:
                # What is being executed until the new trajectory's first sample comes due.
                at, old_poses, old_rel = self._executed
                head = self.time + np.arange(0.0, delay, 0.05)
                absolute = np.concatenate([head, absolute[1:]])
                poses = np.concatenate([_interp_poses(at, old_poses, head), poses[1:]])
                rel = np.concatenate([np.interp(head, at, old_rel), rel[1:]])
            keep = np.concatenate([[True], np.diff(absolute) > 1e-9])
            absolute, poses, rel = absolute[keep], poses[keep], rel[keep]
            if walking:
                plan = self.planner.replan(self.plan, absolute, poses, self.time)
            else:
                plan = self.planner.plan(absolute, poses, initial=self._current_feet(), lead=lead)
            self._executed = (absolute, poses, rel)
        self.plan = plan
        self.timeline = GaitTimeline(plan, self.options.gait)
        self._relative_yaw = None if stand or table is None else (self._executed[0], self._executed[2])
        dt = self.options.dt
        count = int(np.ceil((self.timeline.end_time - self.time) / dt)) + self.preview.options.horizon + 2
        self._zmp_t0 = self._tick
        self._zmp = self.timeline.zmp_reference(self.time, count, dt)
        return plan

    @staticmethod
    def _table_yaw(poses: np.ndarray, table: np.ndarray | None) -> np.ndarray:
        """Table yaw relative to the pelvis (N,), the nominal 0 or pi removed; zeros without a table."""
        if table is None:
            return np.zeros(len(poses))
        table = np.asarray(table, dtype=float)
        if table.shape != poses.shape:
            raise TrajectoryError(f"table poses {table.shape} must match the pelvis poses {poses.shape}")
        rel = np.asarray(wrap_angles(table[:, 2] - poses[:, 2]), dtype=float)
        nominal = np.pi if abs(float(rel[0])) > 0.5 * np.pi else 0.0
        return np.asarray(wrap_angles(rel - nominal), dtype=float)

    def _pelvis_ahead(self, frame: pin.SE3) -> pin.SE3:
        """The commanded pelvis's offset along ``frame``'s heading beyond its start value, as a shift."""
        d = self.q_cmd[:2] - frame.translation[:2]
        ahead = float(frame.rotation[0, 0] * d[0] + frame.rotation[1, 0] * d[1]) - self._pelvis_ahead0
        return pin.SE3(np.eye(3), np.array([ahead, 0.0, 0.0]))

    def _hand_frame(self, frame: pin.SE3, t: float) -> pin.SE3:
        """The walking frame turned about the hands' pivot by the table's relative yaw at ``t``."""
        if self._relative_yaw is None:
            return frame
        at, rel = self._relative_yaw
        yaw = self.options.table_yaw_share * float(np.interp(t, at, rel))
        if abs(yaw) < 1e-9:
            return frame
        pivot = self.hands.pivot
        turn = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, yaw), np.zeros(3))
        shift = pin.SE3(np.eye(3), np.array([pivot[0], pivot[1], 0.0]))
        return frame * shift * turn * shift.inverse()

    @property
    def last_estimate(self) -> BaseEstimate:
        """The floating-base estimate of the last tick (of :meth:`reset` before the first)."""
        return self._last_estimate

    def command_from_odometry(self, pose: np.ndarray, estimate: BaseEstimate) -> np.ndarray:
        """Map an odometry-frame pose ``(x, y, yaw)`` into the commanded (planning) frame.

        The commanded configuration is integrated open loop; the estimate says where the robot
        really is (up to odometry drift). The planar transform between the two torso poses moves a
        goal given in odometry into the frame in which footprints are planned.
        """
        return self.commands_from_odometry(np.asarray(pose, dtype=float)[None, :], estimate)[0]

    def commands_from_odometry(self, poses: np.ndarray, estimate: BaseEstimate) -> np.ndarray:
        """:meth:`command_from_odometry` of every row of ``poses`` (N, 3), at once."""
        cmd = self.commanded_torso()
        est = estimate.torso_planar
        dyaw = cmd[2] - est[2]
        c, s = np.cos(dyaw), np.sin(dyaw)
        poses = np.asarray(poses, dtype=float)
        d0, d1 = poses[:, 0] - est[0], poses[:, 1] - est[1]
        return np.stack([cmd[0] + c * d0 - s * d1, cmd[1] + s * d0 + c * d1, poses[:, 2] + dyaw], axis=1)

    def commanded_torso(self) -> np.ndarray:
        """Planar ``(x, y, yaw)`` of the commanded torso (planning frame)."""
        quat = pin.Quaternion(self.q_cmd[6], *self.q_cmd[3:6])
        return np.array([self.q_cmd[0], self.q_cmd[1], pin.rpy.matrixToRpy(quat.toRotationMatrix())[2]])

    def _executing(self) -> bool:
        """Whether a trajectory is being executed: stepping, or standing through a pivot."""
        stepping = self.time < self.plan.end_time
        return stepping or (self._executed is not None and self.time < self._executed[0][-1])

    def handover(self) -> tuple[float, bool]:
        """When a (moving) trajectory handed over now takes effect.

        Returns:
            ``(delay, spliced)``: its first sample is due ``delay`` from now [s]; ``spliced`` says
            whether the trajectory being executed runs until then (otherwise the robot stands).
        """
        if self._executing():
            return self._delay, self._executed is not None and self._delay > 0.0
        return (self.options.footsteps.initial_wait if self.options.delay_start else 0.0), False

    @property
    def lead(self) -> str | None:
        """The foot that steps first in the current footstep plan (None without steps)."""
        fps = self.plan.footprints
        return fps[2].side if len(fps) > 2 else None

    def trajectory_torso(self, time: float) -> np.ndarray:
        """Planar ``(x, y, yaw)`` of the torso trajectory being executed at ``time`` (planning frame).

        The commanded torso now when no trajectory is being executed; the last sample after its end.
        """
        if self._executed is None:
            return self.commanded_torso()
        at, poses, _ = self._executed
        return _interp_poses(at, poses, np.array([min(float(time), float(at[-1]))]))[0]

    def _current_feet(self) -> tuple[np.ndarray, np.ndarray]:
        g = self.timeline.state(self.time)
        return np.array([g.left[0], g.left[1], g.left[3]]), np.array([g.right[0], g.right[1], g.right[3]])

    @property
    def done(self) -> bool:
        """Whether the current plan has been walked and the CoM has settled."""
        return self.time >= self.timeline.end_time + 0.5

    # ------------------------------------------------------------------ control tick
    def step(
        self,
        obs: dict,
        chest_reflection: np.ndarray | None = None,
        chest_visual: np.ndarray | None = None,
    ) -> WalkingStep:  # long: one tick, stage by stage (Sec. 4)
        """One control tick.

        Args:
            obs: the robot's observation.
            chest_reflection: ``r_s``, chest ``(vx, vy, wz)`` from the reflection stage [m/s, rad/s].
            chest_visual: ``r_v``, chest ``(vx, vy, wz)`` from the visual feedback stage.

        Returns:
            The action and the tick's diagnostics.
        """
        o = self.options
        dt = o.dt
        joints = joints_from_observation(obs["joint_pos"])
        est = self.estimator.update(joints, obs["torso_rp"], obs["fsr"], obs.get("gyro"))
        self._last_estimate = est
        t, t_next = self.time, self.time + dt
        gait, gait_next = self.timeline.state(t), self.timeline.state(t_next)
        k = self._tick - self._zmp_t0
        window = self._zmp[min(k, len(self._zmp) - 1) :]
        prev_com = self._com_ref.copy()
        ps = self.preview.step(window)
        self._com_ref = np.array([ps.com[0], ps.com[1], self.com_height])
        com_offset = self._com_feedback(est)
        frame, frame_next = (
            mid_feet_frame(gait.left, gait.right),
            mid_feet_frame(gait_next.left, gait_next.right),
        )
        if o.hands_follow_pelvis:
            ahead = self._pelvis_ahead(frame)
            frame_h, frame_h_next = frame * ahead, frame_next * ahead
        else:
            frame_h, frame_h_next = frame, frame_next
        hframe, hframe_next = self._hand_frame(frame_h, t), self._hand_frame(frame_h_next, t_next)
        lh, rh = self.hands.targets(hframe)
        if o.hand_task and o.hand_feedback > 0.0:
            lh, rh = self._hand_feedback(est, lh, rh)
        hand_twist = HandStabilizer.twist(hframe, hframe_next, 0.5 * (lh.translation + rh.translation), dt)
        a1, a2 = o.alpha
        chest = _twist(np.array([*frame.translation, 0.0]), np.array([*frame_next.translation, 0.0]), dt)
        yaw_rate = float(pin.log3(frame_next.rotation @ frame.rotation.T)[2]) / dt
        chest_v = np.array([chest[0], chest[1], yaw_rate])
        if chest_reflection is not None:
            chest_v = chest_v + a1 * np.asarray(chest_reflection, dtype=float)
        if chest_visual is not None:
            chest_v = chest_v + a2 * np.asarray(chest_visual, dtype=float)
        ref = WbcReference(
            com=prev_com + com_offset,
            com_vel=(self._com_ref - prev_com) / dt,
            left_sole=_sole_se3(gait.left),
            right_sole=_sole_se3(gait.right),
            left_sole_twist=_twist(gait.left, gait_next.left, dt),
            right_sole_twist=_twist(gait.right, gait_next.right, dt),
            torso_rotation=frame.rotation,
            left_hand=lh,
            right_hand=rh,
            hand_twist=hand_twist,
            chest_velocity=chest_v,
            posture=self.posture,
        )
        res = self.wbc.step(self.q_cmd, ref, hand_task=o.hand_task)
        self.q_cmd = res.q
        action = self.q_cmd[7:][ACTUATED].copy()
        if self._pid is not None:
            action = self._pid.step(action, obs["joint_pos"])
        if self._compliance is not None:
            accel = (res.qdot - self._qdot_prev) / dt
            share = self._left_share(gait)
            action += self._compliance.offsets(self.q_cmd, res.qdot, accel, share)[ACTUATED]
        self._qdot_prev = res.qdot
        if o.balance is not None:
            action += self._balance(obs, gait.support)
        if o.velocity_damping > 0.0 or o.arm_velocity_damping > 0.0:
            # Damping through the position target: kp * kd_virtual * (qdot_des - qdot_meas).
            qd_des = res.qdot[6:][ACTUATED]
            err = qd_des - np.asarray(obs["joint_vel"], dtype=float)
            gain = o.velocity_damping * self._leg_mask + o.arm_velocity_damping * self._arm_mask
            action += gain * err
        agrees = self._agrees(gait.support, est.contact)
        self.time = t_next
        self._tick += 1
        return WalkingStep(action, est, gait, res, self._com_ref.copy(), agrees, t)

    def _hand_feedback(self, est: BaseEstimate, lh: pin.SE3, rh: pin.SE3) -> tuple[pin.SE3, pin.SE3]:
        """Shift the hand targets against the measured hand deviation from the commanded pose."""
        o = self.options
        kin = self.wbc.kin  # still at the commanded configuration of the previous tick
        sole = o.wbc.left_sole if est.support == LEFT else o.wbc.right_sole
        measured = self._measured
        measured.update(est.q)
        dev = []
        cmd_sole, est_sole = kin.pose(sole), measured.pose(sole)
        for hand in (o.wbc.left_hand, o.wbc.right_hand):
            if o.hand_feedback_highpass > 0.0:
                # Odometry frame against commanded frame; their slow drift is filtered out below.
                dev.append(measured.pose(hand).translation - kin.pose(hand).translation)
            else:
                # Both offsets in world axes: the measured one carries the sole's slip and tilt.
                off_cmd = kin.pose(hand).translation - cmd_sole.translation
                off_est = measured.pose(hand).translation - est_sole.translation
                dev.append(off_est - off_cmd)
        dev = np.array(dev)
        if o.hand_feedback_highpass > 0.0:
            b = o.dt / (o.hand_feedback_highpass + o.dt)
            if not self._hand_dc_init:
                self._hand_dc, self._hand_dc_init = dev.copy(), True
            self._hand_dc = (1 - b) * self._hand_dc + b * dev
            dev = dev - self._hand_dc
        a = o.dt / (o.hand_feedback_time + o.dt)
        prev = self._hand_dev.copy()
        self._hand_dev = (1 - a) * self._hand_dev + a * dev
        predicted = self._hand_dev + o.hand_feedback_lead * (self._hand_dev - prev) / o.dt
        correction = o.hand_feedback * predicted
        out = []
        for target, d in zip((lh, rh), correction, strict=True):
            shifted = target.copy()
            shifted.translation = target.translation - d
            out.append(shifted)
        return out[0], out[1]

    def _com_feedback(self, est: BaseEstimate) -> np.ndarray:
        """Horizontal CoM reference offset against the estimated CoM deviation."""
        b = self.options.balance
        offset = np.zeros(3)
        if b is None or (b.com_gain == 0.0 and b.com_damping == 0.0):
            return offset
        # Deviation of the estimated CoM from the commanded one, both relative to the support sole.
        err = est.com[:2] - self.wbc.kin.com[:2]
        prev = err if self._com_err is None else self._com_err
        rate = (err - prev) / self.options.dt
        self._com_err_rate = 0.7 * self._com_err_rate + 0.3 * rate
        self._com_err = err
        raw = -(b.com_gain * err + b.com_damping * self._com_err_rate)
        lim = b.com_offset_limit
        offset[:2] = np.clip(raw, -lim, lim)
        return offset

    def _balance(self, obs: dict, support: str) -> np.ndarray:
        b = self.options.balance
        roll, pitch = float(obs["torso_rp"][0]), float(obs["torso_rp"][1])
        gyro = np.asarray(obs["gyro"], dtype=float)
        d_pitch = b.ankle_pitch_gain * pitch + b.ankle_pitch_damping * gyro[1]
        d_roll = b.ankle_roll_gain * roll + b.ankle_roll_damping * gyro[0]
        d_hip = b.hip_roll_gain * roll
        lim = b.max_offset
        d_pitch, d_roll, d_hip = (min(max(float(x), -lim), lim) for x in (d_pitch, d_roll, d_hip))
        offset = np.zeros(N_JOINTS)
        sides = {"double": (LEFT, RIGHT), LEFT: (LEFT,), RIGHT: (RIGHT,)}[support]
        for side in sides:
            s = "L" if side == LEFT else "R"
            offset[_IDX[s + "AnklePitch"]] += d_pitch
            offset[_IDX[s + "AnkleRoll"]] += d_roll
            offset[_IDX[s + "HipRoll"]] += d_hip
        return offset[ACTUATED]

    @staticmethod
    def _left_share(gait: GaitState) -> float:
        """Planned share of the weight on the left sole (the ZMP between the soles)."""
        if gait.support != "double":
            return 1.0 if gait.support == LEFT else 0.0
        axis = gait.left[:2] - gait.right[:2]
        n2 = float(axis @ axis)
        if n2 < 1e-9:
            return 0.5
        return min(max(float((gait.zmp - gait.right[:2]) @ axis / n2), 0.0), 1.0)

    @staticmethod
    def _agrees(support: str, contact: tuple[bool, bool]) -> bool:
        want = {"double": (True, True), LEFT: (True, False), RIGHT: (False, True)}[support]
        return want == contact
