"""``ScriptedPolicy``: the paper's whole pipeline, composed; ``{agent: obs} -> {agent: action}``.

Centralised as in the paper (one external computer plans, maps and runs the visual feedback for
both robots). It composes the stages and holds no algorithm of its own:

    perception   visual odometry per head camera + odometry fusion (Eqs. 6-7) -> fused poses;
                 depth -> one occupancy grid from both cameras (Sec. 3.1); the heads turn to
                 either side before the first plan and when a stopped pair finds no path
    planning     lattice ARA* on that grid (never the ground-truth map); a foreseen collision or a
                 map change -> replanning from a state ahead (Sec. 5.2); no path -> stop safely
    sync         reflection (Eqs. 8-10) and visual feedback (Eqs. 11-15) -> chest velocities
    locomotion   one ``WalkingController`` per robot: footsteps, ZMP preview, whole-body QP

Frames: the map frame is robot 1's odometry frame (its torso at reset). Robot 2 starts at the
nominal synchronised pose in it (the grasp geometry, ``envs.geometry``). Only observations and
the robots' own model are used: no simulator state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baseline.errors import OptionsError
from baseline.kinematics import RobotKinematics, chest_in_world
from envs import geometry as geo
from envs.robot import JOINT_NAMES, camera_intrinsics
from envs.sensors import compose, inverse, joints_to_full, wrap_angle

SYNC_MODES = ("none", "reflection", "reflection+visual")
"""Synchronisation modes: no correction, reflection only (the paper's earlier method), both."""
AGENTS = ("r1", "r2")
_HEAD_YAW = JOINT_NAMES.index("HeadYaw")
ROBOT2_YAW = ("planned", "visual", "own")
PAIR_ESTIMATES = ("robot1", "mean")
"""Sources of robot 2's yaw while the visual feedback places it (``ScriptedPolicyOptions.robot2_yaw``)."""


def _compose_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``compose(a[i], b[i])`` of every row of two (N, 3) pose arrays."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    x, y = a[:, 0] + c * b[:, 0] - s * b[:, 1], a[:, 1] + s * b[:, 0] + c * b[:, 1]
    return np.stack([x, y, wrap_angle(a[:, 2] + b[:, 2])], axis=1)


STAGES = ("planner", "walking", "mapping", "visual_odometry", "fusion", "reflection", "visual_feedback")
"""The fields of :class:`ScriptedPolicyOptions` that hold a stage's options dataclass."""


def default_stage_options(stage: str) -> Any:
    """The options a stage runs with when its ``ScriptedPolicyOptions`` field is None.

    These are the pipeline's choices where they differ from the stage's own defaults:

    - ``planner``: online, the first solutions matter: ARA* gets a budget of 150 000 expansions
      per (re)plan (about 1-2 s here), not a wall-clock limit, so that an episode is the same on
      any machine. The mapped costmap flickers at obstacle edges and clears around the pair
      between replans (tens of cells): the goal's heuristics are kept over up to 400 cheaper
      cells (about 1.5 s of Dijkstra a replan saved; a failed search retries on fresh ones).
      Paths are timed at 0.06 m/s, 0.03 m/s sideways and 0.3 rad/s, below the footsteps' limits
      (robot 2 backs 3.5 cm a 0.5 s step: 0.07 m/s; sideways 3.5 cm in two steps: 0.035 m/s),
      so that the feedback on top of the plan (``retrack``'s handovers from the fused poses, the
      synchronisation's chest velocities) has room: timed at the limits (the earlier default),
      robot 1 walked at 0.094 m/s (0.075 forward, 0.056 sideways, over 1 s) just before
      paper_1's fall and at 0.075 m/s before paper_5's. With the headroom and ``pair_estimate``
      ``"mean"`` (``benchmarks.pipeline``, session 10, README): 4/5 paper maps, 49/50 rooms and
      one fall in 59 episodes, against 3/5, 44/50 and seven falls; timed at the limits with
      ``"mean"``, 3/5 paper maps and 2/4 faults, with two falls in those nine episodes.
    - ``walking``: ``hand_task=False`` (see ``ScriptedPolicyOptions.walking``).
    - ``mapping``: obstacles in the maps stand 0.3 m or more; an obstacle band from 0.12 m and
      ground up to 0.05 m keep the walking sway (a degree of camera pitch is 3.5 cm of height at
      2 m) from turning floor into obstacles; log-odds cells. (The policy sets the resolution
      to the planner's.)
    - ``fusion``: a visual frame that disagrees with the encoders' motion since the last frame
      by more than 15 mm or 30 mrad is dropped (a wrong PnP solution), so that the visual
      odometry corrects the encoders' drift without taking over when it goes wrong. Every
      dropped frame hands the pose to the encoders until the next one, so the gate sits above
      the encoders' own error per frame (the feet slip). At 5 mm / 10 mrad (the earlier default)
      robot 1's fused pose on paper_2 drifted to 15 cm by the goal, where the pair stopped, 16 cm
      off the goal; at 15 mm / 30 mrad the same episode was delivered, with at most 1 of 75
      frames dropped per 5 s and robot 1 within 4 cm over the first 40 s.
    - ``visual_odometry``: ``lk_backward_px=2.0`` (the forward-backward check at the PnP
      threshold): in ``benchmarks.odometry`` robot 2's drift fell from 6.5 to 0.77 %/m on the
      kinematic walk and from 8.6 to 2.6 %/m on the pair walk, robot 1's from 1.3 to 0.94 and 1.2
      to 0.23 %/m; over the 34 pipeline episodes of session 12 (README) it delivered 32 with no
      fall (5/5 paper maps, 2/4 faults, 25/25 rooms), against 31 and one fall without it.
      And ``depth_weight=3.0`` (each pose refined against the current frame's depth too): on the
      recorded frames of two whole episodes (paper_1 with the moved obstacle, generated:1022,
      session 13), the camera's yaw against the truth stayed within 5-13 mrad for both robots
      (max over the episode) instead of 39-140 mrad, ending 2-15 mm off instead of 37-357 mm.
    - ``reflection``, ``visual_feedback``: the stages' own defaults.

    Args:
        stage: one of :data:`STAGES`.

    Returns:
        A fresh options dataclass.

    Raises:
        OptionsError: an unknown stage (the message lists them).
    """
    if stage == "planner":
        from baseline.planning import PlannerOptions
        from baseline.planning.trajectory import TrajectoryOptions

        return PlannerOptions(
            time_limit=math.inf,
            max_expansions=150_000,
            heuristic_shrink_tolerance=400,
            trajectory=TrajectoryOptions(v1_max=0.06, v2_max=0.06, omega_max=0.3, lateral_max=0.03),
        )
    if stage == "walking":
        from baseline.locomotion.walking import WalkingOptions

        return WalkingOptions(hand_task=False)
    if stage == "mapping":
        from baseline.perception.mapping import MappingOptions

        return MappingOptions(obstacle_min_height=0.12, ground_max_height=0.05, mode="log_odds")
    if stage == "visual_odometry":
        from baseline.perception.visual_odometry import VisualOdometryOptions

        return VisualOdometryOptions(lk_backward_px=2.0, depth_weight=3.0)
    if stage == "fusion":
        from baseline.perception.fusion import FusionOptions

        return FusionOptions(max_innovation=(0.015, 0.030))
    if stage == "reflection":
        from baseline.sync.reflection import ReflectionOptions

        return ReflectionOptions()
    if stage == "visual_feedback":
        from baseline.sync.visual_feedback import VisualFeedbackOptions

        return VisualFeedbackOptions()
    raise OptionsError(f"unknown policy stage {stage!r}; valid stages: {', '.join(STAGES)}")


@dataclass(frozen=True)
class ScriptedPolicyOptions:
    """Options of the scripted pipeline.

    Attributes:
        sync: one of ``SYNC_MODES``.
        map_size: side of the square occupancy grid, centred between start and goal [m].
        look_frames: camera frames mapped before the first plan.
        replan_period: interval between checks of the remaining trajectory against the map [s].
        retrack: every ``replan_period`` with no collision ahead, hand the rest of the plan to the
            controllers again from the current best poses: the fused odometry's corrections and the
            visual feedback's measure of robot 2 then reach the footsteps (Sec. 5.2's deformation
            with the next footprints kept), not only the chest tasks. On by default since the room
            is textured and the fused pose holds within a few centimetres: without it the
            controllers walk on leg odometry between plans, which the feet's slip drags 20-60 mm
            per 5 s, and on the paper maps (150 s) four of five pairs ended in a collision; with
            it none did (see the README's pipeline table). In the blank room of earlier versions
            it made the pair follow the fused pose's drift.
        vf_window: robot 2's place comes from the mean of the valid visual-feedback displacements
            of the last ``vf_window`` seconds (one frame's measure jitters by centimetres and
            several hundredths of a radian while walking) [s].
        pair_estimate: the pair's pose (planning, handovers, arrival): ``"robot1"`` (robot 1's
            fused pose, robot 2 placed from it by the visual feedback) or ``"mean"`` (robot 1
            midway between its own fused pose and the one robot 2's fusion implies through the
            visual feedback's measured offset; robot 2 placed from that). Each robot's fusion
            drifts on its own: on generated:1022 (an instrumented run with ``"robot1"``) robot 1's
            fused pose was 12 cm off at the goal and robot 2's 2 cm; in the benchmark the pair
            stopped there 16 cm off the goal, sure it had arrived. With the planner's headroom,
            ``"robot1"`` delivered 43/50 rooms (three such arrivals) and ``"mean"`` 49/50.
        robot2_yaw: where robot 2's yaw comes from while the visual feedback places it:
            ``"visual"`` (the visual feedback's measured displacement, as its position),
            ``"planned"`` (robot 1's fused yaw plus the plan's relative yaw now) or ``"own"``
            (robot 2's own fused yaw). The visual yaw is off by 7 mrad on average on the straight
            carry (against ground truth), more than the pair's true relative yaw error there
            (about 1 mrad): in ``benchmarks.sync`` the mean relative yaw error is -1.0 mrad with
            ``"visual"``, 0.005 with ``"planned"`` and -0.66 with ``"own"``. But on the paper maps
            ``"planned"`` ended paper_5 in a fall at 9 s and paper_2 and paper_3 in collisions (all
            three delivered with ``"visual"``): without the measured yaw, nothing brings robot 2
            back when it turns off the plan. Hence the default.
        correction_time: on a replan, the correction between the map and each controller's
            odometry accumulated since the last handover (the fused pose's visual corrections) is
            brought in along the new trajectory over this plan time, not at once [s]; 0: at once.
        correction_carry: a handover's blend starts from the correction the previous handover's
            blend has reached when the new trajectory takes over (True), or from that blend's
            target (False). With False and a handover every ``replan_period`` (1 s), each
            correction is in fact brought in within about a second, not over ``correction_time``:
            on paper_1 and paper_4 the correction moved by 13-17 mm (median) and up to 60 mm (126
            mm on paper_1) from one handover to the next, its yaw's sign flipping each second on
            paper_4. The default since session 13: with the visual odometry refined against the
            depth, ``benchmarks.pipeline`` delivered 5/5 paper maps and 4/4 faults with it (3/4
            without: the plain room arrived 15.6 cm off) and ``benchmarks.sync``'s straight carry
            printed X 1.84 mm, Y 0.26 mm and yaw -0.29 mrad (without: X 3.45 mm, yaw -0.61 mrad).
        mirrored_gait: robot 2 starts walking with the foot opposite to robot 1's (the same side
            of the world, as they face each other), so that their lateral sways are in phase. Off
            by default. Measured with it on (4becd89; ``--policy mirrored_gait=true`` on
            ``benchmarks.pipeline`` and ``benchmarks.sync``, their seeds, one core each): the
            five paper maps are delivered as without it (157.6, 72.4, 149.3, 168.2, 175.3 s), and
            the 50 generated rooms too (46/50), but with no fall (without it: four falls) and the
            four failures a collision, a stop and two arrivals just outside the goal tolerance; on
            the straight carry (``benchmarks.sync``) the raw relative Y swing drops (std 9.4 ->
            5.2 mm) and the X mean (1.18 -> -0.78 mm), but the raw yaw swing doubles (std 4.8 ->
            9.8 mrad) and the yaw mean rises above the paper's (0.18 -> 0.52 mrad); and of the
            paper_1 faults, the camera blackout and the foot slip end in collisions (72 s, 91 s),
            the moved obstacle is still delivered, and the plain floor is delivered (the visual
            odometry's honest failure there is lost).
        vo_mask_margin: margin around the partner's and the table's footprints hidden from the
            visual odometry [m].
        arrival_tolerance: ``(distance [m], yaw [rad])`` of the estimated table pose from the goal
            beyond which an arrived pair walks the rest (straight, else a fresh plan).
        arrival_corrections: most such corrections per episode.
        goal_shifts: when a mapped cell lies under the goal's footprint, a fresh plan aims at the
            free pose this far from the goal [m] (each in turn, eight directions; see
            ``_choose_plan_goal``); keep them below the env's goal tolerance (0.10 m). () never.
        stop_horizon: a failed replan stops the pair only when the foreseen collision on the
            current path is at most this far ahead in plan time [s].
        stopped_budget_scale: a fresh plan while the pair stands stopped gets this many times the
            online budget (time limit and expansions): the robots wait for it, as they wait for
            the paper's external computer.
        backoff_moves: table moves ``(dx, dy, dyaw)`` in its own frame [m, m, rad] tried in turn
            when a stopped pair's footprint touches an obstacle (no plan can start there); the
            first straight sweep out of it that stays clear is walked, then it plans afresh.
            Measured on paper_1 with an obstacle moved onto the path: without it the pair stopped
            against the box at 44 s and stood there, no plan possible, until the episode ended.
        scan_moves: table moves tried in turn when a stopped pair finds no path on its map: the
            map may still hold an obstacle's old place (it moved), which the cameras would see
            again once the pair turned towards it. None by default: in that run (after backing
            off, no path: the box's old place, 0.3 m of a 0.5 m passage, lay 60 deg off robot 1's
            camera axis), turns of 0.8 rad did not bring it into view and turns of 1.5 rad did not
            fit in the room; the pair stood, stopped.
        reposition_attempts: most such moves (back-offs and scans) per episode.
        head_scan: head yaw angles [rad], from the nominal, that both robots look at in turn
            when a stopped pair finds no path on its map and no scan move was walked: the map may
            hold an obstacle's old place out of the cameras' view (an obstacle that moved), and
            turning the heads shows it without moving the table. Empty: no head scan. 1.2 rad
            with the camera's half field of view (0.5 rad) looks up to 1.7 rad off the axis.
            Measured on paper_1's moved fault (the box's old face 1.2 rad off robot 1's axis):
            with the scan the pair found the free passage and delivered the table at 171 s; at
            1 rad (1.5 s each) it fell 0.8 m before the goal at 169 s, at 1 rad and 2 s it
            delivered at 173 s.
        head_scan_dwell: time at each angle of ``head_scan`` (and back at the nominal) [s].
        head_scans: most head scans per episode.
        initial_head_scan: before the first plan, turn the heads through ``head_scan`` once (not
            counted in ``head_scans``): the cameras look along the pair's axis, so obstacles beside
            the table are otherwise mapped late or never. Measured without it: generated:1036's
            table hit a box beside it at 16 s (no map cell under the true table: the box was never
            seen), 1044's at 68 s and 1032's at 101 s; with it 1036 and 1044 are delivered and 1032
            falls at 114 s.
        self_margin: margin around the pair's footprint whose depth points are not mapped, and
            that is cleared from the planner's map: the pair stands there, so what the cameras see
            of the robots' own limbs is no obstacle [m].
        encoder_odometry: what the fusion takes as encoder odometry: ``"estimator"`` (the walking
            controller's floating-base estimate: leg kinematics, FSRs and gyro-integrated yaw) or
            ``"firmware"`` (the robot's own leg odometry observation, whose yaw drifts when the feet
            spin).
        payload_mass: mass of the carried table, known to the controllers (a quarter at each of
            the four hands) [kg].
        planner: ARA* options (``baseline.planning.PlannerOptions``; when None, no wall-clock
            limit and 150 000 expansions per plan, for machine-independent episodes, the
            goal's heuristics kept over up to 400 cells that got cheaper, and paths timed at
            0.07 m/s, 0.3 rad/s and 0.035 m/s sideways).
        walking: walking controller options (``WalkingOptions``); when None, its defaults with
            ``hand_task=False``: the arms hold their posture and follow the torso. Holding the
            welded hands in each robot's feet frame (Sec. 4.1's stabilisation, the controller's
            default) made the pair's feet slide 55 mm towards each other over an 18 s straight
            carry, the torsos lean back 0.085 rad and the pair fall on paper_1 and paper_5;
            without it the straight carry's X sync error is 5 mm instead of 17 mm and no paper
            map ends in a fall, though two of the first ten generated rooms do (none did with it)
            (``benchmarks.pipeline``; ``benchmarks.hands`` still measures the stabilisation).
        tilt_stop: walking, a torso roll or pitch beyond this (the IMU's estimate) stops the
            pair (a safety reflex: the tilts that ended in falls grew over 1-4 s) [rad]; None: off,
            the default. At 0.15 rad (``tilt_hold`` 3 s) it turned generated:1001's fall at 65 s
            into a walk ending 16 cm from the goal and delayed generated:1005's fall from 59 to 90 s,
            but paper_1 fell at 82 s instead of walking on, paper_5's collision at 118 s became a fall
            at 101 s, generated:1004's collision a fall and generated:1006 collided instead of
            delivering the table (each stop and fresh plan is itself a jolt).
        tilt_hold: after such a stop, the pair stands this long before it plans again [s].
        depth_median_px: a median filter over this many pixels square (3 or 5; 0: none) on each
            head camera's depth image before the policy uses it (mapping, the visual odometry and
            its mask, the visual feedback's reference; ``baseline.perception.mapping.median_depth``).
            Off by default (the simulated depth is exact unless the env's ``depth_noise_std``
            fault is set); with depth noise the mapped faces thicken until the gaps close.
        mapping: occupancy mapping options (``MappingOptions``; when None, an obstacle band
            from 0.12 m, ground to 0.05 m and log-odds cells; its resolution is set to the
            planner's).
        visual_odometry: ``VisualOdometryOptions`` (default when None).
        fusion: ``FusionOptions`` (when None, with a 15 mm / 30 mrad innovation gate).
        reflection: ``ReflectionOptions`` (default when None).
        visual_feedback: ``VisualFeedbackOptions`` (default when None).

    The stage fields' None stands for ``default_stage_options(STAGE)`` (read it with
    ``stage(STAGE)``); ``with_overrides`` sets their fields from text (``walking.gait.zmp_inset``).
    """

    sync: str = "reflection+visual"
    map_size: float = 8.0
    look_frames: int = 3
    replan_period: float = 1.0
    retrack: bool = True
    vf_window: float = 1.0
    robot2_yaw: str = "visual"
    pair_estimate: str = "mean"
    correction_time: float = 5.0
    correction_carry: bool = True
    mirrored_gait: bool = False
    vo_mask_margin: float = 0.10
    stop_horizon: float = 4.0
    stopped_budget_scale: float = 5.0
    backoff_moves: tuple[tuple[float, float, float], ...] = (
        (-0.1, 0.0, 0.0),
        (-0.1, 0.1, 0.0),
        (-0.1, -0.1, 0.0),
    )
    scan_moves: tuple[tuple[float, float, float], ...] = ()
    reposition_attempts: int = 4
    head_scan: tuple[float, ...] = (1.2, -1.2)
    head_scan_dwell: float = 1.5
    head_scans: int = 2
    initial_head_scan: bool = True
    self_margin: float = 0.12
    encoder_odometry: str = "estimator"
    payload_mass: float = 0.4
    tilt_stop: float | None = None
    arrival_tolerance: tuple[float, float] = (0.04, 0.1)
    arrival_corrections: int = 2
    goal_shifts: tuple[float, ...] = (0.025, 0.05)
    tilt_hold: float = 3.0
    depth_median_px: int = 0
    planner: Any = None
    walking: Any = None
    mapping: Any = None
    visual_odometry: Any = None
    fusion: Any = None
    reflection: Any = None
    visual_feedback: Any = None

    def __post_init__(self) -> None:
        if self.sync not in SYNC_MODES:
            raise OptionsError(f"sync must be one of {SYNC_MODES}, got {self.sync!r}")
        if self.encoder_odometry not in ("estimator", "firmware"):
            raise OptionsError(
                f"encoder_odometry must be 'estimator' or 'firmware', got {self.encoder_odometry!r}"
            )
        if not self.map_size > 0 or self.look_frames < 0 or not self.replan_period > 0:
            raise OptionsError("map_size and replan_period must be > 0 and look_frames >= 0")
        if self.vf_window < 0:
            raise OptionsError(f"vf_window must be >= 0, got {self.vf_window}")
        if self.pair_estimate not in PAIR_ESTIMATES:
            raise OptionsError(f"pair_estimate must be one of {PAIR_ESTIMATES}, got {self.pair_estimate!r}")
        if self.robot2_yaw not in ROBOT2_YAW:
            raise OptionsError(f"robot2_yaw must be one of {ROBOT2_YAW}, got {self.robot2_yaw!r}")
        if self.tilt_stop is not None and not self.tilt_stop > 0 or not self.tilt_hold >= 0:
            raise OptionsError(
                f"tilt_stop must be > 0 or None and tilt_hold >= 0, got {self.tilt_stop}, {self.tilt_hold}"
            )
        if self.arrival_corrections < 0 or not all(v > 0 for v in self.arrival_tolerance):
            raise OptionsError(
                f"arrival_corrections must be >= 0 and arrival_tolerance > 0, got "
                f"{self.arrival_corrections}, {self.arrival_tolerance}"
            )
        if self.reposition_attempts < 0 or any(len(m) != 3 for m in (*self.backoff_moves, *self.scan_moves)):
            raise OptionsError(
                "reposition_attempts must be >= 0 and backoff_moves and scan_moves (dx, dy, dyaw) "
                f"triples, got {self.reposition_attempts}, {self.backoff_moves}, {self.scan_moves}"
            )
        if (
            self.head_scans < 0
            or not self.head_scan_dwell > 0
            or any(not abs(float(a)) <= 2.0 for a in self.head_scan)
        ):
            raise OptionsError(
                "head_scans must be >= 0, head_scan_dwell > 0 and head_scan angles within +-2 rad, "
                f"got {self.head_scans}, {self.head_scan_dwell}, {self.head_scan}"
            )
        if not all(0.0 < d < 0.5 for d in self.goal_shifts):
            raise OptionsError(f"goal_shifts must lie in (0, 0.5) m, got {self.goal_shifts}")
        if not self.stopped_budget_scale >= 1:
            raise OptionsError(f"stopped_budget_scale must be >= 1, got {self.stopped_budget_scale}")
        if self.depth_median_px not in (0, 3, 5):
            raise OptionsError(f"depth_median_px must be 0, 3 or 5, got {self.depth_median_px}")

    def stage(self, name: str) -> Any:
        """A stage's options: the field's value, or ``default_stage_options(name)`` when None.

        Args:
            name: one of :data:`STAGES`.

        Raises:
            OptionsError: an unknown stage.
        """
        if name not in STAGES:
            raise OptionsError(f"unknown policy stage {name!r}; valid stages: {', '.join(STAGES)}")
        value = getattr(self, name)
        return default_stage_options(name) if value is None else value

    def with_overrides(self, pairs: Sequence[str]) -> ScriptedPolicyOptions:
        """A copy with ``KEY=VALUE`` overrides (the CLIs' ``--policy``).

        A plain key sets a field of these options; a dotted key sets a field of a stage's options
        (``walking.gait.zmp_inset=0.02``, ``planner.trajectory.omega_max=0.2``), starting from
        ``stage(...)``, so from the pipeline's own choice where the field is None; a nested
        options field that is None (``walking.balance``) starts from its class's defaults. Values
        are read by the field's kind: ``true``/``false`` (also ``1/0``, ``yes/no``, ``on/off``)
        for flags, numbers, words, ``none`` where a field may be None, comma-separated numbers
        for tuples (empty: ``()``) and ``;``-separated groups of them for tuples of poses
        (``backoff_moves=-0.1,0,0;-0.1,0.1,0``).

        Args:
            pairs: ``"KEY=VALUE"`` strings; a later one wins (dotted keys of one stage add up).

        Returns:
            The new options (validated as any other, each changed stage by its own class).

        Raises:
            OptionsError: a pair without ``=``, an unknown key (the message lists the valid keys
                at that level), a key that names an options dataclass instead of one of its
                fields, or a value that does not read as the field's kind or is out of range.
        """
        from dataclasses import fields, replace

        kinds = {f.name: f for f in fields(self)}
        plain = sorted(k for k in kinds if k not in STAGES)
        valid = ", ".join(plain) + "; stage fields as STAGE.FIELD with STAGE one of " + ", ".join(STAGES)
        values: dict[str, Any] = {}
        for pair in pairs:
            key, sep, text = str(pair).partition("=")
            key, text = key.strip(), text.strip()
            if not sep or not key:
                raise OptionsError(f"policy override {pair!r} is not KEY=VALUE; valid keys: {valid}")
            head, _, rest = key.partition(".")
            if head not in kinds:
                raise OptionsError(f"unknown policy option {head!r}; valid keys: {valid}")
            if head in STAGES:
                if not rest:
                    raise OptionsError(
                        f"policy option {key!r} holds a stage's options dataclass: set one of its "
                        f"fields ({key}.FIELD=VALUE) or set it in Python (ScriptedPolicyOptions({key}=...))"
                    )
                start = values[head] if head in values else self.stage(head)
                values[head] = _override_nested(start, rest.split("."), text, key)
                continue
            if rest:
                raise OptionsError(f"policy option {head!r} has no fields; valid keys: {valid}")
            values[key] = _read_override(key, text, getattr(self, key), str(kinds[key].type))
        return replace(self, **values)


def _pose_step(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``b - a`` for planar poses, the yaw wrapped to [-pi, pi].

    atan2, not ``wrap_angle``: the last bit differs, and episodes are chaotic enough that the
    benchmarks' recorded outcomes would change.
    """
    d = b - a
    d[2] = float(np.arctan2(np.sin(d[2]), np.cos(d[2])))
    return d


def _mean_pose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The mean of two planar poses (x, y, yaw): positions averaged, yaw on the circle."""
    yaw = float(a[2]) + 0.5 * float(np.arctan2(np.sin(b[2] - a[2]), np.cos(b[2] - a[2])))
    return np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), yaw])


def override_options(options: Any, key: str, text: str) -> Any:
    """A copy of an options dataclass with one field read from text, as ``--policy`` reads them.

    The same reader as :meth:`ScriptedPolicyOptions.with_overrides` uses for a stage's fields, for
    any options dataclass (the benchmarks' ``--vo`` overrides of ``VisualOdometryOptions``).

    Args:
        options: an options dataclass instance.
        key: a field name, or a dotted path into nested options (``gait.zmp_inset``).
        text: the value (``true``/``false`` or ``yes``/``no`` for flags, numbers, ``none`` where
            the field may be None, comma-separated numbers for tuples).

    Returns:
        The new options, validated by their class.

    Raises:
        OptionsError: an unknown field (the message lists the class's fields), a value that does
            not read as the field's kind, or one the class rejects.
    """
    return _override_nested(options, key.strip().split("."), text.strip(), key.strip())


def override_pairs(options: Any, pairs: Sequence[str]) -> Any:
    """``options`` with ``"KEY=VALUE"`` strings applied in turn (:func:`override_options`).

    Raises:
        OptionsError: a pair without ``=`` or key (the message lists the class's fields), or any
            error of :func:`override_options`.
    """
    from dataclasses import fields

    for pair in pairs:
        key, sep, text = str(pair).partition("=")
        if not sep or not key.strip():
            names = ", ".join(f.name for f in fields(options))
            raise OptionsError(f"{pair!r} is not KEY=VALUE; {type(options).__name__} has fields {names}")
        options = override_options(options, key, text)
    return options


def _override_nested(options: Any, path: list[str], text: str, key: str) -> Any:
    """A copy of a stage's options dataclass with the field at ``path`` read from ``text``."""
    import typing
    from dataclasses import fields, is_dataclass, replace

    cls = type(options)
    names = [f.name for f in fields(options)]
    name = path[0]
    if name not in names:
        raise OptionsError(f"unknown option {key!r}: {cls.__name__} has fields {', '.join(names)}")
    hint = typing.get_type_hints(cls)[name]
    current = getattr(options, name)
    if len(path) == 1:
        if _dataclass_in(hint) is not None:
            if text.lower() == "none" and type(None) in typing.get_args(hint):
                value = None  # a stage part switched off (walking.balance=none, walking.pid=none)
            else:
                raise OptionsError(
                    f"option {key!r} holds an options dataclass: set one of its fields "
                    f"({key}.FIELD=VALUE){' or none' if type(None) in typing.get_args(hint) else ''}"
                )
        else:
            value = _read_override(key, text, current, str(hint))
    else:
        if current is None:
            nested = _dataclass_in(hint)
            if nested is None:
                raise OptionsError(f"option {key!r}: {cls.__name__}.{name} holds no options dataclass")
            current = nested()
        if not is_dataclass(current):
            raise OptionsError(f"option {key!r}: {cls.__name__}.{name} holds no options dataclass")
        value = _override_nested(current, path[1:], text, key)
    try:
        return replace(options, **{name: value})
    except (ValueError, TypeError) as exc:
        raise OptionsError(f"option {key}={text!r}: {exc}") from None


def _dataclass_in(hint: Any) -> type | None:
    """The options dataclass an annotation names (``X`` or ``X | None``), else None."""
    import typing
    from dataclasses import is_dataclass

    for candidate in (hint, *typing.get_args(hint)):
        if isinstance(candidate, type) and is_dataclass(candidate):
            return candidate
    return None


_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


def _read_override(key: str, text: str, default: Any, annotation: str) -> Any:
    """One ``--policy`` value read as the kind of ``default`` (see ``with_overrides``)."""

    def numbers(part: str) -> tuple[float, ...]:
        return tuple(float(v) for v in part.split(",")) if part.strip() else ()

    try:
        if text.lower() == "none" and "None" in annotation:
            return None
        if isinstance(default, bool):
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError(f"not one of {_TRUE + _FALSE}")
            return text.lower() in _TRUE
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float) or (default is None and "float" in annotation):
            return float(text)
        if isinstance(default, str):
            return text
        if "tuple[tuple" in annotation:
            groups = tuple(numbers(group) for group in text.split(";") if group.strip())
            if any(len(g) != 3 for g in groups):
                raise ValueError("each ;-separated group needs 3 numbers (x [m], y [m], yaw [rad])")
            return groups
        if isinstance(default, tuple):
            values = numbers(text)
            if "..." not in annotation and len(values) != annotation.count("float"):
                raise ValueError(f"needs {annotation.count('float')} comma-separated numbers")
            return values
    except ValueError as exc:
        raise OptionsError(f"option {key}={text!r}: {exc}") from None
    raise OptionsError(f"option {key!r} cannot be set from text")  # pragma: no cover


@dataclass
class PolicyStatus:
    """What the pipeline is doing (for logs and evaluation; no ground truth).

    Attributes:
        phase: ``"looking"``, ``"walking"``, ``"arrived"`` or ``"stopped"`` (no safe path: the
            pair stands and tries a fresh plan every ``replan_period``).
        fused_poses: fused torso pose of each robot in the map frame [m, rad].
        plans: number of plans made (first plan and replans).
        plan_results: every ``PlanResult``.
        reason: why the pipeline stopped ("" otherwise).
        visual_valid: per robot, the last visual odometry frame was valid.
        vf_valid: the last visual-feedback frame was valid.
        sync_velocity: per robot, the chest correction sent to the controller (vx, vy, wz).
        repositions: moves a stopped pair made to plan again (``ScriptedPolicyOptions.backoff_moves``
            and ``scan_moves``).
        head_scans: head scans a stopped pair made (``ScriptedPolicyOptions.head_scan``).
        goal_shift: how far the planned goal lies from the task's [m] (``goal_shifts``).
    """

    phase: str = "looking"
    fused_poses: dict[str, np.ndarray] = field(default_factory=dict)
    plans: int = 0
    plan_results: list[Any] = field(default_factory=list)
    reason: str = ""
    visual_valid: dict[str, bool] = field(default_factory=dict)
    vf_valid: bool = False
    sync_velocity: dict[str, np.ndarray] = field(default_factory=dict)
    repositions: int = 0
    head_scans: int = 0
    goal_shift: float = 0.0


class ScriptedPolicy:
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

    # ------------------------------------------------------------------ set-up
    def reset(self, observations: dict[str, Any], calibration: dict[str, np.ndarray] | None = None) -> None:
        """Initialises every stage at the synchronised start (Sec. 4.3's reference image included).

        Args:
            observations: the first observations of both robots.
            calibration: per observer, a boolean mask of the other robot in its first head image
                (the paper's one-off background cut-out, Sec. 6.2); without it the visual feedback
                is off.
        """
        from baseline.locomotion.walking import WalkingController, with_hand_loads
        from baseline.perception.fusion import OdometryFusion
        from baseline.perception.mapping import MappingOptions, OccupancyMapper
        from baseline.perception.visual_odometry import VisualOdometry
        from baseline.sync.reflection import HandPoses, Reflection, pair_grasp_offsets

        o = self.options
        self.status = PolicyStatus()
        self.time = 0.0
        self.plan = None
        self.planner = None
        self._last_check = 0.0
        self._hold_until = -math.inf
        self._scan_start: float | None = None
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
        self._head_nominal = {a: float(self.walkers[a].posture[_HEAD_YAW]) for a in AGENTS}
        self.vo = {a: VisualOdometry(self.K, o.stage("visual_odometry")) for a in AGENTS}
        fusion = o.stage("fusion")
        self.fusion = {a: OdometryFusion(self.start[a], fusion) for a in AGENTS}
        mapping = o.stage("mapping")
        res = self.planner_options.lattice.resolution
        if mapping.resolution != res:
            mapping = MappingOptions(**{**mapping.__dict__, "resolution": res})
        centre = 0.5 * (np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0]) + self.goal[:2])
        n = int(math.ceil(o.map_size / res))
        self.mapper = OccupancyMapper((n, n), (centre[0] - 0.5 * n * res, centre[1] - 0.5 * n * res), mapping)
        ny, nx = self.mapper.shape
        xs = self.mapper.origin[0] + (np.arange(nx) + 0.5) * res
        ys = self.mapper.origin[1] + (np.arange(ny) + 0.5) * res
        self._cell_centres = np.meshgrid(xs, ys)
        self._traversed = np.zeros((ny, nx), dtype=bool)
        chest = {a: self.kinematics[a].chest(joints_to_full(observations[a]["joint_pos"])) for a in AGENTS}
        hands = {a: HandPoses(chest[a].left_hand, chest[a].right_hand) for a in AGENTS}
        grasp_r1, grasp_r2 = pair_grasp_offsets(hands["r1"], hands["r2"], geo.PELVIS_TO_TABLE_CENTRE)
        grasp = {"r1": grasp_r1, "r2": grasp_r2}
        self.reflection = {
            "r1": Reflection(grasp["r1"], grasp["r2"], o.stage("reflection")),
            "r2": Reflection(grasp["r2"], grasp["r1"], o.stage("reflection")),
        }
        self.visual_feedback = None
        if calibration is not None:
            self.visual_feedback = self._visual_feedback(observations, calibration, chest["r1"].camera)
        self._fused = {a: self.start[a].copy() for a in AGENTS}
        self._visual: dict[str, Any] = {a: None for a in AGENTS}
        self._vf_result: Any = None
        self._vf_recent: list[tuple[float, np.ndarray]] = []
        # Per robot, the last handover's map-to-odometry blend: (from, to, start time [s]).
        self._to_odom: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
        self._estimates = {a: None for a in AGENTS}
        self.status.fused_poses = dict(self._fused)

    def _visual_feedback(self, observations: dict, calibration: dict, camera: np.ndarray) -> Any:
        from baseline.perception.transforms import transform_from_pose2d
        from baseline.sync.mask import MaskBuilder
        from baseline.sync.visual_feedback import ReferencePlane, VisualFeedback

        obs = observations["r1"]
        mask = np.asarray(calibration["r1"], dtype=bool)
        ref = MaskBuilder().build(obs["rgb"], mask.astype(np.int32), [1])
        depth = self._depth(obs)
        plane = ReferencePlane.fronto_parallel(float(np.median(depth[ref.mask & (depth > 0)])))
        nominal = transform_from_pose2d(self.start["r2"])
        vf = VisualFeedback(ref, self.K, plane, camera, nominal, self.options.stage("visual_feedback"), depth)
        vf.calibrate(obs["rgb"])
        return vf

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
        self._aim_heads()
        actions = {}
        for a in AGENTS:
            rs, rv = sync[a]
            step = self.walkers[a].step(observations[a], chest_reflection=rs, chest_visual=rv)
            self._estimates[a] = step.estimate
            actions[a] = step.action
        self.time += self.control_dt
        if self.status.phase == "walking" and all(self.walkers[a].done for a in AGENTS):
            self.status.phase = "arrived"
        return actions

    def _perceive(self, observations: dict[str, Any], chest: dict[str, Any], fresh: bool) -> None:
        from baseline.perception.mapping import pair_footprints, pair_pixel_mask

        images = fresh and "rgb" in observations["r1"]
        depth = {a: self._depth(observations[a]) for a in AGENTS} if images else {}
        # While the heads turn, the frames feed the map only: the odometry rests on the encoders of
        # the standing robots, and the visual odometry and feedback take up again from their last
        # frames when the heads are back (their views unchanged).
        scanning = self._scan_start is not None
        if images:
            # The partner where the pair is now (robot 2 from the visual feedback's recent measure),
            # not only at the synchronised position: turning and bending, the partner leaves its
            # nominal place, and features on it would pull the visual odometry towards standing still.
            r1, r2 = self._pair_poses()
            r2_in_r1 = compose(inverse(r1), r2)
            partners = {"r1": r2_in_r1, "r2": inverse(r2_in_r1)}
        for a in AGENTS:
            obs = observations[a]
            visual = None
            if images and not scanning:
                margin = self.options.vo_mask_margin
                cam, height = chest[a].camera, chest[a].height
                vo_mask = pair_pixel_mask(depth[a], self.K, cam, height, partners[a], margin)
                visual = self.vo[a].update(obs["rgb"], depth[a], vo_mask)
                self.status.visual_valid[a] = bool(visual.valid)
            fused = self.fusion[a].update(self._encoder_pose(a, obs), visual, chest[a].camera)
            self._fused[a] = np.array(fused.pose, dtype=float)
        if images and not scanning and self.visual_feedback is not None:
            # A new frame replaces the last measurement; an invalid frame drops it.
            self._vf_result = self.visual_feedback.update(observations["r1"]["rgb"], chest["r1"].camera)
            self.status.vf_valid = bool(self._vf_result.valid)
            if self._vf_result.valid:
                self._vf_recent.append((self.time, np.array(self._vf_result.displacement, dtype=float)))
            horizon = self.time - self.options.vf_window
            self._vf_recent = [(t, d) for t, d in self._vf_recent if t >= horizon]
        self.status.fused_poses = {a: p.copy() for a, p in self._fused.items()}
        if not images:
            return
        poses = dict(zip(AGENTS, self._pair_poses(), strict=True))
        exclude = pair_footprints(poses["r1"], poses["r2"], margin=self.options.self_margin)
        for a in AGENTS:
            obs = observations[a]
            roll, pitch = (float(v) for v in obs["torso_rp"])
            cam = chest_in_world(poses[a], roll, pitch, chest[a].height) @ chest[a].camera
            self.mapper.update(depth[a], self.K, cam, exclude)

    def _depth(self, obs: dict[str, Any]) -> np.ndarray:
        """The camera's depth image as the policy uses it (``depth_median_px``)."""
        from baseline.perception.mapping import median_depth

        size = self.options.depth_median_px
        return median_depth(obs["depth"], size) if size else obs["depth"]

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
        """Robot 1's fused pose and robot 2's best estimate in the map frame.

        Robot 2 walks backward, where its own odometry is weakest; while the visual feedback sees
        it, robot 1's fused pose composed with the synchronised offset and the displacement
        measured over the last ``vf_window`` seconds places it better than robot 2's own fusion.
        """
        r1 = self._fused["r1"]
        vf = self._vf_result
        if vf is not None and vf.valid and self._vf_recent:
            shift = np.mean([d for _, d in self._vf_recent], axis=0)
            if self.options.pair_estimate == "mean":
                # Robot 2's own fused pose places robot 1 too, through the measured offset: the
                # two robots' estimates drift apart, and their mean halves independent drifts.
                offset = compose(self.start["r2"], shift)
                r1 = _mean_pose(r1, compose(self._fused["r2"], inverse(offset)))
            r2 = compose(compose(r1, self.start["r2"]), shift)
            source = self.options.robot2_yaw
            if source == "own":
                r2[2] = self._fused["r2"][2]
            elif source == "planned":
                r2[2] = wrap_angle(float(r1[2]) + self._planned_relative_yaw())
            return r1, r2
        return r1, self._fused["r2"]

    def _planned_relative_yaw(self) -> float:
        """Robot 2's yaw minus robot 1's on the plan now (the start's before a plan) [rad]."""
        if self.plan is None:
            return float(self.start["r2"][2])
        i = self._trajectory_index()
        return float(self.plan.robot2[i, 2] - self.plan.robot1[i, 2])

    def _costmap(self) -> Any:
        """The planner's costmap from the fused grid; the pair's own footprint is free space."""
        from baseline.perception.mapping import pair_footprints
        from baseline.planning import Costmap

        grid = self.mapper.grid()
        occupied = grid.occupied & ~self._traversed
        occupied &= ~self._footprint_cells(
            pair_footprints(*self._pair_poses(), margin=self.options.self_margin)
        )
        return Costmap(occupied, grid.resolution, tuple(grid.origin))

    def _mark_traversed(self) -> None:
        """Where the pair stands is free space: it cannot hold an obstacle (static obstacles)."""
        from baseline.perception.mapping import pair_footprints

        self._traversed |= self._footprint_cells(pair_footprints(*self._pair_poses(), margin=0.0))

    def _footprint_cells(self, footprints: Any) -> np.ndarray:
        """Grid cells whose centres lie in any footprint (tested in the pair's bounding window)."""
        out = np.zeros(self._traversed.shape, dtype=bool)
        xs, ys = self._cell_centres
        res = self.mapper.options.resolution
        x0, y0 = self.mapper.origin
        ny, nx = out.shape
        for fp in footprints:
            r = 0.5 * math.hypot(fp.length, fp.width)
            c0, c1 = int(max((fp.x - r - x0) / res, 0)), int(min((fp.x + r - x0) / res + 1, nx))
            r0, r1 = int(max((fp.y - r - y0) / res, 0)), int(min((fp.y + r - y0) / res + 1, ny))
            if c0 < c1 and r0 < r1:
                out[r0:r1, c0:c1] |= fp.contains(xs[r0:r1, c0:c1], ys[r0:r1, c0:c1])
        return out

    def _plan_or_replan(self) -> None:
        from baseline.planning import first_collision

        phase = self.status.phase
        if phase == "arrived":
            self._correct_arrival()
            return
        if phase == "looking":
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
        if phase == "stopped":  # standing still: resume as soon as a safe path exists again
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

    def _correct_arrival(self) -> None:
        """Arrived where the estimate says the table is off the goal: walk the rest straight.

        The lattice ends a plan on its own cells and headings, and the controllers walk it on leg
        odometry between hand-overs, so the pair can stop short of the goal although the fused
        pose knows it. Up to ``arrival_corrections`` times, the table's estimated pose is
        interpolated straight to the goal (when that sweep is free in the costmap), else planned
        afresh.
        """
        from baseline.planning import first_collision
        from baseline.planning.trajectory import direct_trajectory

        if self._corrections >= self.options.arrival_corrections:
            return
        table = self.table_estimate()
        dist = float(np.hypot(*(table[:2] - self.plan_goal[:2])))
        yaw = abs(math.remainder(float(table[2] - self.plan_goal[2]), math.tau))
        if dist <= self.options.arrival_tolerance[0] and yaw <= self.options.arrival_tolerance[1]:
            return
        self._corrections += 1
        self._last_check = self.time
        o = self.planner_options
        direct = direct_trajectory(tuple(table), tuple(self.plan_goal), o.footprint, o.trajectory)
        if first_collision(direct, self._costmap(), o.footprint, 0) is not None:
            self._plan_fresh()
            return
        self._follow(direct, 0.0, continuing=False)
        self.status.phase = "walking"

    def _check_tilt(self, observations: dict[str, Any]) -> None:
        """The safety reflex: walking, a torso tilt beyond ``tilt_stop`` stops the pair."""
        limit = self.options.tilt_stop
        if limit is None or self.status.phase != "walking":
            return
        tilt = max(float(np.max(np.abs(observations[a]["torso_rp"]))) for a in AGENTS)
        if tilt > limit:
            self._stop(f"torso tilt {tilt:.3f} rad beyond {limit} rad: standing {self.options.tilt_hold} s")
            self._hold_until = self.time + self.options.tilt_hold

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
        self.status.phase = "walking"
        self.status.reason = ""

    def _choose_plan_goal(self) -> None:
        """The goal the planner aims at: the task's, or the nearest free pose around it.

        Each fresh plan asks the planner (``LatticePlanner.free_goal_near``, ``goal_shifts``): a goal
        with a mapped cell under its footprint is replaced by the free pose 2.5 or 5 cm from it, and
        the task goal comes back as soon as its footprint is free.
        """
        shifts = self.options.goal_shifts
        self.plan_goal, self.status.goal_shift = self.planner.free_goal_near(self.goal, shifts)

    def _reposition(self, costmap: Any, moves: Any) -> bool:
        """A stopped pair that cannot plan walks the table straight to a nearby pose and tries again.

        Two cases (``backoff_moves``, ``scan_moves``): the pair's footprint touches an obstacle,
        so no plan can start there (a stop close to an obstacle that moved onto the path, or one
        the cameras saw late); or no path exists on the map, which may still hold obstacles
        where the cameras have not looked again (an obstacle's old place after it moved): turning
        shows them that part of the room. The table's estimated pose is moved by each move in turn
        (in its own frame); the first straight sweep that stays clear (but for its first samples,
        while it leaves an obstacle) is walked, and a fresh plan follows once it is done (the pair
        stays in the ``stopped`` phase meanwhile). At most ``reposition_attempts`` per episode.

        Returns:
            Whether a move was started.
        """
        from baseline.planning import first_collision
        from baseline.planning.trajectory import direct_trajectory

        if self.status.repositions >= self.options.reposition_attempts:
            return False
        o = self.planner_options
        table = self.table_estimate()
        for move in moves:
            target = compose(table, np.asarray(move, dtype=float))
            direct = direct_trajectory(tuple(table), tuple(target), o.footprint, o.trajectory)
            # Collisions are allowed only on the first samples, while it leaves the obstacle.
            j, hit = 0, first_collision(direct, costmap, o.footprint, 0)
            while hit is not None and hit.index == j and j + 1 < len(direct):
                j += 1
                hit = first_collision(direct, costmap, o.footprint, j)
            if hit is not None:
                continue
            self.status.repositions += 1
            self._follow(direct, 0.0, continuing=False)
            delay, _ = self.walkers["r1"].handover()
            self._hold_until = self.time + delay + float(direct.times[-1]) + 1.0
            self.status.reason += f"; moving the table by {tuple(float(v) for v in move)}"
            return True
        return False

    def _scan_heads(self) -> bool:
        """A stopped pair with no path turns both heads through ``head_scan`` and plans again.

        The stand is held meanwhile (``_hold_until``); :meth:`_aim_heads` sets the heads' yaw in
        the controllers' posture references, and the mapper and odometry take the camera from
        the encoders as always. At most ``head_scans`` per episode.

        Returns:
            Whether a scan was started.
        """
        o = self.options
        if not o.head_scan or self.status.head_scans >= o.head_scans or self._scan_start is not None:
            return False
        self.status.head_scans += 1
        self._start_head_scan()
        self.status.reason += "; turning the heads"
        return True

    def _start_head_scan(self) -> None:
        """Starts turning the heads through ``head_scan`` now and holds the stand until it ends."""
        o = self.options
        self._scan_start = self.time
        self._hold_until = self.time + o.head_scan_dwell * (len(o.head_scan) + 1)

    def _aim_heads(self) -> None:
        """During a head scan, the heads' yaw reference of this tick (then back to the nominal)."""
        if self._scan_start is None:
            return
        o = self.options
        k = int((self.time - self._scan_start) / o.head_scan_dwell)
        yaw = float(o.head_scan[k]) if k < len(o.head_scan) else 0.0
        for a in AGENTS:
            self.walkers[a].posture[_HEAD_YAW] = self._head_nominal[a] + yaw
        if k > len(o.head_scan):
            self._scan_start = None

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
        """Hands each robot its pelvis trajectory, from now on, in its controller's frame.

        Map -> the controller's odometry (``E F^-1``: estimate and best pose agree now), then into
        the controller's commanded frame (``command_from_odometry``), so that the footsteps close
        the loop on where the robot really is. The controllers take a trajectory over
        ``handover()`` from now, executing the old one meanwhile when walking: the new one is
        handed from the plan state due then, so that the plan's clock runs on without a jump back.

        Args:
            trajectory: the plan's timed trajectory (map frame).
            already: the plan time that is due now [s].
            continuing: the controllers are executing this trajectory's time line (a retrack, a
                spliced replan); False for a fresh plan, which starts where the robots stand.
        """
        self.plan = trajectory
        delay, spliced = self.walkers["r1"].handover()
        times = trajectory.times
        first = already + (delay if spliced and continuing else 0.0)
        keep = times >= min(first, float(times[-1])) - 1e-9
        self._plan_start = self.time + delay - float(times[keep][0])
        start = self.time + delay
        best = dict(zip(AGENTS, self._pair_poses(), strict=True))
        lead = None
        for a, poses in (("r1", trajectory.robot1), ("r2", trajectory.robot2)):
            walker, est = self.walkers[a], self._estimates[a]
            if est is None:
                local = poses[keep] - poses[keep][0]
            else:
                to_odom = compose(est.torso_planar, inverse(best[a]))
                blend = self.options.correction_time
                held = self._to_odom.get(a)
                if continuing and spliced and held is not None and blend > 0:
                    # The map-to-odometry correction accumulated since the last handover is
                    # brought in along the trajectory over ``correction_time``, not at once.
                    old = self._correction_due(held, start, blend)
                    w = np.clip((times[keep] - times[keep][0]) / blend, 0.0, 1.0)
                    d = _pose_step(old, to_odom)
                    maps = old[None, :] + w[:, None] * d[None, :]
                else:
                    old = to_odom
                    maps = np.repeat(to_odom[None, :], int(keep.sum()), axis=0)
                self._to_odom[a] = (old, to_odom, start)
                local = walker.commands_from_odometry(_compose_rows(maps, poses[keep]), est)
            walker.set_trajectory(times[keep] - times[keep][0], local, lead=lead)
            if self.options.mirrored_gait and walker.lead is not None:
                # Facing each other, robot 2 leads with the foot on robot 1's lead side of the
                # world: both shift their weight the same way, and the pair sways as one.
                lead = "right" if walker.lead == "left" else "left"

    def _correction_due(
        self, held: tuple[np.ndarray, np.ndarray, float], at: float, blend: float
    ) -> np.ndarray:
        """The map-to-odometry correction a handover's blend has reached at ``at`` [s].

        With ``correction_carry`` off, the blend's target (the versions before it): a handover
        every ``replan_period`` then brings each correction in within a period, whatever
        ``correction_time`` says.
        """
        base, target, start = held
        if not self.options.correction_carry:
            return target
        w = min(max((at - start) / blend, 0.0), 1.0)
        return base + w * _pose_step(base, target)

    def _stop(self, reason: str) -> None:
        """Stand still.

        Walking, at the executed trajectory's pose due when the footprints being kept are stepped
        (the controllers keep those, Sec. 5.2); otherwise where the robots are commanded now. Already
        stopped, keep standing (a new hold would splice the kept footsteps again).
        """
        already = self.status.phase == "stopped"
        walking = self.status.phase == "walking" and self.plan is not None
        self.status.phase = "stopped"
        self.status.reason = reason
        if already:
            return
        delay, spliced = self.walkers["r1"].handover()
        if walking and spliced:
            # Where the trajectory being executed is due when the kept footprints are stepped.
            holds = {a: self.walkers[a].trajectory_torso(self.walkers[a].time + delay) for a in AGENTS}
        else:
            holds = {a: self.walkers[a].commanded_torso() for a in AGENTS}
        for a in AGENTS:
            self.walkers[a].set_trajectory(np.array([0.0, 2.0]), np.stack([holds[a], holds[a]]))

    def _synchronise(self, chest: dict[str, Any]) -> dict[str, tuple]:
        from baseline.sync.reflection import HandPoses, object_from_hands

        mode = self.options.sync
        out: dict[str, tuple] = {a: (None, None) for a in AGENTS}
        if mode == "none" or self.status.phase != "walking":
            return out
        # The table in each chest frame from that robot's hands (Eq. 8), once per robot.
        hands = {a: HandPoses(chest[a].left_hand, chest[a].right_hand) for a in AGENTS}
        table_in = {a: object_from_hands(hands[a], self.reflection[a].grasp_i) for a in AGENTS}
        vf = self._vf_result
        self._visual = {a: None for a in AGENTS}
        if vf is not None and vf.valid and mode == "reflection+visual":
            self._visual = {"r1": np.array(vf.velocity_observer), "r2": np.array(vf.velocity_observed)}
        visual = self._visual
        for a, b in (("r1", "r2"), ("r2", "r1")):
            r = self.reflection[a].update_objects(table_in[a], table_in[b], self._fused[a], self._fused[b])
            out[a] = (np.array(r.velocity), visual[a])
            self.status.sync_velocity[a] = out[a][0]
        return out
