"""``ScriptedPolicy``: the paper's whole pipeline, composed; ``{agent: obs} -> {agent: action}``.

Centralised as in the paper (one external computer plans, maps and runs the visual feedback for
both robots). It composes the stages and holds no algorithm of its own:

    perception   visual odometry per head camera + odometry fusion (Eqs. 6-7) -> fused poses
                 (:class:`PairEstimate`); depth -> one occupancy grid from both cameras (Sec.
                 3.1, :class:`PairMap`); the heads turn to either side before the first plan and
                 when a stopped pair finds no path (:class:`HeadScan`)
    planning     lattice ARA* on that grid (never the ground-truth map); a foreseen collision or a
                 map change -> replanning from a state ahead (Sec. 5.2); no path -> stop safely,
                 back off or scan
    handover     the plan into each controller's frame with the map-to-odometry correction
                 (:class:`Handover`)
    sync         reflection (Eqs. 8-10) and visual feedback (Eqs. 11-15) -> chest velocities
    locomotion   one ``WalkingController`` per robot: footsteps, ZMP preview, whole-body QP

Frames: the map frame is robot 1's odometry frame (its torso at reset). Robot 2 starts at the
nominal synchronised pose in it (the grasp geometry, ``envs.geometry``). Only observations and
the robots' own model are used: no simulator state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from baseline.kinematics import RobotKinematics
from baseline.policy.handover import Handover
from baseline.policy.head_scan import HEAD_YAW, HeadScan
from baseline.policy.options import ScriptedPolicyOptions
from baseline.policy.pair_estimate import PairEstimate
from baseline.policy.pair_map import PairMap
from baseline.policy.perception import PairPerception
from baseline.policy.recovery import RecoveryBehaviours
from baseline.policy.status import AGENTS, Phase, PolicyStatus
from baseline.policy.synchronisation import PairSync
from envs import geometry as geo
from envs.robot import camera_intrinsics
from envs.se2 import compose
from envs.sensors import joints_to_full


class ScriptedPolicy(RecoveryBehaviours):
    """The paper's pipeline for the two robots (see the module docstring).

    Args:
        options: pipeline options.
        camera_size: head camera image ``(width, height)`` [px].
        control_dt: control tick [s].
    """

    def __init__(
        self,
        options: ScriptedPolicyOptions | None = None,
        camera_size: tuple[int, int] = (320, 240),
        control_dt: float = 0.01,
    ) -> None:

        self.options = options or ScriptedPolicyOptions()
        self.K = camera_intrinsics(*camera_size)
        self.control_dt = control_dt
        self.planner_options = self.options.stage("planner")
        self.kinematics = {a: RobotKinematics() for a in AGENTS}
        self.status = PolicyStatus()

    @classmethod
    def for_env(cls, env: Any, options: ScriptedPolicyOptions | None = None) -> ScriptedPolicy:
        """A policy configured for an env's set-up: camera resolution, control tick and payload."""
        o = env.options
        options = options or ScriptedPolicyOptions()
        if options.payload_mass != o.table_mass:  # the payload is part of the task's set-up
            options = ScriptedPolicyOptions(**{**options.__dict__, "payload_mass": o.table_mass})
        return cls(options, (o.camera_width, o.camera_height), o.control_dt)

    @property
    def pair(self) -> PairEstimate:
        """The pair's pose estimate (both fused poses, the visual feedback's measure)."""
        return self.perception.pair

    @property
    def pair_map(self) -> PairMap:
        """The pair's occupancy map."""
        return self.perception.pair_map

    @property
    def mapper(self) -> Any:
        """The occupancy mapper both head cameras feed (``OccupancyMapper``)."""
        return self.perception.pair_map.mapper

    @property
    def vo(self) -> dict[str, Any]:
        """Per robot, its ``VisualOdometry``."""
        return self.perception.vo

    @property
    def visual_feedback(self) -> Any:
        """Robot 1's ``VisualFeedback`` of robot 2 (None without a calibration)."""
        return self.perception.visual_feedback

    # ------------------------------------------------------------------ set-up
    def reset(self, observations: dict[str, Any], calibration: dict[str, np.ndarray] | None = None) -> None:
        """Initialises every stage at the synchronised start (Sec. 4.3's reference image included).

        Args:
            observations: the first observations of both robots.
            calibration: per observer, a boolean mask of the other robot in its first head image
                (the paper's one-off background cut-out, Sec. 6.2); without it the visual feedback
                is off.
        """
        from baseline.locomotion.robot_model import with_hand_loads
        from baseline.locomotion.walking import WalkingController

        o = self.options
        self.status = PolicyStatus()
        self.time = 0.0
        self.plan = None
        self.planner = None
        self._last_check = 0.0
        self._hold_until = -math.inf
        self._scanned_at_start = False
        self._frames_seen = 0
        self._corrections = 0
        nominal = np.array([2 * geo.PELVIS_TO_TABLE_CENTRE, 0.0, math.pi])
        self.start = {"r1": np.zeros(3), "r2": nominal}
        self.goal = np.asarray(observations["r1"]["goal"], dtype=float)
        self.plan_goal = self.goal.copy()
        walking = o.stage("walking")
        # The controllers' model carries each robot's share of the known payload at its hands.
        loaded = with_hand_loads(self.kinematics["r1"].model, o.payload_mass / 4.0)
        self.walkers = {a: WalkingController(loaded, walking) for a in AGENTS}
        for a in AGENTS:
            self.walkers[a].reset(observations[a])
        nominal_heads = {a: float(self.walkers[a].posture[HEAD_YAW]) for a in AGENTS}
        self.head_scan = HeadScan(o.head_scan, o.head_scan_dwell, nominal_heads)
        centre = 0.5 * (np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0]) + self.goal[:2])
        res = self.planner_options.lattice.resolution
        self.perception = PairPerception(o, self.K, self.start, centre, res)
        chest = {a: self.kinematics[a].chest(joints_to_full(observations[a]["joint_pos"])) for a in AGENTS}
        self.synchronisation = PairSync(chest, o.stage("reflection"))
        if calibration is not None:
            self.perception.calibrate(observations["r1"], calibration["r1"], chest["r1"].camera)
        self.handover = Handover(o.correction_time, o.correction_carry, o.mirrored_gait)
        self._estimates = {a: None for a in AGENTS}
        self.status.fused_poses = dict(self.pair.fused)

    # ------------------------------------------------------------------ one tick
    def __call__(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """Same as :meth:`act`."""
        return self.act(observations)

    def act(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """One control tick for both robots.

        Args:
            observations: ``{agent: observation}`` of the live agents.

        Returns:
            ``{agent: 25 joint targets}``.
        """
        fresh = bool(observations["r1"].get("frame_fresh", 0))
        # The robots' kinematics from this tick's encoders, shared by perception and sync.
        chest = {a: self.kinematics[a].chest(joints_to_full(observations[a]["joint_pos"])) for a in AGENTS}
        self._perceive(observations, chest, fresh)
        if fresh:
            self._frames_seen += 1
            self._mark_traversed()
        self._check_tilt(observations)
        self._plan_or_replan()
        sync = self._synchronise(chest)
        self.head_scan.aim(self.time, self.walkers)
        actions = {}
        for a in AGENTS:
            rs, rv = sync[a]
            step = self.walkers[a].step(observations[a], chest_reflection=rs, chest_visual=rv)
            self._estimates[a] = step.estimate
            actions[a] = step.action
        self.time += self.control_dt
        if self.status.phase == Phase.WALKING and all(self.walkers[a].done for a in AGENTS):
            self.status.phase = Phase.ARRIVED
        return actions

    def _perceive(self, observations: dict[str, Any], chest: dict[str, Any], fresh: bool) -> None:
        """The perception stage's tick (:class:`PairPerception`)."""
        images = fresh and "rgb" in observations["r1"]
        encoders = {a: self._encoder_pose(a, observations[a]) for a in AGENTS}
        self.perception.update(observations, chest, images, self.head_scan.active, self.time, encoders,
                               self.status, self._planned_relative_yaw)  # fmt: skip

    def _encoder_pose(self, agent: str, obs: dict[str, Any]) -> np.ndarray:
        """The robot's proprioceptive odometry for the fusion.

        The walking controller's estimate (encoders, FSRs, gyro yaw) once it runs, the firmware
        leg odometry before.
        """
        est = self._estimates[agent]
        if est is None or self.options.encoder_odometry == "firmware":
            return np.asarray(obs["odometry"], dtype=float)
        return est.torso_planar

    def _pair_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Robot 1's pose and robot 2's best estimate in the map frame (:class:`PairEstimate`)."""
        return self.pair.poses(self._planned_relative_yaw)

    def _planned_relative_yaw(self) -> float:
        """Robot 2's yaw minus robot 1's on the plan now (the start's before a plan) [rad]."""
        if self.plan is None:
            return float(self.start["r2"][2])
        i = self._trajectory_index()
        return float(self.plan.robot2[i, 2] - self.plan.robot1[i, 2])

    def _costmap(self) -> Any:
        """The planner's costmap from the fused grid; the pair's own footprint is free space."""
        return self.pair_map.costmap(self._pair_poses())

    def _mark_traversed(self) -> None:
        """Where the pair stands is free space: it cannot hold an obstacle (static obstacles)."""
        self.pair_map.mark_traversed(self._pair_poses())

    def _plan_or_replan(self) -> None:
        from baseline.planning import first_collision

        phase = self.status.phase
        if phase == Phase.ARRIVED:
            self._correct_arrival()
            return
        if phase == Phase.LOOKING:
            if self._frames_seen < self.options.look_frames or self.time < self._hold_until:
                return
            if self.options.initial_head_scan and not self._scanned_at_start:
                self._scanned_at_start = True
                self._start_head_scan()
                return
            self._plan_fresh()
            return
        if self.time - self._last_check < self.options.replan_period:
            return
        self._last_check = self.time
        costmap = self._costmap()
        if phase == Phase.STOPPED:  # standing still: resume as soon as a safe path exists again
            if self.time < self._hold_until:
                return
            self._plan_fresh(costmap, self.options.stopped_budget_scale)
            return
        index = self._trajectory_index()
        hit = first_collision(self.plan, costmap, self.planner_options.footprint, index)
        if hit is None:
            elapsed = self.time - self._plan_start
            if self.options.retrack and 0.0 <= elapsed < float(self.plan.times[-1]):
                self._follow(self.plan, elapsed)
            return
        self._deform(costmap, index, hit.time)

    def pair_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the pair believes its robots are: robot 1's and robot 2's poses in the map frame.

        Copies of what the costmap and the controllers use (``_pair_poses``), for display
        [m, m, rad].
        """
        r1, r2 = self._pair_poses()
        return np.array(r1, dtype=float), np.array(r2, dtype=float)

    def table_estimate(self) -> np.ndarray:
        """Where the pair believes the table centre is: ``(x, y, yaw)`` in the map frame [m, m, rad].

        From robot 1's pair pose (``_pair_poses``) and the nominal grasp.
        """
        return compose(self._pair_poses()[0], np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0, 0.0]))

    def _plan_fresh(self, costmap: Any = None, budget_scale: float = 1.0) -> None:
        """Plans from the pair's current fused pose; stops (stands) when there is no path.

        Args:
            costmap: the planner's costmap (built from the fused grid when None).
            budget_scale: factor on the online budget (time limit and expansions) for this plan.
        """
        from dataclasses import replace

        from baseline.planning import LatticePlanner, PlanningError, StartInCollision

        table = self.table_estimate()
        costmap = costmap if costmap is not None else self._costmap()
        if self.planner is None:
            self.planner = LatticePlanner(costmap, self.planner_options)
        else:
            self.planner.set_costmap(costmap)
        o = self.planner_options
        expansions = None if o.max_expansions is None else int(o.max_expansions * budget_scale)
        self.planner.options = replace(o, time_limit=o.time_limit * budget_scale, max_expansions=expansions)
        self._choose_plan_goal()
        try:
            result = self.planner.plan(table, self.plan_goal)
        except StartInCollision as exc:
            self._stop(f"no plan: {exc}")
            self._reposition(costmap, self.options.backoff_moves)
            return
        except PlanningError as exc:
            self._stop(f"no plan: {exc}")
            return
        self._record(result)
        if not result.found:
            self._stop(f"no path ({result.status.name})")
            if result.status.name == "NO_PATH" and not self._reposition(costmap, self.options.scan_moves):
                self._scan_heads()
            return
        self._follow(result.trajectory, 0.0, continuing=False)
        self.status.phase = Phase.WALKING
        self.status.reason = ""

    def _choose_plan_goal(self) -> None:
        """The goal the planner aims at: the task's, or the nearest free pose around it.

        Each fresh plan asks the planner (``LatticePlanner.free_goal_near``, ``goal_shifts``): a goal
        with a mapped cell under its footprint is replaced by the free pose 2.5 or 5 cm from it, and
        the task goal comes back as soon as its footprint is free.
        """
        shifts = self.options.goal_shifts
        self.plan_goal, self.status.goal_shift = self.planner.free_goal_near(self.goal, shifts)

    def _deform(self, costmap: Any, index: int, collision_time: float) -> None:
        """Sec. 5.2: replan from a state ahead, keeping what is being executed.

        When the deformed path collides or no path is found, the pair stops if the foreseen
        collision is within ``stop_horizon``; farther ahead, the current path is still free up to
        there, so the pair walks on and tries again at the next check (the map grows meanwhile).

        Args:
            costmap: the updated costmap.
            index: the trajectory sample due now.
            collision_time: plan time of the foreseen collision on the current path [s].
        """
        from baseline.planning import PlanningError

        self.planner.options = self.planner_options  # the online budget
        # The controllers keep executing the current path until a new one takes over: splice there.
        delay, _ = self.walkers["r1"].handover()
        now = float(self.plan.times[index])
        ahead = int(np.searchsorted(self.plan.times, now + delay))
        close = collision_time - now <= self.options.stop_horizon
        try:
            splice = min(max(ahead, index + 1), len(self.plan) - 1)
            replanned = self.planner.replan(self.plan, splice, self.plan_goal, costmap)
        except PlanningError as exc:
            if close:
                self._stop(f"replanning failed: {exc}")
            return
        self._record(replanned.plan)
        if replanned.collision is not None or not replanned.plan.found:
            if close:
                self._stop("the deformed path collides: stopping (Sec. 5.2)")
            return
        self._follow(replanned.trajectory, now)

    def _record(self, result: Any) -> None:
        self.status.plans += 1
        self.status.plan_results.append(result)

    def plan_clock(self) -> float:
        """The time on the plan that is due now (0 before its start) [s]; NaN without a plan."""
        if self.plan is None:
            return math.nan
        return max(self.time - self._plan_start, 0.0)

    def _trajectory_index(self) -> int:
        return int(np.clip(np.searchsorted(self.plan.times, self.plan_clock()), 0, len(self.plan) - 1))

    def _follow(self, trajectory: Any, already: float, continuing: bool = True) -> None:
        """Hands each robot its pelvis trajectory, from now on, in its controller's frame (:class:`Handover`).

        Args:
            trajectory: the plan's timed trajectory (map frame).
            already: the plan time that is due now [s].
            continuing: the controllers are executing this trajectory's time line (a retrack, a
                spliced replan); False for a fresh plan, which starts where the robots stand.
        """
        self.plan = trajectory
        best = dict(zip(AGENTS, self._pair_poses(), strict=True))
        self._plan_start = self.handover.hand(
            trajectory, already, continuing, self.time, self.walkers, self._estimates, best
        )

    def _synchronise(self, chest: dict[str, Any]) -> dict[str, tuple]:
        """Per robot, the chest velocity corrections (:class:`PairSync`); none unless walking."""
        mode = self.options.sync
        if mode == "none" or self.status.phase != Phase.WALKING:
            return {a: (None, None) for a in AGENTS}
        visual = mode == "reflection+visual"
        out = self.synchronisation.velocities(chest, self.pair.fused, self.pair.vf_result, visual)
        for a in AGENTS:
            self.status.sync_velocity[a] = out[a][0]
        return out
