"""The scripted pipeline's options: the policy's own and each stage's (``default_stage_options``).

The reasons and measurements behind the defaults are in ``docs/decisions.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from baseline.errors import OptionsError
from baseline.policy.overrides import read_override
from envs.options_io import field_hints, from_mapping, path_mapping

if TYPE_CHECKING:
    from baseline.locomotion.walking import WalkingOptions
    from baseline.perception.fusion import FusionOptions
    from baseline.perception.mapping import MappingOptions
    from baseline.perception.visual_odometry import VisualOdometryOptions
    from baseline.planning import InflationOptions, PlannerOptions
    from baseline.sync.reflection import ReflectionOptions
    from baseline.sync.visual_feedback import VisualFeedbackOptions

SYNC_MODES = ("none", "reflection", "reflection+visual")
"""Synchronisation modes: no correction, reflection only (the paper's earlier method), both."""
ROBOT2_YAW = ("planned", "visual", "own")
"""Sources of robot 2's yaw while the visual feedback places it (``ScriptedPolicyOptions.robot2_yaw``)."""
PAIR_ESTIMATES = ("robot1", "mean")
"""How the pair's pose is estimated (``ScriptedPolicyOptions.pair_estimate``)."""
STAGES = (
    "planner",
    "inflation",
    "walking",
    "mapping",
    "visual_odometry",
    "fusion",
    "reflection",
    "visual_feedback",
)
"""The fields of :class:`ScriptedPolicyOptions` that hold a stage's options dataclass."""


def default_stage_options(stage: str) -> Any:
    """The options a stage runs with when its ``ScriptedPolicyOptions`` field is None.

    The pipeline's choices where they differ from the stage's own defaults (each measured, see
    ``docs/decisions.md``, section "Pipeline"):

    - ``planner``: a budget of 150 000 expansions per (re)plan, no wall-clock limit (an episode is
      the same on any machine); the goal's heuristics kept over up to 400 cells that got cheaper
      (the mapped costmap flickers at obstacle edges); paths timed at 0.06 m/s, 0.03 m/s sideways
      and 0.3 rad/s, below the footsteps' limits, so that the feedback on top of the plan has room;
      no relative angles (``lattice.joint_limit_steps=0``): the arms hold the table in the walking
      frame (``walking.hand_task=False``), so the pair turns as one rigid body and a plan that
      bends it at the grasps cannot be followed.
    - ``inflation``: the costmap's own defaults (a linear gradient over 0.10 m).
    - ``walking``: ``hand_task=False``: the arms hold their posture and follow the torso.
    - ``mapping``: an obstacle band from 0.12 m and ground up to 0.05 m (a degree of camera pitch
      is 3.5 cm of height at 2 m: the walking sway must not turn floor into obstacles); log-odds
      cells. The policy sets the resolution to the planner's.
    - ``visual_odometry``: the forward-backward check at 2 px and each pose refined against the
      depth (``depth_weight=3.0``).
    - ``fusion``: a visual frame that disagrees with the encoders' motion since the last frame by
      more than 15 mm or 30 mrad is dropped (a wrong PnP solution).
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
        from baseline.planning.lattice import LatticeOptions
        from baseline.planning.trajectory import TrajectoryOptions

        return PlannerOptions(
            lattice=LatticeOptions(joint_limit_steps=0),
            time_limit=math.inf,
            max_expansions=150_000,
            heuristic_shrink_tolerance=400,
            trajectory=TrajectoryOptions(v1_max=0.06, v2_max=0.06, omega_max=0.3, lateral_max=0.03),
        )
    if stage == "inflation":
        from baseline.planning import InflationOptions

        return InflationOptions()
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


def _stage_default(stage: str) -> Any:
    """The factory of a stage field's default (``default_stage_options``)."""
    return default_stage_options(stage)


@dataclass(frozen=True)
class ScriptedPolicyOptions:
    """Options of the scripted pipeline.

    Attributes:
        sync: one of ``SYNC_MODES``.
        map_size: side of the square occupancy grid, centred between start and goal [m].
        look_frames: camera frames mapped before the first plan.
        replan_period: interval between checks of the remaining trajectory against the map [s].
        retrack: every ``replan_period`` with no collision ahead, hand the rest of the plan to the
            controllers again from the current best poses, so that the fused odometry's
            corrections and the visual feedback's measure of robot 2 reach the footsteps (Sec.
            5.2's deformation with the next footprints kept), not only the chest tasks.
        vf_window: robot 2's place comes from the mean of the valid visual-feedback displacements
            of the last ``vf_window`` seconds (one frame's measure jitters by centimetres) [s].
        pair_estimate: the pair's pose (planning, handovers, arrival): ``"robot1"`` (robot 1's
            fused pose, robot 2 placed from it by the visual feedback) or ``"mean"`` (robot 1
            midway between its own fused pose and the one robot 2's fusion implies through the
            visual feedback's measured offset; robot 2 placed from that): independent drifts
            halve.
        robot2_yaw: where robot 2's yaw comes from while the visual feedback places it:
            ``"visual"`` (the visual feedback's measured displacement, as its position),
            ``"planned"`` (robot 1's fused yaw plus the plan's relative yaw now) or ``"own"``
            (robot 2's own fused yaw). Without the measured yaw nothing brings robot 2 back when
            it turns off the plan.
        correction_time: on a replan, the correction between the map and each controller's
            odometry accumulated since the last handover is brought in along the new trajectory
            over this plan time, not at once [s]; 0: at once.
        correction_carry: a handover's blend starts from the correction the previous handover's
            blend has reached when the new trajectory takes over (True), or from that blend's
            target (False: with a handover every second, each correction then comes in within
            about a second, whatever ``correction_time`` says).
        mirrored_gait: robot 2 starts walking with the foot opposite to robot 1's (the same side
            of the world, as they face each other), so that their lateral sways are in phase.
        vo_mask_margin: margin around the partner's and the table's footprints hidden from the
            visual odometry [m].
        arrival_tolerance: ``(distance [m], yaw [rad])`` of the estimated table pose from the goal
            beyond which an arrived pair walks the rest (straight, else a fresh plan).
        arrival_corrections: most such corrections per episode.
        goal_shifts: when a mapped cell lies under the goal's footprint, a fresh plan aims at the
            free pose this far from the goal [m] (each in turn, eight directions); keep them below
            the env's goal tolerance (0.10 m). () never.
        stop_horizon: a failed replan stops the pair only when the foreseen collision on the
            current path is at most this far ahead in plan time [s].
        stopped_budget_scale: a fresh plan while the pair stands stopped gets this many times the
            online budget (time limit and expansions): the robots wait for it, as they wait for
            the paper's external computer.
        backoff_moves: table moves ``(dx, dy, dyaw)`` in its own frame [m, m, rad] tried in turn
            when a stopped pair's footprint touches an obstacle (no plan can start there); the
            first straight sweep out of it that stays clear is walked, then it plans afresh.
        scan_moves: table moves tried in turn when a stopped pair finds no path on its map (the
            map may still hold an obstacle's old place, which the cameras would see again once the
            pair turned towards it).
        reposition_attempts: most such moves (back-offs and scans) per episode.
        head_scan: head yaw angles [rad], from the nominal, that both robots look at in turn when
            a stopped pair finds no path on its map and no scan move was walked: turning the heads
            shows a moved obstacle's old place without moving the table. Empty: no head scan.
        head_scan_dwell: time at each angle of ``head_scan`` (and back at the nominal) [s].
        head_scans: most head scans per episode.
        initial_head_scan: before the first plan, turn the heads through ``head_scan`` once (not
            counted in ``head_scans``): the cameras look along the pair's axis, so obstacles beside
            the table are otherwise mapped late or never.
        self_margin: margin around the pair's footprint whose depth points are not mapped, and
            that is cleared from the planner's map: the pair stands there [m].
        encoder_odometry: what the fusion takes as encoder odometry: ``"estimator"`` (the walking
            controller's floating-base estimate: leg kinematics, FSRs and gyro-integrated yaw) or
            ``"firmware"`` (the robot's own leg odometry observation, whose yaw drifts when the feet
            spin).
        payload_mass: mass of the carried table, known to the controllers (a quarter at each of
            the four hands) [kg].
        tilt_stop: walking, a torso roll or pitch beyond this (the IMU's estimate) stops the pair
            (a safety reflex) [rad]; None: off.
        tilt_hold: after such a stop, the pair stands this long before it plans again [s].
        depth_median_px: a median filter over this many pixels square (3 or 5; 0: none) on each
            head camera's depth image before the policy uses it (mapping, the visual odometry and
            its mask, the visual feedback's reference).
        planner: ARA* options (``baseline.planning.PlannerOptions``).
        inflation: the planner's costmap inflation around mapped obstacles
            (``baseline.planning.InflationOptions``).
        walking: walking controller options (``WalkingOptions``).
        mapping: occupancy mapping options (``MappingOptions``; its resolution is set to the
            planner's).
        visual_odometry: ``VisualOdometryOptions``.
        fusion: ``OdometryFusion``'s ``FusionOptions``.
        reflection: ``ReflectionOptions``.
        visual_feedback: ``VisualFeedbackOptions``.

    A stage field defaults to ``default_stage_options(STAGE)`` (None given stands for it too);
    ``with_overrides`` sets fields from text (``walking.gait.zmp_inset``).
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
    planner: PlannerOptions = field(default_factory=lambda: _stage_default("planner"))
    inflation: InflationOptions = field(default_factory=lambda: _stage_default("inflation"))
    walking: WalkingOptions = field(default_factory=lambda: _stage_default("walking"))
    mapping: MappingOptions = field(default_factory=lambda: _stage_default("mapping"))
    visual_odometry: VisualOdometryOptions = field(default_factory=lambda: _stage_default("visual_odometry"))
    fusion: FusionOptions = field(default_factory=lambda: _stage_default("fusion"))
    reflection: ReflectionOptions = field(default_factory=lambda: _stage_default("reflection"))
    visual_feedback: VisualFeedbackOptions = field(default_factory=lambda: _stage_default("visual_feedback"))

    def __post_init__(self) -> None:
        for name in STAGES:  # None stands for the pipeline's choice
            if getattr(self, name) is None:
                object.__setattr__(self, name, default_stage_options(name))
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
        """A stage's options (the field's value) by name.

        Args:
            name: one of :data:`STAGES`.

        Raises:
            OptionsError: an unknown stage.
        """
        if name not in STAGES:
            raise OptionsError(f"unknown policy stage {name!r}; valid stages: {', '.join(STAGES)}")
        return getattr(self, name)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ScriptedPolicyOptions:
        """Options from a YAML file of (nested) fields over the defaults (``configs/baseline/``).

        Read by :func:`envs.options_io.from_mapping`, the env's reader: each stage's mapping
        applies to the pipeline's choice for that stage, and a value of the wrong kind or an
        unknown key fails naming the valid ones.

        Raises:
            OptionsError: a file that does not exist or is not YAML, an unknown key, or a bad
                value (the message names the file).
        """
        import yaml

        try:
            data = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise OptionsError(f"policy options file {path}: {exc}") from None
        return from_mapping(cls(), data, f"policy options file {path}", OptionsError)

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
                values[head] = from_mapping(start, path_mapping(start, rest, text, OptionsError, key),
                                            f"option {key}={text!r}", OptionsError)  # fmt: skip
                continue
            if rest:
                raise OptionsError(f"policy option {head!r} has no fields; valid keys: {valid}")
            values[key] = read_override(key, text, getattr(self, key), field_hints(type(self))[key])
        return replace(self, **values)
