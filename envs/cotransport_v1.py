"""``cotransport_v1``: two simulated Nao H25 humanoids carry a table through a cluttered room.

Description
    A PettingZoo *parallel* environment. Two Naos (MuJoCo, full dynamics: they walk on their own
    legs, driven only through their position servos) hold a 600 x 300 mm table between them, both
    hands welded to its handles, and must carry it to a goal pose through the obstacles of a map.
    Agent ``r1`` is the paper's robot 1: it faces the direction of travel at the start and walks
    forward; ``r2`` (robot 2) faces it across the table and walks backward. With ``robots=1`` a
    single Nao (``r1``) stands alone, without the table, for walking experiments.

Action space (per agent)
    ``Box(25,)``: joint position targets [rad] of the 25 actuated joints in
    ``envs.robot.ACTUATED_JOINT_NAMES`` order (HeadYaw, HeadPitch, LHipYawPitch, LHipRoll,
    LHipPitch, LKneePitch, LAnklePitch, LAnkleRoll, RHipRoll, RHipPitch, RKneePitch, RAnklePitch,
    RAnkleRoll, LShoulderPitch, LShoulderRoll, LElbowYaw, LElbowRoll, LWristYaw, LHand,
    RShoulderPitch, RShoulderRoll, RElbowYaw, RElbowRoll, RWristYaw, RHand), bounded by the joint
    limits. RHipYawPitch follows LHipYawPitch (one motor on the real robot). One ``step`` is one
    10 ms control tick (100 Hz, the Nao's joint-control rate) made of ``substeps`` physics steps;
    targets are ramped linearly across them (``interpolate_targets``). Values outside the limits
    are clipped; a NaN or infinite value, a wrong shape or an unknown agent raises ``ValueError``
    (``envs.errors.ActionError``) naming the agent and the problem, before anything is applied:
    the env stays usable. An agent missing from the action dict holds its previous targets.

Observation space (per agent, a ``Dict``: only what a real Nao with a head RGB-D camera has)
    * ``joint_pos`` (25,) encoder angles [rad], ``joint_vel`` (25,) [rad/s] (noise: faults).
    * ``gyro`` (3,) [rad/s], ``accel`` (3,) [m/s^2] in the torso IMU frame; ``torso_rp`` (2,)
      the IMU's roll and pitch estimate [rad].
    * ``fsr`` (8,) foot forces [N]: left foot front-left, front-right, rear-left, rear-right,
      then the right foot.
    * ``odometry`` (3,) firmware-style leg odometry ``(x, y, yaw)`` of the torso [m, rad], in the
      robot's odometry frame (its torso pose at reset); it drifts and is blind to slip.
    * ``goal`` (3,) the goal pose of the table centre (pair) or of the torso (single robot) in
      that odometry frame [m, rad].
    * with ``cameras=True``: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 [m] (0: no return,
      outside ``depth_range``), and ``frame_fresh`` (0/1): 1 on the tick a new frame arrived,
      0 while the last frame is held (frames come at ``camera_rate_hz``, default 15 Hz). By
      default a frame shows the state of the tick that delivers it; ``camera_latency_ticks=k``
      delivers it k ticks (k x 10 ms) after its capture, drawn meanwhile on a worker thread
      (bit-identical frames, delayed; the frame at reset is never delayed).
    ``envs.wrappers.FlattenObservation`` flattens the proprioceptive part for RL.

State
    ``state()`` (``state_space``, float64): per robot the torso position (3), quaternion
    (w, x, y, z) (4), linear and angular velocity (6), 26 joint angles and 26 joint velocities;
    then the table's position, quaternion and velocities (13). Privileged: for metrics and
    centralised critics, never a policy input of the baseline.

Rewards (shared by both agents; every term in ``infos[agent]["reward_terms"]``)
    ``progress`` (table centre's approach to the goal this step), ``sync`` (minus the pair's
    planar relative-pose error), ``tilt`` (minus the table tilt), ``collision`` (minus one per step
    in contact with an obstacle or a wall), ``fall`` (minus one on a fall), ``effort`` (minus the
    summed squared servo torques); each scaled by ``RewardScales``; the reward is their sum.

Starting state
    The pair in its nominal carrying posture at the map's start (the table centre's pose), hands
    welded to the handles, at rest. ``start_jitter=(dx, dy, dtheta)`` offsets that pose uniformly
    within those bounds (world frame) [m, m, rad], moving the pair rigidly about the table centre,
    and ``posture_jitter`` offsets every actuated joint's angle and servo target uniformly within
    +-that [rad]; both are drawn from the reset seed, again if a draw would put the pair into an
    obstacle. Each robot's odometry frame is its torso pose at reset.

Per-episode options (``reset(seed, options)``)
    ``options`` may override, for one episode, the keys of ``envs.config.EPISODE_OPTIONS``:
    ``start_jitter``, ``posture_jitter``, ``faults`` (a mapping merged over the env's fault
    options: slip windows and friction, camera blackouts, moved obstacles and their speed, noise
    levels, depth-edge dropout, pushes on the torsos), ``gyro_noise_std``, ``accel_noise_std`` and
    ``angle_noise_std``. They are validated as the constructor's are; an unknown key or a bad
    value raises ``ConfigError`` naming the valid keys before anything changes, and the env stays
    usable. Any number of the fault options may be a ``(low, high)`` range, drawn uniformly at
    each reset. ``envs.fault_sets`` has named sets (``realistic``: the paper's hardware's sensor
    noise, with sources). Everything random in an episode (jitter, fault draws, sensor noise)
    comes from the reset seed's generator: the same seed and options give a bitwise identical
    episode on the same machine and packages.

Episode end
    Terminated when the table is delivered: its centre within ``goal_tolerance`` and
    ``goal_yaw_tolerance`` of the goal while both robots stand still (torso speed under
    ``settle_speed``, yaw rate under ``settle_yaw_rate``; ground truth) for ``settle_time``, with
    no contact with an obstacle meanwhile (``goal_reached``); when a robot falls (torso under
    ``fall_height`` or tilted over ``fall_tilt``); when a grasp breaks (a hand weld gap over
    ``grasp_break_distance``: the welds are then released); or on a collision with an obstacle or
    a wall (``terminate_on_collision``). Truncated after ``max_cycles`` ticks.
    ``infos[agent]["termination"]`` names the cause.

Infos (ground truth, deterministic; for metrics only)
    ``sync_error`` (x, y, yaw of robot 2 in robot 1's frame minus the nominal), ``table_tilt``,
    ``hand_drift`` (largest weld gap), ``distance_to_goal``, ``yaw_to_goal``, ``robot_collision``,
    ``table_collision``, ``fallen``, ``torso_pose`` (world), ``table_pose`` (world), ``time``,
    ``goal_entry_time`` (when the table centre first came within the goal's tolerances [s];
    None before), ``settled_time`` (how long the pair has stood still there so far [s]).

Arguments:
    See ``envs.config.CotransportOptions`` (every option, with units); YAML files in
    ``configs/env/`` override the defaults: ``parallel_env(config="configs/env/default.yaml")``.

Version history
    * v1 (2026-12-22): settled delivery: ``goal_reached`` needs the pair to stand still within
      the tolerances for ``settle_time`` (2 s); v0 ended the episode on the first tick the table
      centre came within them, while the pair still walked. New: ``start_jitter``,
      ``posture_jitter``, per-episode ``reset`` options, fault ranges drawn per reset, moved
      obstacles that slide (``obstacle_speed``) and halt short of the pair
      (``obstacle_clearance``), missing depth returns at depth edges (``depth_edge_dropout``),
      the infos ``goal_entry_time`` and ``settled_time``. Defaults otherwise unchanged.
      Fixed in v1 (2026-12-22): depth noise is applied to returns only; before, a pixel beyond
      ``depth_range`` (the renderer's far plane, 359 m) could be pushed into the range by the
      quadratic noise (~1 % of such pixels at ``depth_noise_std`` 0.0015), scattering false
      obstacle points over the map.
    * v1, later (additive, defaults unchanged): the fault ``pushes``, horizontal forces on the
      torsos in directions drawn from the reset seed.
    * v0: first release. Later, without changing the default observations: the options
      ``camera_latency_ticks`` and ``camera_threads`` (head views drawn on worker threads).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import replace
from typing import Any, NamedTuple

import mujoco
import numpy as np
from gymnasium import spaces
from numba import njit
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from envs import geometry as geo
from envs.config import RENDER_MODES, CotransportOptions, FaultOptions, with_episode_options
from envs.depth_model import observed_depth
from envs.errors import ActionError, ConfigError
from envs.randomisation import (
    draw_faults,
    draw_posture_offset,
    draw_pushes,
    draw_start_offset,
    rotate_about,
)
from envs.robot import ACTUATED_JOINT_NAMES, CAMERA_WIDTH, joint_limits
from envs.scene import Scene, SceneOptions, build_scene, robot_start_poses, weld_gap_sensors
from envs.se2 import relative
from envs.sensors import (
    ODOMETRY_STATE,
    SWITCH_RATIO,
    CameraRig,
    CameraWorker,
    leg_chains,
    planar_from_matrix,
    proprio_kernel,
)

AGENTS = ("r1", "r2")
"""Agent names: the paper's robot 1 (walks forward at the start) and robot 2."""
N_ACTIONS = len(ACTUATED_JOINT_NAMES)
PROPRIO_SLICES = (
    ("joint_pos", slice(0, 25)),
    ("joint_vel", slice(25, 50)),
    ("gyro", slice(50, 53)),
    ("accel", slice(53, 56)),
    ("torso_rp", slice(56, 58)),
    ("fsr", slice(58, 66)),
    ("odometry", slice(66, 69)),
    ("goal", slice(69, 72)),
)
PROPRIO_SIZE = 72
REWARD_TERMS = ("progress", "sync", "tilt", "collision", "fall", "effort")
"""Names of the reward terms, in ``infos[agent]["reward_terms"]``."""


# Layout of ``_truth_kernel``'s output after the poses (robots * 3 torso, then 3 table numbers).
T_DISTANCE, T_YAW, T_SYNC, T_TILT, T_DRIFT, T_TABLE_HIT, T_EFFORT, T_DIVERGED, T_ROBOTS = (
    0, 1, 2, 5, 6, 7, 8, 9, 10
)  # fmt: skip


@njit(cache=True)
def _truth_kernel(  # long: one compiled (numba) loop
    xpos: np.ndarray,
    xmat: np.ndarray,
    sensordata: np.ndarray,
    qpos: np.ndarray,
    force: np.ndarray,
    contacts: np.ndarray,
    ncon: int,
    solid: np.ndarray,
    owner: np.ndarray,
    bodies: np.ndarray,
    table: bool,
    weld_index: np.ndarray,
    weld_anchor: np.ndarray,
    params: np.ndarray,
) -> np.ndarray:
    """The ground truth of one instant in one compiled call (``GroundTruth``'s numbers).

    Args:
        xpos: ``data.xpos``.
        xmat: ``data.xmat``.
        sensordata: ``data.sensordata`` (the weld-gap sensors).
        qpos: ``data.qpos`` (checked for NaN and infinities).
        force: ``data.actuator_force`` (the effort).
        contacts: ``data.contact.geom``; the first ``ncon`` rows are the contacts.
        ncon: number of contacts.
        solid: per geom, 1 for an obstacle or a wall.
        owner: per geom, 0 none, 1 robot 1, 2 robot 2, 3 the table.
        bodies: the torsos, then the table when ``table``.
        table: the pair carries the table.
        weld_index: (k, 3) sensordata indices of the grippers in the table frame.
        weld_anchor: (k, 3) the welds' anchors in the table frame.
        params: goal x, y, yaw; fall height; fall tilt; nominal torso distance.

    Returns:
        Poses (robots torsos, then the table or torso 1) (x, y, yaw), then the ``T_*`` entries,
        robot collisions and falls per robot (0/1).
    """
    n = bodies.shape[0] - (1 if table else 0)
    base = 3 * n + 3
    out = np.zeros(base + T_ROBOTS + 2 * n)
    for k in range(bodies.shape[0]):
        b = bodies[k]
        out[3 * k] = xpos[b, 0]
        out[3 * k + 1] = xpos[b, 1]
        out[3 * k + 2] = math.atan2(xmat[b, 3], xmat[b, 0])
    if not table:
        out[3 * n : 3 * n + 3] = out[0:3]
    tx, ty, tyaw = out[3 * n], out[3 * n + 1], out[3 * n + 2]
    out[base + T_DISTANCE] = math.hypot(tx - params[0], ty - params[1])
    out[base + T_YAW] = abs((tyaw - params[2] + math.pi) % (2 * math.pi) - math.pi)
    if n == 2:  # robot 2 in robot 1's frame minus the nominal
        c, s = math.cos(out[2]), math.sin(out[2])
        ix = -c * out[0] - s * out[1]
        iy = s * out[0] - c * out[1]
        iyaw = (-out[2] + math.pi) % (2 * math.pi) - math.pi
        c, s = math.cos(iyaw), math.sin(iyaw)
        rx = ix + c * out[3] - s * out[4]
        ry = iy + s * out[3] + c * out[4]
        ryaw = (iyaw + out[5] + math.pi) % (2 * math.pi) - math.pi
        out[base + T_SYNC] = rx - params[5]
        out[base + T_SYNC + 1] = ry
        out[base + T_SYNC + 2] = (ryaw - math.pi + math.pi) % (2 * math.pi) - math.pi
    for i in range(n):
        b = bodies[i]
        tilt = math.acos(max(-1.0, min(1.0, xmat[b, 8])))
        if xpos[b, 2] < params[3] or tilt > params[4]:
            out[base + T_ROBOTS + n + i] = 1.0
    if table:
        b = bodies[n]
        out[base + T_TILT] = math.acos(max(-1.0, min(1.0, xmat[b, 8])))
        drift = 0.0
        for k in range(weld_index.shape[0]):
            gap = 0.0
            for j in range(3):
                d = sensordata[weld_index[k, j]] - weld_anchor[k, j]
                gap += d * d
            drift = max(drift, gap)
        out[base + T_DRIFT] = math.sqrt(drift)
    for c in range(ncon):
        g1, g2 = contacts[c, 0], contacts[c, 1]
        if solid[g1] or solid[g2]:
            other = owner[g2] if solid[g1] else owner[g1]
            if other == 3:
                out[base + T_TABLE_HIT] = 1.0
            elif 1 <= other <= n:
                out[base + T_ROBOTS + other - 1] = 1.0
    effort = 0.0
    for j in range(force.shape[0]):
        effort += force[j] * force[j]
    out[base + T_EFFORT] = effort
    for j in range(qpos.shape[0]):
        if not math.isfinite(qpos[j]):
            out[base + T_DIVERGED] = 1.0
            break
    return out


class _Capture(NamedTuple):
    """A head-camera capture's own data, taken at its tick (``CotransportEnv._plan_capture``)."""

    due: int  # the tick (``num_cycles``) whose observation delivers it
    blackout: bool  # black frames (a camera blackout fault)
    depth_noise: tuple[np.ndarray, ...]  # per camera (H, W) float32, or empty: no depth noise
    image_noise: tuple[np.ndarray, ...]  # per camera (H, W, 3) float64 [grey levels], or empty
    blur: tuple[int, ...]  # per camera motion-blur length [px] (< 2: none)
    dropout: tuple[np.ndarray, ...]  # per camera (H, W) bool: drop the pixel if at an edge, or empty


def _blur(rgb: np.ndarray, length: int) -> np.ndarray:
    """Horizontal box blur of ``length`` pixels (motion blur of a yawing head)."""
    import cv2

    kernel = np.full((1, length), 1.0 / length, dtype=np.float32)
    return cv2.filter2D(rgb, -1, kernel)


@njit(cache=True)
def _all_finite(values: np.ndarray) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


class GroundTruth(NamedTuple):
    """Privileged metrics of one instant (for rewards and infos, never for a policy).

    Attributes:
        torso_poses: planar world pose of each robot's torso [m, rad].
        table_pose: planar world pose of the table centre (the torso for a single robot).
        distance_to_goal: table-centre distance to the goal [m].
        yaw_to_goal: absolute table yaw error to the goal [rad].
        sync_error: robot 2's pose in robot 1's frame minus the nominal (x, y, yaw) [m, rad].
        robot_collision: per robot, touching an obstacle or a wall.
        table_collision: the table touches an obstacle or a wall.
        fallen: per robot, torso too low or too tilted.
        table_tilt: angle of the table's normal from the vertical [rad].
        hand_drift: largest hand-weld gap [m].
    """

    torso_poses: list[np.ndarray]
    table_pose: np.ndarray
    distance_to_goal: float
    yaw_to_goal: float
    sync_error: np.ndarray
    robot_collision: list[bool]
    table_collision: bool
    fallen: list[bool]
    table_tilt: float
    hand_drift: float


STATE_BOUND = 1.0e4
HALT_TORSO_RADIUS = 0.2
"""A robot as a disc, for a sliding obstacle's halt test: the torso with its arms [m]."""
HALT_TABLE_RADIUS = 0.34
"""The 600 x 300 mm table as a disc (its half-diagonal) for the same test [m]."""


def resolve_map(spec: Any) -> Any:
    """Loads a map option: a name, ``generated:SEED``, ``ros:...``, a YAML path, or a ``MapSpec``.

    ``ros:PATH[@X0,Y0,X1,Y1][@start=X,Y,YAW][@goal=X,Y,YAW]`` is a ROS map or a region of it
    (``envs.maps.region``); a ``MapSpec`` is returned as it is.
    """
    from envs.maps.io import load_map
    from envs.maps.region import is_ros_name, load_ros_region
    from envs.maps.spec import MapSpec

    if isinstance(spec, MapSpec):
        return spec
    if is_ros_name(spec):
        return load_ros_region(spec)
    if isinstance(spec, str) and spec.startswith("generated:"):
        from envs.maps.generate import generate_cluttered_map

        try:
            seed = int(spec.split(":", 1)[1])
        except ValueError as exc:
            raise ConfigError(f"map {spec!r}: expected 'generated:<integer seed>'") from exc
        return generate_cluttered_map(seed)
    return load_map(spec)


class CotransportEnv(ParallelEnv):
    """The cooperative transport environment (see the module docstring for the manual).

    Args:
        options: environment options; keyword arguments build them when omitted.
        render_mode: ``"rgb_array"``, ``"human"`` or ``None``.
        config: a YAML file of options (``configs/env/*.yaml``), overridden by ``**overrides``.
        **overrides: options by name (see ``CotransportOptions``).
    """

    metadata = {"name": "cotransport_v1", "render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(
        self,
        options: CotransportOptions | None = None,
        render_mode: str | None = None,
        config: str | None = None,
        **overrides: Any,
    ) -> None:
        if options is None:
            options = (
                CotransportOptions.from_yaml(config, **overrides)
                if config is not None
                else CotransportOptions.from_dict(overrides)
            )
        elif overrides or config is not None:
            raise ConfigError("pass either options or keyword options/config, not both")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.options = options
        self.render_mode = render_mode
        self.map = resolve_map(options.map)
        self.possible_agents = list(AGENTS[: options.robots])
        self.agents: list[str] = []
        self._build()
        self._viewer = None
        self._rig: CameraRig | None = None
        self._worker: CameraWorker | None = None
        self._in_flight: _Capture | None = None

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        opts = self.options
        start = self.map.start
        self.scene: Scene = build_scene(
            SceneOptions(
                robots=opts.robots,
                table=opts.robots == 2,
                table_mass=opts.table_mass,
                room=tuple(self.map.room),
                obstacles=tuple(self.map.obstacles),
                start=(start.x, start.y, start.theta),
                floor="plain" if opts.faults.plain_floor else "textured",
                timestep=opts.timestep,
                robot=opts.robot,
                offscreen_size=(
                    max(opts.render_width, opts.camera_width, CAMERA_WIDTH),
                    max(opts.render_height, opts.camera_height),
                ),
            )
        )
        model = self.scene.model
        self.model = model
        self.data = mujoco.MjData(model)
        # Views of the arrays the per-tick kernels read (MjData's buffers never move).
        d = self.data
        self._views = (d.qpos, d.qvel, d.sensordata, d.xpos, d.xmat, d.actuator_force)
        n = opts.robots
        lower, upper = joint_limits()
        keep = [i for i in range(26) if i != 8]
        self._act_low = lower[keep].astype(np.float32)
        self._act_high = upper[keep].astype(np.float32)
        self._action_spaces = {
            a: spaces.Box(self._act_low, self._act_high, dtype=np.float32) for a in self.possible_agents
        }
        self._obs_spaces = {a: self._make_obs_space() for a in self.possible_agents}
        space = self._obs_spaces[self.possible_agents[0]]
        self._proprio_low = np.concatenate([space[k].low.astype(np.float64) for k, _ in PROPRIO_SLICES])
        self._proprio_high = np.concatenate([space[k].high.astype(np.float64) for k, _ in PROPRIO_SLICES])
        nstate = n * (13 + 52) + (13 if n == 2 else 0)
        self.state_space = spaces.Box(-STATE_BOUND, STATE_BOUND, shape=(nstate,), dtype=np.float64)

        def sensor_adr(name: str) -> int:
            return int(model.sensor_adr[model.sensor(name).id])

        p = self.scene.prefixes
        self._gyro = [sensor_adr(x + "gyro") for x in p]
        self._accel = [sensor_adr(x + "accel") for x in p]
        self._quat = [sensor_adr(x + "torso_quat") for x in p]
        self._fsr = [sensor_adr(x + "LFsrFL") for x in p]  # the 8 touch sensors are contiguous
        self._torso = [model.body(x + "torso").id for x in p]
        self._head_yaw_dof = [int(model.jnt_dofadr[model.joint(x + "HeadYaw").id]) for x in p]
        self._cameras = [model.camera(x + "head_camera").id for x in p]
        self._table = model.body("table").id if n == 2 else -1
        # Per-geom owner: 0 none, 1 robot 1, 2 robot 2, 3 table; obstacle / wall flags.
        owner = np.zeros(model.ngeom, dtype=np.int8)
        for i, g in enumerate(self.scene.robot_geoms):
            owner[g] = i + 1
        owner[self.scene.table_geoms] = 3
        self._geom_owner = owner
        solid = np.zeros(model.ngeom, dtype=bool)
        solid[self.scene.obstacle_geoms] = True
        solid[self.scene.wall_geoms] = True
        self._geom_solid = solid
        self._foot_geoms = np.array(
            [model.geom(x + side + "_geom").id for x in p for side in ("l_ankle", "r_ankle")]
        )
        self._foot_friction = model.geom_friction[self._foot_geoms, 0].copy()
        self._obstacle_mocap = [
            int(model.body_mocapid[model.body(f"obstacle{i}").id]) for i in range(len(self.map.obstacles))
        ]
        # An obstacle's footprint for the sliding halt test: box half-extents, or a cylinder's radius.
        self._obstacle_shape = [
            (ob.size_x / 2, ob.size_y / 2, 0.0) if hasattr(ob, "size_x") else (0.0, 0.0, ob.radius)
            for ob in self.map.obstacles
        ]
        self._obstacle_pose = [(ob.x, ob.y, getattr(ob, "yaw", 0.0)) for ob in self.map.obstacles]
        g = self.map.goal
        self._goal_world = np.array([g.x, g.y, g.theta])
        self._camera_period = 1.0 / opts.camera_rate_hz
        self._set_start(np.zeros(3))
        self._all_actuators = np.concatenate(self.scene.actuators)
        self._precompute_indices()

    def _precompute_indices(self) -> None:
        """Index arrays and constants of the per-tick path (both robots at once, no name lookups)."""
        opts = self.options
        n = opts.robots
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        # The per-tick kernels' index arrays and constants (sensors.proprio_kernel, _truth_kernel).
        self._qpos_idx = np.array(self.scene.actuated_qpos, dtype=np.int64)
        self._qvel_idx = np.array(self.scene.actuated_dof, dtype=np.int64)
        self._sensor_adr = np.array([self._gyro, self._accel, self._quat, self._fsr], dtype=np.int64).T.copy()
        self._legs = leg_chains()
        self._odometry_state = np.zeros((n, ODOMETRY_STATE))
        self._joint_low = np.tile(self._act_low.astype(np.float64), (n, 1))
        self._joint_high = np.tile(self._act_high.astype(np.float64), (n, 1))
        # joints_to_full as a column index: RHipYawPitch (index 8) reads LHipYawPitch (index 2).
        self._full_cols = np.r_[0:8, 2, 8:N_ACTIONS].astype(np.int64)
        ramp = np.arange(1, opts.substeps + 1) / opts.substeps
        self._ramp = ramp[:, None] if opts.interpolate_targets else np.ones((1, 1))
        self._no_noise = np.zeros((n, 0))
        # Until the first reset draws them, the episode's faults are a placeholder draw.
        self._check_moves(opts.faults)
        self._configure_episode(opts, draw_faults(opts.faults, np.random.default_rng(0)))
        self._push_windows, self._push_forces = draw_pushes((), n, np.random.default_rng(0))
        # Ground truth: the torsos (then the table), the hand welds' gap sensors, the goal.
        self._truth_bodies = np.array(self._torso + ([self._table] if self._table >= 0 else []), np.int64)
        if self._table >= 0:
            self._weld_index, self._weld_anchor = weld_gap_sensors(self.scene)
        else:
            self._weld_index, self._weld_anchor = np.zeros((0, 3), np.int64), np.zeros((0, 3))
        g = self._goal_world
        self._truth_params = np.array(
            [g[0], g[1], g[2], opts.fall_height, opts.fall_tilt, 2 * geo.PELVIS_TO_TABLE_CENTRE]
        )
        self._geom_solid_u8 = self._geom_solid.astype(np.uint8)
        self._halt_radii = [HALT_TORSO_RADIUS] * n + ([HALT_TABLE_RADIUS] if self._table >= 0 else [])
        self._root_dof = [int(d) for d in self.scene.root_dof]

    def _configure_episode(self, episode: CotransportOptions, faults: FaultOptions) -> None:
        """Adopts one episode's options and drawn faults: the noise streams and the obstacle moves."""
        self._episode = episode
        self._faults = faults
        # Noise of one robot's proprioception, in the order it is drawn: encoder angles, encoder
        # rates, gyro, accelerometer, roll/pitch (a stream independent of the tick's layout).
        parts = [
            (slice(0, 25), faults.encoder_noise_std, 25),
            (slice(25, 50), faults.encoder_noise_std / episode.control_dt, 25),
            (slice(50, 53), episode.gyro_noise_std, 3),
            (slice(53, 56), episode.accel_noise_std, 3),
            (slice(56, 58), episode.angle_noise_std, 2),
        ]
        active = [(sl, std, k) for sl, std, k in parts if std > 0]
        n = len(self.possible_agents)
        self._noise_std = np.tile(np.concatenate([np.full(k, std) for _, std, k in active] or [[]]), n)
        self._noise_cols = np.concatenate(
            [np.arange(sl.start, sl.stop) for sl, _, _ in active] or [np.zeros(0)]
        ).astype(np.int64)
        self._noise_size = len(self._noise_cols)
        self._encoder_noise = faults.encoder_noise_std > 0
        self._moves = self._collect_moves(faults)

    def _collect_moves(self, faults: FaultOptions) -> list[tuple[float, int, float, float, float]]:
        moves = [(m.time_s, m.index, m.pose.x, m.pose.y, m.pose.theta) for m in self.map.moving]
        moves += [(time_s, int(index), x, y, yaw) for index, time_s, x, y, yaw in faults.moved_obstacles]
        return sorted(moves)

    def _check_moves(self, faults: FaultOptions) -> None:
        for entry in faults.moved_obstacles:
            if int(entry[0]) >= len(self.map.obstacles):
                raise ConfigError(
                    f"faults.moved_obstacles: obstacle index {int(entry[0])} does not exist; the map "
                    f"has {len(self.map.obstacles)} obstacle(s)"
                )

    def _set_start(self, offset: np.ndarray) -> None:
        """The robots' odometry frames and goals for a table-centre start offset by ``offset``."""
        s = self.map.start
        start = (s.x + offset[0], s.y + offset[1], s.theta + offset[2])
        self._start_poses = [np.array(p) for p in robot_start_poses(replace(self.scene.options, start=start))]
        goal_odom = [relative(p, self._goal_world) for p in self._start_poses]
        self._goal_block = np.array([np.asarray(gp, dtype=np.float64) for gp in goal_odom])

    def _make_obs_space(self) -> spaces.Dict:
        opts = self.options
        f32 = np.float32
        big = 1.0e3
        fields: dict[str, spaces.Space] = {
            "joint_pos": spaces.Box(self._act_low, self._act_high, dtype=f32),
            "joint_vel": spaces.Box(-100.0, 100.0, shape=(N_ACTIONS,), dtype=f32),
            "gyro": spaces.Box(-50.0, 50.0, shape=(3,), dtype=f32),
            "accel": spaces.Box(-300.0, 300.0, shape=(3,), dtype=f32),
            "torso_rp": spaces.Box(-math.pi, math.pi, shape=(2,), dtype=f32),
            "fsr": spaces.Box(0.0, 200.0, shape=(8,), dtype=f32),
            "odometry": spaces.Box(
                np.array([-big, -big, -math.pi], f32), np.array([big, big, math.pi], f32), dtype=f32
            ),
            "goal": spaces.Box(
                np.array([-big, -big, -math.pi], f32), np.array([big, big, math.pi], f32), dtype=f32
            ),
        }
        if opts.cameras:
            h, w = opts.camera_height, opts.camera_width
            fields["rgb"] = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
            fields["depth"] = spaces.Box(0.0, float(opts.depth_range[1]), shape=(h, w), dtype=f32)
            fields["frame_fresh"] = spaces.Discrete(2)
        return spaces.Dict(fields)

    # ------------------------------------------------------------------ PettingZoo API
    def observation_space(self, agent: str) -> spaces.Dict:
        """The (cached) observation space of ``agent``."""
        return self._obs_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The (cached) action space of ``agent``."""
        return self._action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._action_spaces:
            raise ActionError(f"unknown agent {agent!r}; agents: {self.possible_agents}")
        return agent

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Starts an episode: the pair at the map's start (jittered), in its carrying posture.

        Args:
            seed: seeds the episode's generator: the start and posture jitter, the fault ranges
                and all sensor noise are drawn from it (the same seed, the same episode).
            options: per-episode overrides of ``envs.config.EPISODE_OPTIONS`` (start and posture
                jitter, ``faults`` merged over the env's, the IMU noise levels), validated like
                the constructor's; None keeps the env's options.

        Returns:
            ``(observations, infos)`` keyed by agent.

        Raises:
            ConfigError: an unknown key or a bad value in ``options`` (raised before anything
                changes: the env stays as it was, and usable).
        """
        episode = with_episode_options(self.options, options)
        self._check_moves(episode.faults)
        if seed is not None or not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(seed)
        self._configure_episode(episode, draw_faults(episode.faults, self._rng))
        self._drop_capture()
        self._place_pair(episode)
        self.agents = list(self.possible_agents)
        self.num_cycles = 0
        self._next_move = 0
        self._sliding: dict[int, tuple[float, float, float]] = {}
        self._goal_entry_time: float | None = None
        self._settled_ticks = 0
        self._targets = self.data.ctrl[self._all_actuators].reshape(len(self.possible_agents), N_ACTIONS)
        self._next_frame_time = 0.0
        self._frames: list[Any] = [None] * len(self.possible_agents)
        # The odometry frame starts at the measured posture (the encoders' noise drawn per robot).
        if self._encoder_noise:
            std = self._faults.encoder_noise_std
            noise = self._rng.normal(0.0, std, size=(len(self.possible_agents), N_ACTIONS))
        else:
            noise = self._no_noise
        self._proprio(noise, np.arange(noise.shape[1]), reset=True)
        observations = self._observe()
        truth = self._ground_truth()
        self._prev_distance = truth.distance_to_goal
        infos = self._infos(truth, self._zero_terms(), "")
        # The pushes' directions come last, so that an episode without pushes draws as before.
        self._push_windows, self._push_forces = draw_pushes(
            self._faults.pushes, len(self.possible_agents), self._rng
        )
        return observations, infos

    START_DRAWS = 20
    """Draws of the start jitter before giving up on a start clear of the obstacles."""

    def _place_pair(self, episode: CotransportOptions) -> None:
        """The initial state: the nominal scene, the start and posture jitter drawn and applied."""
        n = len(self.possible_agents)
        for _ in range(self.START_DRAWS):
            self.scene.reset(self.data)
            if self._table >= 0:
                self.data.eq_active[list(self.scene.weld_ids)] = 1
            self.model.geom_friction[self._foot_geoms, 0] = self._foot_friction
            self._slip_friction: float | None = None
            for i, ob in enumerate(self.map.obstacles):
                self._place_obstacle(i, ob.x, ob.y, getattr(ob, "yaw", 0.0))
            offset = draw_start_offset(episode.start_jitter, self._rng)
            posture = draw_posture_offset(n, N_ACTIONS, episode.posture_jitter, self._rng)
            self._jitter_state(offset, posture)
            mujoco.mj_forward(self.model, self.data)
            robots, table = self._collisions()
            if not (any(robots) or table):
                self._set_start(offset)
                return
        raise ConfigError(
            f"start_jitter {episode.start_jitter}: {self.START_DRAWS} draws all put the pair into an "
            "obstacle; use a smaller jitter on this map"
        )

    def _jitter_state(self, offset: np.ndarray, posture: np.ndarray) -> None:
        """Moves the pair rigidly by ``offset`` about the table centre; offsets the joint angles."""
        qpos, s = self.data.qpos, self.map.start
        if offset.any():
            centre = np.array([s.x, s.y])
            roots = list(self.scene.root_qpos) + ([self.scene.table_qpos] if self._table >= 0 else [])
            for r in roots:
                position, quaternion = rotate_about(qpos[r : r + 3], qpos[r + 3 : r + 7], centre, offset)
                qpos[r : r + 3], qpos[r + 3 : r + 7] = position, quaternion
        if posture.any():
            for i in range(len(self.possible_agents)):
                qpos[self.scene.joint_qpos[i]] += posture[i, self._full_cols]
                self.data.ctrl[self.scene.actuators[i]] = qpos[self.scene.actuated_qpos[i]]

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Applies one control tick of joint targets and simulates it.

        Args:
            actions: joint position targets (25,) [rad] per live agent.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)`` keyed by agent.

        Raises:
            ActionError: (a ``ValueError``) an unknown agent, a wrong shape, a NaN or an infinite
                value; nothing is applied.
        """
        if not self.agents:
            raise ActionError("the episode is over: call reset() before step()")
        targets = self._validate(actions)
        opts = self.options
        if self._moves or self._sliding or self._faults.foot_slip:
            self._apply_faults()
        if len(self._push_windows):
            self._apply_pushes()
        model, data = self.model, self.data
        start = self._targets.reshape(-1)
        # The tick's servo targets, ramped linearly across the substeps (one row per substep).
        ramp = start + self._ramp * (targets.reshape(-1) - start)
        ctrl, actuators, step = data.ctrl, self._all_actuators, mujoco.mj_step
        if opts.interpolate_targets:
            for row in ramp:
                ctrl[actuators] = row
                step(model, data)
        else:
            ctrl[actuators] = ramp[0]
            step(model, data, nstep=opts.substeps)
        self._targets = targets
        self.num_cycles += 1
        observations = self._observe()
        truth = self._ground_truth()
        terms, cause = self._reward_terms_and_end(truth)
        reward = float(sum(terms.values()))
        terminated = cause != ""
        truncated = not terminated and self.num_cycles >= opts.max_cycles
        infos = self._infos(truth, terms, cause)
        agents = self.agents
        rewards = dict.fromkeys(agents, reward)
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _validate(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ActionError(
                f"actions must be a dict keyed by agent {self.agents}, got {type(actions).__name__}"
            )
        targets = self._targets.copy()
        index = self._agent_index
        for agent, value in actions.items():
            i = index.get(agent) if isinstance(agent, str) else None
            if i is None:
                raise ActionError(f"unknown agent {agent!r}; agents: {self.possible_agents}")
            if agent not in self.agents:
                raise ActionError(f"agent {agent!r} is done; live agents: {self.agents}")
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ActionError(f"action of {agent!r} is not numeric: {exc}") from exc
            if arr.shape != (N_ACTIONS,):
                raise ActionError(
                    f"action of {agent!r} must have shape ({N_ACTIONS},) (joint targets in "
                    f"ACTUATED_JOINT_NAMES order), got shape {arr.shape}"
                )
            if not _all_finite(arr):
                names = [ACTUATED_JOINT_NAMES[j] for j in np.flatnonzero(~np.isfinite(arr))]
                raise ActionError(f"action of {agent!r} has NaN or infinite targets for {names}")
            targets[i] = arr
        # Out-of-range targets are clipped to the joint limits (targets held from before already are).
        np.minimum(np.maximum(targets, self._joint_low, out=targets), self._joint_high, out=targets)
        return targets

    # ------------------------------------------------------------------ faults
    def _apply_faults(self) -> None:
        t = self.data.time
        while self._next_move < len(self._moves) and self._moves[self._next_move][0] <= t:
            _, index, x, y, yaw = self._moves[self._next_move]
            if self._faults.obstacle_speed > 0:
                self._sliding[index] = (x, y, yaw)
            else:
                self._place_obstacle(index, x, y, yaw)
            self._next_move += 1
        for index, target in list(self._sliding.items()):
            self._slide_obstacle(index, target)
        slip = None
        for t0, t1, mu in self._faults.foot_slip:
            if t0 <= t < t1:
                slip = mu
        if slip != self._slip_friction:  # the feet's friction changes only at a window's edge
            friction = self._foot_friction if slip is None else np.full_like(self._foot_friction, slip)
            self.model.geom_friction[self._foot_geoms, 0] = friction
            self._slip_friction = slip

    def _apply_pushes(self) -> None:
        """This tick's push forces on the torsos (``xfrc_applied``; zero outside every window)."""
        t = self.data.time
        active = (self._push_windows[:, 0] <= t) & (t < self._push_windows[:, 1])
        self.data.xfrc_applied[self._torso, :2] = self._push_forces[active].sum(axis=0)

    def _slide_obstacle(self, index: int, target: tuple[float, float, float]) -> None:
        """One tick of a moved obstacle sliding at ``obstacle_speed`` toward ``target``.

        It halts (this tick) while its footprint at the next position would come nearer to a
        robot's torso or the table, both taken as discs (``HALT_TORSO_RADIUS``,
        ``HALT_TABLE_RADIUS``), than ``obstacle_clearance`` and than it is now: it never closes
        in on the pair within that margin, and moves on once the way is clear.
        """
        x, y, yaw = self._obstacle_pose[index]
        dx, dy = target[0] - x, target[1] - y
        left = math.hypot(dx, dy)
        step = self._faults.obstacle_speed * self.options.control_dt
        k = 1.0 if left <= step else step / left
        nx, ny, nyaw = x + k * dx, y + k * dy, yaw + k * (target[2] - yaw)
        for body, radius in zip(self._truth_bodies, self._halt_radii, strict=True):
            centre = self.data.xpos[body, :2]
            gap = self._obstacle_gap(index, (nx, ny, nyaw), centre) - radius
            if (
                gap < self._faults.obstacle_clearance
                and gap < self._obstacle_gap(index, (x, y, yaw), centre) - radius
            ):
                return
        self._place_obstacle(index, nx, ny, nyaw)
        if k >= 1.0:
            del self._sliding[index]

    def _obstacle_gap(self, index: int, pose: tuple[float, float, float], point: np.ndarray) -> float:
        """Distance from a planar point to obstacle ``index``'s footprint at ``pose`` [m]."""
        hx, hy, r = self._obstacle_shape[index]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = point[0] - pose[0], point[1] - pose[1]
        u, v = c * dx + s * dy, -s * dx + c * dy  # the point in the obstacle's frame
        return math.hypot(max(abs(u) - hx, 0.0), max(abs(v) - hy, 0.0)) - r

    def _place_obstacle(self, index: int, x: float, y: float, yaw: float) -> None:
        self._obstacle_pose[index] = (x, y, yaw)
        mocap = self._obstacle_mocap[index]
        self.data.mocap_pos[mocap, :2] = (x, y)
        self.data.mocap_quat[mocap] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))

    # ------------------------------------------------------------------ observations
    def _proprio(self, noise: np.ndarray, noise_cols: np.ndarray, reset: bool = False) -> np.ndarray:
        """Both robots' proprioception (``PROPRIO_SLICES``), float32 (``sensors.proprio_kernel``)."""
        qpos, qvel, sensordata = self._views[:3]
        links, link_joints, link_lengths, soles = self._legs
        return proprio_kernel(
            qpos, qvel, sensordata, self._qpos_idx, self._qvel_idx, self._sensor_adr,
            noise, noise_cols, self._proprio_low, self._proprio_high, self._goal_block,
            self._full_cols, links, link_joints, link_lengths, soles, self._odometry_state,
            SWITCH_RATIO, reset,
        )  # fmt: skip

    def _observe(self) -> dict[str, dict[str, Any]]:
        """Both robots' observations: one compiled pass over ``qpos``, ``qvel`` and ``sensordata``.

        Every tick builds one fresh (robots, 72) array: the observations returned never alias a
        buffer that a later step writes (a held camera frame is the same, unchanged array).
        """
        opts = self.options
        if self._noise_size:
            n = len(self.possible_agents)
            noise = self._rng.normal(0.0, self._noise_std).reshape(n, self._noise_size)
        else:
            noise = self._no_noise
        values = self._proprio(noise, self._noise_cols)
        fresh = self._update_frames() if opts.cameras else False
        live = self.agents
        out = {}
        for i, agent in enumerate(self.possible_agents):
            if agent not in live:
                continue
            row = values[i]
            obs = {key: row[sl] for key, sl in PROPRIO_SLICES}
            if opts.cameras:
                obs["rgb"], obs["depth"] = self._frames[i]
                obs["frame_fresh"] = int(fresh)
            out[agent] = obs
        return out

    def _update_frames(self) -> bool:
        """Delivers a capture that is due and captures when a frame is due; whether one arrived."""
        opts = self.options
        fresh = False
        pending = self._in_flight
        if pending is not None and self.num_cycles >= pending.due:
            self._in_flight = None
            self._frames = self._deliver(pending)
            fresh = True
        t = self.data.time
        if t + 1e-9 < self._next_frame_time:
            return fresh
        self._next_frame_time += self._camera_period
        if self._next_frame_time <= t:
            self._next_frame_time = t + self._camera_period
        if opts.head_camera_threads == 0:
            self._frames = self._capture_all()
            return True
        latency = opts.camera_latency_ticks
        capture = self._begin_capture(self.num_cycles + latency)
        if latency == 0 or self.num_cycles == 0:  # the frame at reset: no earlier state to show
            self._frames = self._deliver(capture)
            return True
        self._in_flight = capture
        return fresh

    def _capture_all(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """A frame of every head camera at this instant, drawn now (one scene update per view)."""
        opts = self.options
        capture = self._plan_capture(self.num_cycles)
        if capture.blackout:
            return self._finish_capture(capture, [])
        w, h = opts.camera_width, opts.camera_height
        return self._finish_capture(capture, self._camera_rig().render_rgbd(self.data, self._cameras, w, h))

    def _begin_capture(self, due: int) -> _Capture:
        """Snapshots every head view now and starts drawing it on the worker (``_finish_capture``)."""
        capture = self._plan_capture(due)
        if not capture.blackout:
            self._camera_worker().submit(self.data)
        return capture

    def _deliver(self, capture: _Capture) -> list[tuple[np.ndarray, np.ndarray]]:
        """The frames of a capture begun by ``_begin_capture`` (waiting for the worker if need be)."""
        return self._finish_capture(capture, [] if capture.blackout else self._camera_worker().collect())

    def _plan_capture(self, due: int) -> _Capture:
        """What a capture at this instant needs besides the drawing: blackout, noise, blur.

        Everything that reads the state or the generator is taken here, at the capture tick and
        in the order of the synchronous capture, so that a delayed frame equals the synchronous
        one bit for bit and the generator's stream does not depend on the latency.
        """
        opts = self.options
        faults = self._faults
        t = self.data.time
        if any(t0 <= t < t1 for t0, t1 in faults.camera_blackouts):
            return _Capture(due, True, (), (), (), ())
        shape = (opts.camera_height, opts.camera_width)
        depth_noise, image_noise, blur, dropout = [], [], [], []
        for i in range(len(self.possible_agents)):
            if faults.depth_noise_std > 0:
                depth_noise.append(self._rng.normal(0.0, faults.depth_noise_std, shape).astype(np.float32))
            blur.append(self._blur_length(i) if faults.motion_blur else 0)
            if faults.image_noise_std > 0:
                image_noise.append(self._rng.normal(0.0, faults.image_noise_std, (*shape, 3)))
            if faults.depth_edge_dropout > 0:
                dropout.append(self._rng.random(shape) < faults.depth_edge_dropout)
        return _Capture(due, False, tuple(depth_noise), tuple(image_noise), tuple(blur), tuple(dropout))

    def _finish_capture(
        self, capture: _Capture, frames: list[tuple[np.ndarray, np.ndarray]]
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The observed frames: the drawn ones with the capture's depth range, noise and blur."""
        opts = self.options
        h, w = opts.camera_height, opts.camera_width
        if capture.blackout:
            return [
                (np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.float32)) for _ in self.possible_agents
            ]
        out = []
        for i, (rgb, depth) in enumerate(frames):
            depth = observed_depth(
                depth,
                opts.depth_range,
                capture.depth_noise[i] if capture.depth_noise else None,
                capture.dropout[i] if capture.dropout else None,
                self._faults.depth_edge_jump,
            )
            if capture.blur[i] >= 2:
                rgb = _blur(rgb, capture.blur[i])
            if capture.image_noise:
                rgb = np.clip(rgb.astype(np.float32) + capture.image_noise[i], 0, 255).astype(np.uint8)
            out.append((rgb, depth))
        return out

    def _drop_capture(self) -> None:
        """Discards a capture in flight (waiting for the worker to finish drawing it)."""
        self._in_flight = None
        if self._worker is not None:
            self._worker.wait()

    def _blur_length(self, i: int) -> int:
        """Length of robot ``i``'s horizontal motion blur now [px] (head yaw rate x exposure)."""
        yaw_rate = abs(self.data.sensordata[self._gyro[i] + 2]) + abs(self.data.qvel[self._head_yaw_dof[i]])
        focal = 0.5 * self.options.camera_height / math.tan(math.radians(22.5))
        return int(round(yaw_rate * self._faults.exposure * focal))

    def _camera_worker(self) -> CameraWorker:
        if self._worker is None:
            opts = self.options
            self._worker = CameraWorker(
                self._camera_rig(), self.model, self._cameras, opts.camera_width, opts.camera_height,
                threads=opts.head_camera_threads,
            )  # fmt: skip
        return self._worker

    def _camera_rig(self) -> CameraRig:
        if self._rig is None:
            os.environ.setdefault("MUJOCO_GL", "egl")
            opts = self.options
            self._rig = CameraRig(
                self.model,
                max(opts.render_width, opts.camera_width),
                max(opts.render_height, opts.camera_height),
            )
        return self._rig

    # ------------------------------------------------------------------ ground truth, rewards
    def _torso_planar(self, i: int) -> np.ndarray:
        b = self._torso[i]
        return planar_from_matrix(self.data.xpos[b], self.data.xmat[b].reshape(3, 3))

    def _table_planar(self) -> np.ndarray:
        if self._table < 0:
            return self._torso_planar(0)
        b = self._table
        return planar_from_matrix(self.data.xpos[b], self.data.xmat[b].reshape(3, 3))

    def _ground_truth(self) -> GroundTruth:
        data = self.data
        n = len(self.possible_agents)
        qpos, _, sensordata, xpos, xmat, force = self._views
        v = _truth_kernel(
            xpos, xmat, sensordata, qpos, force, data.contact.geom,
            data.ncon, self._geom_solid_u8, self._geom_owner, self._truth_bodies, self._table >= 0,
            self._weld_index, self._weld_anchor, self._truth_params,
        )  # fmt: skip
        base = 3 * n + 3
        x = v[base:].tolist()
        self._effort = x[T_EFFORT]
        self._diverged = x[T_DIVERGED] > 0
        return GroundTruth(
            torso_poses=[v[3 * i : 3 * i + 3] for i in range(n)],
            table_pose=v[3 * n : base],
            distance_to_goal=x[T_DISTANCE],
            yaw_to_goal=x[T_YAW],
            sync_error=v[base + T_SYNC : base + T_SYNC + 3],
            robot_collision=[h > 0 for h in x[T_ROBOTS : T_ROBOTS + n]],
            table_collision=x[T_TABLE_HIT] > 0,
            fallen=[f > 0 for f in x[T_ROBOTS + n : T_ROBOTS + 2 * n]],
            table_tilt=x[T_TILT],
            hand_drift=x[T_DRIFT],
        )

    def sync_error(self) -> np.ndarray:
        """Ground truth: robot 2's planar pose in robot 1's frame minus the nominal (x, y, yaw)."""
        return self._ground_truth().sync_error

    def _collisions(self) -> tuple[list[bool], bool]:
        ncon = self.data.ncon
        robots = [False] * len(self.possible_agents)
        if ncon == 0:
            return robots, False
        geoms = self.data.contact.geom[:ncon]
        solid = self._geom_solid[geoms]
        hit = solid[:, 0] | solid[:, 1]
        if not hit.any():
            return robots, False
        owner = self._geom_owner[geoms]
        other = np.where(solid[:, 0], owner[:, 1], owner[:, 0])[hit]
        for i in range(len(robots)):
            robots[i] = bool(np.any(other == i + 1))
        return robots, bool(np.any(other == 3))

    def _zero_terms(self) -> dict[str, float]:
        return dict.fromkeys(REWARD_TERMS, 0.0)

    def _reward_terms_and_end(self, truth: GroundTruth) -> tuple[dict[str, float], str]:
        scales = self.options.reward
        collided = any(truth.robot_collision) or truth.table_collision
        fell = any(truth.fallen)
        sync = truth.sync_error
        terms = {
            "progress": scales.progress * (self._prev_distance - truth.distance_to_goal),
            "sync": -scales.sync * math.hypot(sync[0], sync[1]),
            "tilt": -scales.tilt * truth.table_tilt,
            "collision": -scales.collision * float(collided),
            "fall": -scales.fall * float(fell),
            "effort": -scales.effort * self._effort,
        }
        self._prev_distance = truth.distance_to_goal
        cause = ""
        if fell:
            cause = "fall"
        elif self._table >= 0 and truth.hand_drift > self.options.grasp_break_distance:
            cause = "grasp_broken"
            self.data.eq_active[list(self.scene.weld_ids)] = 0
        elif self.options.terminate_on_collision and collided:
            cause = "collision"
        elif self._settled(truth, collided):
            cause = "goal_reached"
        if self._diverged:
            cause = "simulation_diverged"
        return terms, cause

    def _settled(self, truth: GroundTruth, collided: bool) -> bool:
        """Counts a tick of settling at the goal; whether the table is now delivered.

        Delivered: the table centre within the goal's tolerances and both robots standing still
        (torso speed and yaw rate under ``settle_speed`` and ``settle_yaw_rate``, ground truth)
        for ``settle_time``, with no contact with an obstacle meanwhile.
        """
        opts = self.options
        inside = truth.distance_to_goal < opts.goal_tolerance and truth.yaw_to_goal < opts.goal_yaw_tolerance
        if not inside:
            self._settled_ticks = 0
            return False
        if self._goal_entry_time is None:
            self._goal_entry_time = float(self.data.time)
        still = not collided and all(self._standing_still(i) for i in range(len(self.possible_agents)))
        self._settled_ticks = self._settled_ticks + 1 if still else 0
        return self._settled_ticks * opts.control_dt >= opts.settle_time - 1e-9

    def _standing_still(self, i: int) -> bool:
        """Robot ``i``'s torso moves slower than the settle thresholds (ground truth)."""
        v = self.data.qvel[self._root_dof[i] : self._root_dof[i] + 6]
        if math.hypot(v[0], v[1]) >= self.options.settle_speed:
            return False
        # The free joint's angular velocity is in the body frame: its world z component.
        yaw_rate = float(self.data.xmat[self._torso[i]].reshape(3, 3)[2] @ v[3:6])
        return abs(yaw_rate) < self.options.settle_yaw_rate

    def _infos(self, truth: GroundTruth, terms: dict[str, float], cause: str) -> dict[str, dict[str, Any]]:
        common = {
            "time": float(self.data.time),
            "goal_entry_time": self._goal_entry_time,
            "settled_time": self._settled_ticks * self.options.control_dt,
            "sync_error": truth.sync_error,
            "table_tilt": truth.table_tilt,
            "hand_drift": truth.hand_drift,
            "distance_to_goal": truth.distance_to_goal,
            "yaw_to_goal": truth.yaw_to_goal,
            "table_collision": truth.table_collision,
            "table_pose": truth.table_pose,
            "termination": cause,
            "reward_terms": terms,
        }
        out = {}
        live = self.agents
        for i, agent in enumerate(self.possible_agents):
            if agent in live:
                out[agent] = {
                    **common,
                    "robot_collision": truth.robot_collision[i],
                    "fallen": truth.fallen[i],
                    "torso_pose": truth.torso_poses[i],
                }
        return out

    def state(self) -> np.ndarray:
        """The privileged global state (see the manual's State section)."""
        data = self.data
        parts = []
        for i in range(len(self.possible_agents)):
            r, v = self.scene.root_qpos[i], self.scene.root_dof[i]
            parts += [data.qpos[r : r + 7], data.qvel[v : v + 6]]
            parts += [data.qpos[self.scene.joint_qpos[i]], data.qvel[self.scene.joint_dof[i]]]
        if self._table >= 0:
            t = self.scene.table_qpos
            dof = int(self.model.jnt_dofadr[self.model.joint("table_root").id])
            parts += [data.qpos[t : t + 7], data.qvel[dof : dof + 6]]
        return np.clip(np.concatenate(parts), -STATE_BOUND, STATE_BOUND)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Renders the overview camera (``rgb_array``) or updates the viewer (``human``).

        Returns:
            An (H, W, 3) uint8 image in ``rgb_array`` mode, else ``None``. Without a display,
            ``human`` mode renders nothing (it warns once).
        """
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None", stacklevel=2)
            return None
        if self.render_mode == "rgb_array":
            return self.render_camera("overview")
        if self._viewer is None:
            if not os.environ.get("DISPLAY"):
                if not getattr(self, "_warned_display", False):
                    warnings.warn("render_mode='human' needs a display; nothing is shown", stacklevel=2)
                    self._warned_display = True
                return None
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._viewer.sync()
        return None

    def render_camera(self, camera: str, width: int | None = None, height: int | None = None) -> np.ndarray:
        """Renders any named camera (``overview``, ``r1/head_camera``, ``r2/head_camera``).

        Args:
            camera: camera name.
            width: image width [px] (default ``render_width``).
            height: image height [px] (default ``render_height``).

        Returns:
            An (H, W, 3) uint8 image.
        """
        names = [self.model.camera(c).name for c in range(self.model.ncam)]
        if camera not in names:
            raise ConfigError(f"unknown camera {camera!r}; cameras: {names}")
        w = width or self.options.render_width
        h = height or self.options.render_height
        return self._camera_rig().render(self.data, self.model.camera(camera).id, w, h, depth=False).rgb

    def reference_segmentation(self, agent: str) -> np.ndarray:
        """Calibration image: which head-camera pixels of ``agent`` show the *other* robot.

        The paper built the visual-feedback reference mask once, at initialisation, against a
        known background (Sec. 6.2); this is that calibration step, taken from MuJoCo's
        segmentation rendering. Call it right after ``reset()``.

        Args:
            agent: the observing agent.

        Returns:
            (H, W) bool mask at the head camera's resolution.
        """
        i = self.possible_agents.index(self._check_agent(agent))
        if len(self.possible_agents) < 2:
            raise ConfigError("reference_segmentation needs the pair (robots=2)")
        seg = self._camera_rig().segmentation(
            self.data, self._cameras[i], self.options.camera_width, self.options.camera_height
        )
        return np.isin(seg, self.scene.robot_geoms[1 - i])

    def close(self) -> None:
        """Joins the head cameras' worker thread, frees the renderers and the viewer."""
        self._in_flight = None
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        if self._rig is not None:
            self._rig.close()
            self._rig = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def parallel_env(**kwargs: Any) -> CotransportEnv:
    """Builds the parallel env (see ``CotransportEnv`` for the arguments)."""
    return CotransportEnv(**kwargs)


def env(**kwargs: Any) -> Any:
    """Builds the AEC version of the env through PettingZoo's converter."""
    return conversions.parallel_to_aec(parallel_env(**kwargs))


raw_env = CotransportEnv
