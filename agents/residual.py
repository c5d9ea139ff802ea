"""Residual learning on top of a scripted policy: a centralised Gymnasium view of ``cotransport_v1``.

``ResidualEnv`` wraps the PettingZoo env for stable-baselines3. Each step, the base policy (the
paper's scripted pipeline, or any ``{agent: obs} -> {agent: action}`` callable) proposes joint
targets for both robots; the learned agent adds a bounded residual to them:

    action[agent][joints] = base[agent][joints] + residual_scale * a[agent],   a in [-1, 1]^k per agent,

on the ``joints`` of ``ResidualOptions`` (all 25, or the legs' 11: ``LEG_JOINTS``); the others keep
the base's targets. A zero residual gives the base's targets exactly.

Observation: both robots' proprioceptive fields (``envs.wrappers.PROPRIOCEPTIVE_KEYS``, 72 values
each) and the base action (25 each), concatenated in agent order: only what the robots and the
base policy know, never ground truth. The reward is the env's shared reward (its named terms stay
under the step info's ``reward_terms`` key, for logging only), plus ``goal_bonus`` on a delivery.
Centralised, like the paper's single external computer. ``agents.per_robot`` has the per-robot
PettingZoo view of the same core (``ResidualCore``).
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

N_JOINTS = 25
"""Actuated joints per robot (the env's action size)."""

BasePolicy = Callable[[dict[str, Any]], dict[str, np.ndarray]]


TRAINING_SEEDS = range(0, 1_000_000)
"""The episode seeds training draws from; evaluations use ``HELD_OUT_SEEDS``, disjoint from them."""
HELD_OUT_SEEDS = range(1_000_000, 2_000_000)
"""The episode seeds held out for evaluation."""
TUNING_SEEDS = range(2_000_000, 3_000_000)
"""The episode seeds on which the task's fault ranges were fixed (the base alone), before training."""
LEG_JOINTS = tuple(range(2, 13))
"""The leg joints' indices in the 25 actuated joints (LHipYawPitch ... RAnkleRoll)."""


@dataclass(frozen=True)
class ResidualOptions:
    """Options of the residual views.

    Attributes:
        residual_scale: largest residual added to each joint target [rad].
        include_base_action: append the base policy's targets to the observation.
        joints: indices (in ``ACTUATED_JOINT_NAMES`` order) of the joints the residual acts on,
            ``LEG_JOINTS`` for the legs only; None: all 25.
        goal_bonus: reward added on the step the env ends the episode with ``goal_reached`` [-]
            (0: the env's shared reward alone), so that a delivery is worth more than its
            progress terms.
    """

    residual_scale: float = 0.05
    include_base_action: bool = True
    joints: tuple[int, ...] | None = None
    goal_bonus: float = 0.0

    def __post_init__(self) -> None:
        if not (self.residual_scale > 0 and np.isfinite(self.residual_scale)):
            raise ConfigError(f"residual_scale must be a positive number [rad], got {self.residual_scale!r}")
        if self.joints is not None:
            joints = tuple(self.joints)
            if (
                not joints
                or len(set(joints)) != len(joints)
                or not all(
                    isinstance(j, int) and not isinstance(j, bool) and 0 <= j < N_JOINTS for j in joints
                )
            ):
                raise ConfigError(
                    f"joints must be None or distinct joint indices in [0, {N_JOINTS}) (LEG_JOINTS: the "
                    f"legs), got {self.joints!r}"
                )
            object.__setattr__(self, "joints", joints)
        if not (np.isfinite(self.goal_bonus) and self.goal_bonus >= 0):
            raise ConfigError(f"goal_bonus must be a number >= 0, got {self.goal_bonus!r}")

    @property
    def joint_index(self) -> np.ndarray:
        """The residual's joint indices (all 25 when ``joints`` is None)."""
        return np.arange(N_JOINTS) if self.joints is None else np.array(self.joints)


class ResidualCore:
    """What both views share: the base policy's targets, plus residuals, stepped on the env.

    Args:
        env: a ``cotransport_v1`` parallel env.
        base_policy: callable ``{agent: obs} -> {agent: joint targets}``, with an optional
            ``reset`` (see :meth:`reset`).
        options: residual options.

    Attributes:
        obs: the last observations per agent.
        base: the base policy's targets for the next step per agent [rad].
        episode_seed: the current episode's reset seed (None: unseeded).
    """

    def __init__(self, env: Any, base_policy: BasePolicy, options: ResidualOptions) -> None:
        self.env = env
        self.base_policy = base_policy
        self.options = options
        self.agents = list(env.possible_agents)
        self.index = options.joint_index
        self.obs: dict[str, Any] = {}
        self.base: dict[str, np.ndarray] = {}
        self.episode_seed: int | None = None
        self._seeds: np.random.Generator | None = None
        space = env.observation_space(self.agents[0])
        self._sizes = [(k, int(np.prod(space[k].shape))) for k in PROPRIOCEPTIVE_KEYS]
        self.obs_size = sum(n for _, n in self._sizes) + (N_JOINTS if options.include_base_action else 0)

    def reset(self, seed: int | None, options: dict | None) -> dict[str, Any]:
        """Resets the env and the base policy; returns the env's infos.

        A seeded reset runs the episode of that seed and seeds the stream of the next episodes'
        seeds: an unseeded reset (a vector env's automatic one) then draws its episode's seed
        from ``TRAINING_SEEDS`` (``episode_seed``), so that every training episode has a seed
        and none is a held-out one.

        A base policy whose ``reset`` takes a second argument (``ScriptedPolicy``) gets the head
        cameras' one-off calibration with it, as ``evaluation.evaluate`` gives it: each observer's
        mask of the other robot (``reference_segmentation``), without which the scripted
        pipeline runs without its visual feedback. It gets None when the env has no cameras.
        """
        if seed is not None:
            self._seeds = np.random.default_rng(seed)
            episode = seed
        elif self._seeds is not None:
            episode = int(self._seeds.integers(TRAINING_SEEDS.start, TRAINING_SEEDS.stop))
        else:
            episode = None
        self.obs, infos = self.env.reset(seed=episode, options=options)
        self.episode_seed = episode
        reset = getattr(self.base_policy, "reset", None)
        if reset is not None:
            if _takes_two_arguments(reset):
                reset(self.obs, self._calibration())
            else:
                reset(self.obs)
        self.base = self.base_policy(self.obs)
        return infos

    def features(self, agent: str, out: np.ndarray | None = None) -> np.ndarray:
        """One robot's observation features: its proprioception (and the base's targets), float32.

        Args:
            agent: the robot.
            out: a float32 array of at least ``obs_size`` to write them into (its first
                ``obs_size`` entries), or None for a new one.

        Returns:
            The features (``out[:obs_size]`` when given).
        """
        obs = self.obs[agent]
        if out is None:
            out = np.empty(self.obs_size, dtype=np.float32)
        i = 0
        for key, size in self._sizes:
            out[i : i + size] = obs[key].reshape(-1)
            i += size
        if self.options.include_base_action:
            out[i : i + N_JOINTS] = self.base[agent]
        return out[: self.obs_size]

    def step(self, residuals: dict[str, np.ndarray]) -> tuple[float, bool, bool, dict[str, Any]]:
        """Adds ``residual_scale`` x each agent's residual in [-1, 1] (clipped) to the base, steps.

        Returns:
            ``(reward, terminated, truncated, info)``: the shared reward (plus the goal bonus),
            and the first agent's info (ground truth, for rewards and metrics only).
        """
        scale, index = self.options.residual_scale, self.index
        actions = {}
        for agent in self.agents:
            target = np.array(self.base[agent], dtype=np.float64)
            target[index] += scale * np.clip(np.asarray(residuals[agent], dtype=np.float64), -1.0, 1.0)
            actions[agent] = target
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        reward = float(next(iter(rewards.values()))) if rewards else 0.0
        terminated = any(terms.values())
        truncated = any(truncs.values()) and not terminated
        if obs:
            self.obs = obs
            if self.env.agents:
                self.base = self.base_policy(self.obs)
        info = next(iter(infos.values())) if infos else {}
        if terminated and info.get("termination") == "goal_reached":
            reward += self.options.goal_bonus
        return reward, terminated, truncated, info

    def _calibration(self) -> dict[str, np.ndarray] | None:
        """Each head camera's mask of the other robot, right after the reset (None: no cameras)."""
        if not self.env.options.cameras or len(self.agents) < 2:
            return None
        return {agent: self.env.reference_segmentation(agent) for agent in self.agents}


class ResidualEnv(gym.Env):
    """The centralised single-agent Gymnasium view: one residual for both robots on a base policy.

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
        self.core = ResidualCore(env, base_policy, self.options)
        self.agents = self.core.agents
        n, k = len(self.agents), len(self.core.index)
        self._per_act = k
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(n * self.core.obs_size,), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(n * k,), dtype=np.float32)

    def _vector(self) -> np.ndarray:
        size = self.core.obs_size
        out = np.empty(len(self.agents) * size, dtype=np.float32)
        for i, agent in enumerate(self.agents):
            self.core.features(agent, out[i * size : (i + 1) * size])
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Resets the env (``options``: its per-episode options) and the base policy."""
        super().reset(seed=seed)
        infos = self.core.reset(seed, options)
        return self._vector(), {"agents": infos}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Adds the residual to the base policy's targets and steps the env."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ConfigError(f"residual action must have shape {self.action_space.shape}, got {a.shape}")
        k = self._per_act
        reward, terminated, truncated, info = self.core.step(
            {agent: a[i * k : (i + 1) * k] for i, agent in enumerate(self.agents)}
        )
        return (
            self._vector(),
            reward,
            terminated,
            truncated,
            {"reward_terms": info.get("reward_terms", {}), **info},
        )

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
