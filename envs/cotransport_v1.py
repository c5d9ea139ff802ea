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
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from numba import njit
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from envs.config import RENDER_MODES, CotransportOptions, FaultOptions, with_episode_options
from envs.cotransport_build import EnvConstruction
from envs.cotransport_cameras import HeadCameraFrames
from envs.cotransport_faults import HALT_TABLE_RADIUS, HALT_TORSO_RADIUS, EpisodeFaults
from envs.cotransport_observations import N_ACTIONS, PROPRIO_SIZE, PROPRIO_SLICES, Observations
from envs.cotransport_truth import REWARD_TERMS, STATE_BOUND, GroundTruth, GroundTruthRewards
from envs.errors import ActionError, ConfigError
from envs.maps.resolve import resolve_map
from envs.randomisation import draw_faults, draw_posture_offset, draw_pushes, draw_start_offset, rotate_about
from envs.robot_description import ACTUATED_JOINT_NAMES

__all__ = [
    "AGENTS",
    "HALT_TABLE_RADIUS",
    "HALT_TORSO_RADIUS",
    "N_ACTIONS",
    "PROPRIO_SIZE",
    "PROPRIO_SLICES",
    "REWARD_TERMS",
    "STATE_BOUND",
    "CotransportEnv",
    "GroundTruth",
    "env",
    "parallel_env",
    "raw_env",
    "resolve_map",
]

AGENTS = ("r1", "r2")
"""Agent names: the paper's robot 1 (walks forward at the start) and robot 2."""


@njit(cache=True)
def _all_finite(values: np.ndarray) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


class CotransportEnv(
    EnvConstruction, Observations, HeadCameraFrames, GroundTruthRewards, EpisodeFaults, ParallelEnv
):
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
        self._init_cameras()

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


def parallel_env(**kwargs: Any) -> CotransportEnv:
    """Builds the parallel env (see ``CotransportEnv`` for the arguments)."""
    return CotransportEnv(**kwargs)


def env(**kwargs: Any) -> Any:
    """Builds the AEC version of the env through PettingZoo's converter."""
    return conversions.parallel_to_aec(parallel_env(**kwargs))


raw_env = CotransportEnv
