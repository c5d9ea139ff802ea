"""Wrappers for learning: flatten each agent's observation dict into one float32 vector.

``FlattenObservation(env)`` keeps the proprioceptive fields (in ``PROPRIOCEPTIVE_KEYS`` order:
joint_pos 25, joint_vel 25, gyro 3, accel 3, torso_rp 2, fsr 8, odometry 3, goal 3 = 72 values)
and, with ``depth_shape=(h, w)``, appends the depth image resized to ``h x w`` (nearest pixel).
Images are otherwise dropped. Spaces are cached per agent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from envs.errors import ConfigError

PROPRIOCEPTIVE_KEYS = ("joint_pos", "joint_vel", "gyro", "accel", "torso_rp", "fsr", "odometry", "goal")
"""The fields kept by ``FlattenObservation``, in order."""


class FlattenObservation(BaseParallelWrapper):
    """Flattens per-agent ``Dict`` observations into ``Box`` vectors.

    Args:
        env: a ``cotransport_v1`` parallel env.
        keys: observation fields to keep, in order (all must be ``Box`` fields).
        depth_shape: ``(h, w)`` to append a downsampled depth image [m], or ``None``.
    """

    def __init__(
        self,
        env: Any,
        keys: tuple[str, ...] = PROPRIOCEPTIVE_KEYS,
        depth_shape: tuple[int, int] | None = None,
    ) -> None:
        super().__init__(env)
        self.keys = tuple(keys)
        self.depth_shape = depth_shape
        self._spaces: dict[str, spaces.Box] = {}
        for agent in env.possible_agents:
            inner = env.observation_space(agent)
            missing = [k for k in self.keys if k not in inner.spaces]
            if missing:
                raise ConfigError(f"unknown observation field(s) {missing}; fields: {list(inner.spaces)}")
            if depth_shape is not None and "depth" not in inner.spaces:
                raise ConfigError("depth_shape needs the env's cameras on (cameras=True)")
            lows = [np.ravel(inner[k].low) for k in self.keys]
            highs = [np.ravel(inner[k].high) for k in self.keys]
            if depth_shape is not None:
                n = depth_shape[0] * depth_shape[1]
                lows.append(np.zeros(n))
                highs.append(np.full(n, inner["depth"].high.max()))
            self._spaces[agent] = spaces.Box(
                np.concatenate(lows).astype(np.float32),
                np.concatenate(highs).astype(np.float32),
                dtype=np.float32,
            )
        if depth_shape is not None:
            inner = env.observation_space(env.possible_agents[0])["depth"]
            h, w = inner.shape
            self._rows = (np.arange(depth_shape[0]) * h // depth_shape[0]).astype(int)
            self._cols = (np.arange(depth_shape[1]) * w // depth_shape[1]).astype(int)

    def observation_space(self, agent: str) -> spaces.Box:
        """The flat observation space of ``agent`` (cached)."""
        return self._spaces[agent]

    def flatten(self, obs: dict[str, Any]) -> np.ndarray:
        """Flattens one agent's observation dict."""
        parts = [np.ravel(obs[k]).astype(np.float32) for k in self.keys]
        if self.depth_shape is not None:
            parts.append(obs["depth"][np.ix_(self._rows, self._cols)].ravel().astype(np.float32))
        return np.concatenate(parts)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Resets the env and flattens the observations."""
        obs, infos = self.env.reset(seed=seed, options=options)
        return {a: self.flatten(o) for a, o in obs.items()}, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Steps the env and flattens the observations."""
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return {a: self.flatten(o) for a, o in obs.items()}, rewards, terms, truncs, infos
