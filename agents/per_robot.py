"""The per-robot PettingZoo view of a residual task, and its parameter-sharing vector env for SB3.

``PerRobotResidualEnv`` is a ``ParallelEnv`` over the same ``ResidualCore`` as the centralised
``agents.residual.ResidualEnv``: each robot observes only its own proprioception
(``PROPRIOCEPTIVE_KEYS``, 72 values), its own base action (25) and a one-hot agent id (2), and acts
with its own residual in [-1, 1]^k (k = 11 on the legs). Both get the shared reward.

``shared_policy_vec_env`` trains one policy for both robots (parameter sharing): SuperSuit turns
each parallel env into a vector env with one slot per robot (``pettingzoo_env_to_vec_env_v1``)
and concatenates ``n_envs`` copies (``concat_vec_envs_v1``, one process each when ``n_envs > 1``).
SuperSuit's own stable-baselines3 wrapper (``base_class="stable_baselines3"``) has no ``seed()``,
so ``PPO(..., seed=0)`` fails with ``'ConcatVecEnv' object has no attribute 'seed'``;
``SeededVecEnv`` is the small adapter used instead: SB3's ``VecEnv`` interface on SuperSuit's
gymnasium-style vector env, whose ``seed(s)`` seeds the next reset (slot ``i``'s env with ``s + i``,
as SB3's own vector envs do), and which marks truncations (``TimeLimit.truncated``) so that PPO
bootstraps them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env import VecEnv

from agents.residual import BasePolicy, ResidualCore, ResidualOptions


class PerRobotResidualEnv(ParallelEnv):
    """Each robot its own observation and residual action on a base policy (PettingZoo parallel).

    Args:
        env: a ``cotransport_v1`` parallel env.
        base_policy: callable ``{agent: obs} -> {agent: joint targets}`` (optional ``reset``).
        options: residual options.
        rebuild: a picklable callable that builds this view anew; when given, the view pickles
            as that callable (the MuJoCo and QP objects inside do not pickle), so that SuperSuit
            can copy it into worker processes.
    """

    metadata = {"name": "cotransport_residual_v1", "render_modes": []}

    def __init__(
        self,
        env: Any,
        base_policy: BasePolicy,
        options: ResidualOptions | None = None,
        rebuild: Callable[[], PerRobotResidualEnv] | None = None,
    ) -> None:
        self.options = options or ResidualOptions()
        self.core = ResidualCore(env, base_policy, self.options)
        self.env = env
        self.possible_agents = list(self.core.agents)
        self.agents: list[str] = []
        self.render_mode = None
        self._rebuild = rebuild
        n = len(self.possible_agents)
        size = self.core.obs_size + n
        self._obs_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(len(self.core.index),), dtype=np.float32)
        self._ids = {a: np.eye(n, dtype=np.float32)[i] for i, a in enumerate(self.possible_agents)}

    def __getstate__(self) -> dict[str, Any]:
        if self._rebuild is None:
            raise TypeError("a PerRobotResidualEnv pickles only when built with rebuild=")
        return {"rebuild": self._rebuild}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state["rebuild"]().__dict__)

    def observation_space(self, agent: str) -> spaces.Box:
        """One robot's observation: proprioception, base action, agent id (float32)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        """One robot's residual in [-1, 1] per joint (scaled by ``residual_scale`` [rad])."""
        return self._act_space

    def _observations(self) -> dict[str, np.ndarray]:
        size, out = self.core.obs_size, {}
        for agent in self.possible_agents:
            obs = np.empty(size + len(self._ids), dtype=np.float32)
            self.core.features(agent, obs)
            obs[size:] = self._ids[agent]
            out[agent] = obs
        return out

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Resets the env (``options``: its per-episode options) and the base policy."""
        infos = self.core.reset(seed, options)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: dict(infos.get(a, {})) for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Adds each robot's residual to its base targets and steps the env (one 10 ms tick)."""
        missing = sorted(set(self.agents) - set(actions))
        if missing:
            from envs.errors import ActionError

            raise ActionError(f"residual actions missing for {missing}; agents: {self.agents}")
        reward, terminated, truncated, info = self.core.step(actions)
        agents = self.agents
        observations = self._observations()
        if terminated or truncated:
            self.agents = []
        return (
            observations,
            dict.fromkeys(agents, reward),
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            {a: dict(info) for a in agents},
        )

    def state(self) -> np.ndarray:
        """The env's privileged state (for centralised critics and metrics, never a policy input)."""
        return self.env.state()

    def close(self) -> None:
        """Closes the wrapped env."""
        self.env.close()


class SeededVecEnv(VecEnv):
    """SB3's ``VecEnv`` on SuperSuit's concatenated vector env, with a working ``seed()``.

    Args:
        venv: ``supersuit.concat_vec_envs_v1(..., base_class="gymnasium")``'s vector env.
    """

    def __init__(self, venv: Any) -> None:
        self.venv = venv
        self._pending_seed: int | None = None
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.observation_space, venv.action_space)

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seeds the next reset: slot ``i``'s env with ``seed + i`` (SuperSuit's convention)."""
        self._pending_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Resets every env (seeded when ``seed()`` was called since the last reset)."""
        seed, self._pending_seed = self._pending_seed, None
        observations, self.reset_infos = self.venv.reset(seed=seed)
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        """Keeps the actions for ``step_wait``."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Steps every env; a finished one resets itself (its last observation in the info)."""
        observations, rewards, terminations, truncations, infos = self.venv.step(self._actions)
        infos = list(infos)
        for i, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncations[i]) and not bool(terminations[i])
        dones = np.logical_or(terminations, truncations)
        return observations, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        """Closes the envs (and their worker processes)."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The SB3 interface's attribute read; only ``render_mode`` is known here."""
        if attr_name == "render_mode":
            return [None] * self.num_envs
        raise AttributeError(f"SeededVecEnv does not forward attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Not supported: the envs live in SuperSuit's workers."""
        raise AttributeError(f"SeededVecEnv cannot set {attr_name!r} on SuperSuit's envs")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        """Not supported: the envs live in SuperSuit's workers."""
        raise AttributeError(f"SeededVecEnv cannot call {method_name!r} on SuperSuit's envs")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No slot is wrapped in a Gymnasium wrapper (they are robots of parallel envs)."""
        return [False] * self.num_envs


def shared_policy_vec_env(make_view: Callable[[], PerRobotResidualEnv], n_envs: int) -> SeededVecEnv:
    """``n_envs`` copies of a per-robot view as one SB3 vector env of ``n_envs x robots`` slots.

    Args:
        make_view: builds the view (it must pickle: built with ``rebuild=``).
        n_envs: parallel envs; above 1 each runs in its own SuperSuit worker process.

    Returns:
        The vector env (seed it with ``seed()`` or through ``PPO(seed=...)``).
    """
    import supersuit as ss

    markov = ss.pettingzoo_env_to_vec_env_v1(make_view())
    workers = n_envs if n_envs > 1 else 0
    return SeededVecEnv(ss.concat_vec_envs_v1(markov, n_envs, num_cpus=workers, base_class="gymnasium"))
