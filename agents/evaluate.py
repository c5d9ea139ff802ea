"""Evaluation of the walking task: the base alone or base + a trained residual, on held-out seeds.

A trained residual acts as in training: its observation normalised by the statistics saved beside
the model (``NAME.vecnormalize.pkl``), PPO's deterministic (mean) action. Each episode's metrics
come from the env's infos (ground truth, for metrics only; the policy sees its observations).
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from agents.per_robot import PerRobotResidualEnv
from agents.residual import HELD_OUT_SEEDS, TRAINING_SEEDS, TUNING_SEEDS
from agents.train import stats_path
from agents.train_config import TrainConfig, View
from agents.walking_task import WalkingTaskOptions, centralised_env, per_robot_env
from envs.errors import ConfigError


class Outcome(str, Enum):
    """How an episode ended (the env's termination causes, and the time limit)."""

    DELIVERED = "goal_reached"
    FALL = "fall"
    GRASP_BROKEN = "grasp_broken"
    COLLISION = "collision"
    DIVERGED = "simulation_diverged"
    TRUNCATED = "truncated"


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode (ground truth from the env's infos).

    Attributes:
        seed: the reset seed.
        outcome: how it ended.
        ticks: 10 ms steps.
        distance_to_goal: the table centre's distance to the path's end at the end [m].
        sync_mm: mean planar sync error (robot 2 in robot 1's frame, less the nominal) [mm].
        max_tilt_deg: largest table tilt [deg].
        effort: mean summed squared servo torque per tick, both robots [(N m)^2].
    """

    seed: int
    outcome: Outcome
    ticks: int
    distance_to_goal: float
    sync_mm: float
    max_tilt_deg: float
    effort: float

    @property
    def delivered(self) -> bool:
        """Whether the task succeeded (``goal_reached``)."""
        return self.outcome is Outcome.DELIVERED


def check_held_out(seeds: Sequence[int]) -> None:
    """Raises ``ConfigError`` unless every seed is held out (none a training episode's seed)."""
    overlap = [s for s in seeds if s in TRAINING_SEEDS or s not in HELD_OUT_SEEDS]
    if overlap:
        raise ConfigError(
            f"evaluation seeds {overlap[:5]} are not held out: use seeds in "
            f"[{HELD_OUT_SEEDS.start}, {HELD_OUT_SEEDS.stop}) (training draws from "
            f"[{TRAINING_SEEDS.start}, {TRAINING_SEEDS.stop}))"
        )


class TrainedResidual:
    """A saved residual policy: ``model.zip``, its statistics and its run's ``config.yaml``.

    Args:
        model: the model file (``OUT/model.zip`` or ``OUT/checkpoints/step_N.zip``).

    Attributes:
        config: the training run's config (its view and task).
    """

    def __init__(self, model: Path) -> None:
        from stable_baselines3 import PPO

        model = Path(model)
        self.path = model
        self.config = self.config_of(model)
        self.model = PPO.load(model, device="cpu")
        with open(stats_path(model), "rb") as f:
            self.stats = pickle.load(f)  # a VecNormalize without its env: its running statistics
        self.stats.training = False

    @staticmethod
    def config_of(model: Path) -> TrainConfig:
        """A saved residual's training config, without loading the model (no torch in the caller).

        Raises:
            ConfigError: the model, its statistics or its run's ``config.yaml`` is missing.
        """
        model = Path(model)
        folder = model.parent.parent if model.parent.name == "checkpoints" else model.parent
        files = [model, stats_path(model), folder / "config.yaml"]
        missing = [str(p) for p in files if not p.is_file()]
        if missing:
            raise ConfigError(f"residual model {model}: missing {', '.join(missing)}")
        return TrainConfig.from_yaml(folder / "config.yaml")

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic residual for one observation (or a batch), in [-1, 1]."""
        normalised = self.stats.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(normalised, deterministic=True)[0]


def _step(view: Any, act: Callable[[Any], Any] | None, obs: Any) -> tuple[Any, bool, dict[str, Any]]:
    """One step of either view with ``act``'s residual (zero when None): observation, done, info."""
    if isinstance(view, PerRobotResidualEnv):
        actions = {
            a: np.zeros(view.action_space(a).shape, np.float32) if act is None else act(o)
            for a, o in obs.items()
        }
        obs, _, terms, truncs, infos = view.step(actions)
        return obs, any(terms.values()) or any(truncs.values()), next(iter(infos.values()))
    residual = np.zeros(view.action_space.shape, np.float32) if act is None else act(obs)
    obs, _, terminated, truncated, info = view.step(residual)
    return obs, terminated or truncated, info


def run_episode(view: Any, act: Callable[[Any], Any] | None, seed: int) -> EpisodeResult:
    """One episode of a view (per robot or centralised).

    Args:
        view: a ``PerRobotResidualEnv`` or a ``ResidualEnv``.
        act: observation -> residual (per robot: one robot's), or None for a zero residual.
        seed: the reset seed.
    """
    obs, _ = view.reset(seed=seed)
    scale = view.core.env.options.reward.effort
    sync, effort, tilt, ticks, done = [], [], 0.0, 0, False
    while not done:
        obs, done, info = _step(view, act, obs)
        ticks += 1
        sync.append(float(np.hypot(*info["sync_error"][:2])))
        tilt = max(tilt, float(info["table_tilt"]))
        effort.append(-float(info["reward_terms"]["effort"]) / scale if scale > 0 else np.nan)
    return EpisodeResult(
        seed=seed,
        outcome=Outcome(info.get("termination") or Outcome.TRUNCATED.value),
        ticks=ticks,
        distance_to_goal=float(info["distance_to_goal"]),
        sync_mm=1e3 * float(np.mean(sync)),
        max_tilt_deg=float(np.degrees(tilt)),
        effort=float(np.mean(effort)),
    )


def make_view(view: View, task: WalkingTaskOptions) -> Any:
    """The task's view."""
    return per_robot_env(task) if view is View.PER_ROBOT else centralised_env(task)


def evaluate(
    view: View,
    task: WalkingTaskOptions,
    seeds: Sequence[int],
    policy: TrainedResidual | None = None,
    tuning: bool = False,
) -> list[EpisodeResult]:
    """The base (``policy`` None) or base + ``policy`` on the held-out ``seeds``.

    Args:
        view: the view (a zero residual gives the same episodes in both).
        task: the task.
        seeds: held-out seeds (``tuning``: tuning seeds).
        policy: a trained residual, or None for the base alone.
        tuning: the base alone on ``TUNING_SEEDS``, as the task's fault ranges were fixed.

    Raises:
        ConfigError: a seed that is not held out (or, ``tuning``, not a tuning seed, or a policy).
    """
    if tuning:
        if policy is not None or not all(s in TUNING_SEEDS for s in seeds):
            raise ConfigError(
                f"tuning runs the base alone on tuning seeds in [{TUNING_SEEDS.start}, {TUNING_SEEDS.stop})"
            )
    else:
        check_held_out(seeds)
    env = make_view(view, task)
    act = None if policy is None else policy.act
    results = [run_episode(env, act, seed) for seed in seeds]
    env.close()
    return results
