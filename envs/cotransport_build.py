"""``cotransport_v1``'s construction: the scene, the spaces, and the indices of the per-tick path.

``EnvConstruction`` (a mixin of ``envs.cotransport_v1.CotransportEnv``) builds the scene of the
env's options and map, the action, observation and state spaces, and every address and constant
the compiled per-tick kernels read, so that a tick does no name lookups.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from gymnasium import spaces

from envs import geometry as geo
from envs.cotransport_faults import HALT_TABLE_RADIUS, HALT_TORSO_RADIUS
from envs.cotransport_observations import N_ACTIONS, PROPRIO_SLICES
from envs.cotransport_truth import STATE_BOUND
from envs.proprio_kernels import ODOMETRY_STATE
from envs.randomisation import draw_faults, draw_pushes
from envs.robot_description import CAMERA_WIDTH, joint_limits
from envs.scene import Scene, SceneOptions, build_scene, robot_start_poses
from envs.scene_welds import weld_gap_sensors
from envs.se2 import relative
from envs.sensors import leg_chains


class EnvConstruction:
    """The construction of ``CotransportEnv`` (a mixin: the env's state lives on the env)."""

    def _build(self) -> None:
        """The scene, the spaces and every index the per-tick path needs."""
        opts = self.options
        self.scene: Scene = build_scene(self._scene_options())
        model = self.scene.model
        self.model = model
        self.data = mujoco.MjData(model)
        # Views of the arrays the per-tick kernels read (MjData's buffers never move).
        d = self.data
        self._views = (d.qpos, d.qvel, d.sensordata, d.xpos, d.xmat, d.actuator_force)
        self._build_spaces()
        self._lookup_ids()
        self._geom_tables()
        self._obstacle_tables()
        g = self.map.goal
        self._goal_world = np.array([g.x, g.y, g.theta])
        self._camera_period = 1.0 / opts.camera_rate_hz
        self._set_start(np.zeros(3))
        self._all_actuators = np.concatenate(self.scene.actuators)
        self._precompute_indices()

    def _scene_options(self) -> SceneOptions:
        """The scene of the env's options and map."""
        opts = self.options
        start = self.map.start
        return SceneOptions(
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

    def _build_spaces(self) -> None:
        """The action, observation and state spaces, and the proprioception's bounds."""
        n = self.options.robots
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

    def _lookup_ids(self) -> None:
        """The robots' sensor addresses, bodies, head-yaw dofs and cameras; the table's body."""
        model = self.model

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
        self._table = model.body("table").id if self.options.robots == 2 else -1

    def _geom_tables(self) -> None:
        """Per geom its owner and whether it is an obstacle or a wall; the feet's geoms."""
        model = self.model
        p = self.scene.prefixes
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

    def _obstacle_tables(self) -> None:
        """The obstacles' mocap bodies, footprints and poses (for moves and the halt test)."""
        model = self.model
        self._obstacle_mocap = [
            int(model.body_mocapid[model.body(f"obstacle{i}").id]) for i in range(len(self.map.obstacles))
        ]
        # An obstacle's footprint for the sliding halt test: box half-extents, or a cylinder's radius.
        self._obstacle_shape = [
            (ob.size_x / 2, ob.size_y / 2, 0.0) if hasattr(ob, "size_x") else (0.0, 0.0, ob.radius)
            for ob in self.map.obstacles
        ]
        self._obstacle_pose = [(ob.x, ob.y, getattr(ob, "yaw", 0.0)) for ob in self.map.obstacles]

    def _precompute_indices(self) -> None:
        """Index arrays and constants of the per-tick path (both robots at once, no name lookups)."""
        opts = self.options
        n = opts.robots
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        # The per-tick kernels' index arrays and constants (proprio_kernel, _truth_kernel).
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

    def _set_start(self, offset: np.ndarray) -> None:
        """The robots' odometry frames and goals for a table-centre start offset by ``offset``."""
        s = self.map.start
        start = (s.x + offset[0], s.y + offset[1], s.theta + offset[2])
        self._start_poses = [np.array(p) for p in robot_start_poses(replace(self.scene.options, start=start))]
        goal_odom = [relative(p, self._goal_world) for p in self._start_poses]
        self._goal_block = np.array([np.asarray(gp, dtype=np.float64) for gp in goal_odom])
