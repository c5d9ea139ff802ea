"""Residual learning on top of a scripted policy: a centralised Gymnasium view of ``cotransport_v1``.

``ResidualEnv`` wraps the PettingZoo env for stable-baselines3. Each step, the base policy (the
paper's scripted pipeline, or any ``{agent: obs} -> {agent: action}`` callable) proposes joint
targets for both robots; the learned agent adds a bounded residual to them:

    action[agent] = base[agent] + residual_scale * a[agent],   a in [-1, 1]^25 per agent.

Observation: both robots' proprioceptive fields (``envs.wrappers.PROPRIOCEPTIVE_KEYS``, 72 values
each) and the base action (25 each), concatenated in agent order: only what the robots and the
base policy know, never ground truth. The reward is the env's shared reward (its named terms stay
under the step info's ``reward_terms`` key, for logging only). Centralised, like the paper's single
external computer.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from envs.errors import ConfigError
from envs.wrappers import PROPRIOCEPTIVE_KEYS

BasePolicy = Callable[[dict[str, Any]], dict[str, np.ndarray]]


@dataclass(frozen=True)
class ResidualOptions:
    """Options of the residual view.

    Attributes:
        residual_scale: largest residual added to each joint target [rad].
        include_base_action: append the base policy's targets to the observation.
    """

    residual_scale: float = 0.05
    include_base_action: bool = True

    def __post_init__(self) -> None:
        if not (self.residual_scale > 0 and np.isfinite(self.residual_scale)):
            raise ConfigError(f"residual_scale must be a positive number [rad], got {self.residual_scale!r}")


class ResidualEnv(gym.Env):
    """A single-agent Gymnasium env: residual joint targets for both robots on a base policy.

    Args:
        env: a ``cotransport_v1`` parallel env.
        base_policy: callable ``{agent: obs} -> {agent: joint targets}``; it may have a
            ``reset(observations)`` method, called on every reset.
        options: residual options.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, env: Any, base_policy: BasePolicy, options: ResidualOptions | None = None) -> None:
        self.env = env
        self.base_policy = base_policy
        self.options = options or ResidualOptions()
        self.agents = list(env.possible_agents)
        n = len(self.agents)
        per_obs = sum(
            int(np.prod(env.observation_space(self.agents[0])[k].shape)) for k in PROPRIOCEPTIVE_KEYS
        )
        per_act = env.action_space(self.agents[0]).shape[0]
        self._per_act = per_act
        size = n * (per_obs + (per_act if self.options.include_base_action else 0))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(n * per_act,), dtype=np.float32)
        self._obs: dict[str, Any] = {}
        self._base: dict[str, np.ndarray] = {}

    def _vector(self) -> np.ndarray:
        parts = []
        for agent in self.agents:
            obs = self._obs[agent]
            parts += [np.ravel(obs[k]).astype(np.float32) for k in PROPRIOCEPTIVE_KEYS]
            if self.options.include_base_action:
                parts.append(np.asarray(self._base[agent], dtype=np.float32))
        return np.concatenate(parts)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Resets the env and the base policy.

        A base policy whose ``reset`` takes a second argument (``ScriptedPolicy``) gets the head
        cameras' one-off calibration with it, as ``evaluation.evaluate`` gives it: each observer's
        mask of the other robot (``reference_segmentation``), without which the scripted
        pipeline runs without its visual feedback. It gets None when the env has no cameras.
        """
        super().reset(seed=seed)
        self._obs, infos = self.env.reset(seed=seed)
        reset = getattr(self.base_policy, "reset", None)
        if reset is not None:
            if _takes_two_arguments(reset):
                reset(self._obs, self._calibration())
            else:
                reset(self._obs)
        self._base = self.base_policy(self._obs)
        return self._vector(), {"agents": infos}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Adds the residual to the base policy's targets and steps the env."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if a.shape != self.action_space.shape:
            raise ConfigError(f"residual action must have shape {self.action_space.shape}, got {a.shape}")
        scale = self.options.residual_scale
        actions = {
            agent: np.asarray(self._base[agent]) + scale * a[i * self._per_act : (i + 1) * self._per_act]
            for i, agent in enumerate(self.agents)
        }
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        reward = float(next(iter(rewards.values()))) if rewards else 0.0
        terminated = any(terms.values())
        truncated = any(truncs.values()) and not terminated
        if obs:
            self._obs = obs
            if self.env.agents:
                self._base = self.base_policy(self._obs)
        first = next(iter(infos.values())) if infos else {}
        return (
            self._vector(),
            reward,
            terminated,
            truncated,
            {"reward_terms": first.get("reward_terms", {}), **first},
        )

    def _calibration(self) -> dict[str, np.ndarray] | None:
        """Each head camera's mask of the other robot, right after the reset (None: no cameras)."""
        if not self.env.options.cameras or len(self.agents) < 2:
            return None
        return {agent: self.env.reference_segmentation(agent) for agent in self.agents}

    def render(self) -> np.ndarray:
        """The overview camera."""
        return self.env.render_camera("overview")

    def close(self) -> None:
        """Closes the wrapped env."""
        self.env.close()


def _takes_two_arguments(function: Callable[..., Any]) -> bool:
    """Whether ``function`` accepts a second positional argument (``*args`` included)."""
    kinds = [parameter.kind for parameter in inspect.signature(function).parameters.values()]
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(kind in positional for kind in kinds) >= 2 or inspect.Parameter.VAR_POSITIONAL in kinds


class HoldPosture:
    """The simplest base policy: hold fixed joint targets (default: the nominal carrying posture)."""

    def __init__(self, targets: np.ndarray | None = None) -> None:
        from envs.robot import nominal_posture

        self.targets = (
            np.delete(nominal_posture(), 8) if targets is None else np.asarray(targets, dtype=float)
        )

    def __call__(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """Returns the held targets for every agent."""
        return {agent: self.targets for agent in observations}
