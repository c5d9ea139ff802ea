"""``cotransport_v1``'s observations: their spaces and the per-tick proprioception of both robots.

``PROPRIO_SLICES`` lays out one robot's 72 proprioceptive numbers; ``Observations`` (a mixin of
``envs.cotransport_v1.CotransportEnv``) reads them in one compiled pass
(``envs.proprio_kernels.proprio_kernel``) and adds the head-camera frames (``envs.cotransport_cameras``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from envs.proprio_kernels import proprio_kernel
from envs.robot_description import ACTUATED_JOINT_NAMES
from envs.sensors import SWITCH_RATIO

N_ACTIONS = len(ACTUATED_JOINT_NAMES)
"""Joint targets per agent (the 25 actuated joints)."""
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


class Observations:
    """The observation half of ``CotransportEnv`` (a mixin: the env's state lives on the env)."""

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

    def _proprio(self, noise: np.ndarray, noise_cols: np.ndarray, reset: bool = False) -> np.ndarray:
        """Both robots' proprioception (``PROPRIO_SLICES``), float32 (``envs.proprio_kernels``)."""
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
