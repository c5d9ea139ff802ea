"""Options of a residual training run: the view, the task, PPO; from ``configs/agents/*.yaml``.

A YAML file holds a mapping with the keys of :class:`TrainConfig`; ``task`` and ``ppo`` are nested
mappings (:class:`agents.walking_task.WalkingTaskOptions`, :class:`PpoOptions`). An unknown key or a
bad value raises ``ConfigError`` naming the valid keys or choices.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from agents.residual import TRAINING_SEEDS
from agents.walking_task import WalkingTaskOptions
from envs.errors import ConfigError
from envs.options_io import from_mapping


class View(str, Enum):
    """How the agents see the task.

    ``PER_ROBOT``: one policy shared by both robots, each with its own observation and action
    (``agents.per_robot``); ``CENTRALISED``: one policy for both robots' legs
    (``agents.residual.ResidualEnv``).
    """

    PER_ROBOT = "per_robot"
    CENTRALISED = "centralised"


def _integer(owner: str, name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{owner}.{name} must be an integer >= {minimum}, got {value!r}")


def _number(owner: str, name: str, value: Any, low: float, high: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{owner}.{name} must be a number in [{low:g}, {high:g}], got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"{owner}.{name} must be a number in [{low:g}, {high:g}], got {value!r}")


@dataclass(frozen=True)
class PpoOptions:
    """PPO's options (stable-baselines3 names; steps count SB3's env slots, one per robot per view).

    Attributes:
        n_steps: rollout length per env slot [steps].
        batch_size: minibatch size [samples].
        n_epochs: passes over a rollout.
        learning_rate: Adam step size [-].
        gamma: discount per 10 ms step [-].
        gae_lambda: GAE's lambda [-].
        clip_range: PPO's ratio clip [-].
        ent_coef: entropy bonus weight [-].
        exploration_std: the policy's initial action std, as a fraction of the residual bound [-]
            (SB3's default 1.0 explores over the whole bound).
        net_arch: hidden layer sizes of the policy and value networks.
    """

    n_steps: int = 1024
    batch_size: int = 256
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.995
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    exploration_std: float = 0.3
    net_arch: tuple[int, ...] = (64, 64)

    def __post_init__(self) -> None:
        owner = "PpoOptions"
        for name in ("n_steps", "batch_size", "n_epochs"):
            _integer(owner, name, getattr(self, name), 1)
        _number(owner, "learning_rate", self.learning_rate, 1e-8, 1.0)
        for name in ("gamma", "gae_lambda"):
            _number(owner, name, getattr(self, name), 0.0, 1.0)
        _number(owner, "clip_range", self.clip_range, 1e-3, 1.0)
        _number(owner, "ent_coef", self.ent_coef, 0.0, 1.0)
        _number(owner, "exploration_std", self.exploration_std, 1e-3, 1.0)
        arch = tuple(self.net_arch) if isinstance(self.net_arch, list | tuple) else self.net_arch
        if (
            not isinstance(arch, tuple)
            or not arch
            or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in arch)
        ):
            raise ConfigError(f"{owner}.net_arch must be a list of layer sizes >= 1, got {self.net_arch!r}")
        object.__setattr__(self, "net_arch", arch)


@dataclass(frozen=True)
class TrainConfig:
    """A training run.

    Attributes:
        view: ``View`` (or its value, ``per_robot`` or ``centralised``).
        task: the walking task.
        ppo: PPO's options.
        timesteps: SB3 timesteps of the whole run (a resumed run continues up to them); the
            per-robot view counts one per robot per 10 ms tick.
        seed: seeds PPO, the networks and the envs' first episodes (then their episode seeds).
        n_envs: parallel envs (worker processes when above 1).
        checkpoint_every: timesteps between checkpoints (model and normalisation statistics).
        normalize_reward: scale the rewards by a running estimate of the return's std.
        torch_threads: threads of the training process's torch (the workers run no torch).
    """

    view: View = View.PER_ROBOT
    task: WalkingTaskOptions = field(default_factory=WalkingTaskOptions)
    ppo: PpoOptions = field(default_factory=PpoOptions)
    timesteps: int = 100_000
    seed: int = 0
    n_envs: int = 1
    checkpoint_every: int = 50_000
    normalize_reward: bool = True
    torch_threads: int = 1

    def __post_init__(self) -> None:
        owner = "TrainConfig"
        try:
            object.__setattr__(self, "view", View(self.view))
        except ValueError:
            choices = ", ".join(v.value for v in View)
            raise ConfigError(f"{owner}.view must be one of {choices}, got {self.view!r}") from None
        for name, minimum in (("timesteps", 1), ("seed", 0), ("n_envs", 1), ("checkpoint_every", 1),
                              ("torch_threads", 1)):  # fmt: skip
            _integer(owner, name, getattr(self, name), minimum)
        if self.n_envs > 64:
            raise ConfigError(f"{owner}.n_envs must be at most 64, got {self.n_envs}")
        slots = self.n_envs * (2 if self.view is View.PER_ROBOT else 1)
        if self.seed + slots > TRAINING_SEEDS.stop:
            raise ConfigError(
                f"{owner}.seed must leave its envs' seeds in the training seeds "
                f"[0, {TRAINING_SEEDS.stop}), got {self.seed} for {slots} env slots"
            )
        if not isinstance(self.normalize_reward, bool):
            raise ConfigError(
                f"{owner}.normalize_reward must be true or false, got {self.normalize_reward!r}"
            )

    @property
    def slots(self) -> int:
        """SB3 env slots: ``n_envs`` x 2 robots (per robot) or ``n_envs`` (centralised)."""
        return self.n_envs * (2 if self.view is View.PER_ROBOT else 1)

    def as_dict(self) -> dict[str, Any]:
        """Plain values (YAML-writable), the view as its value."""
        values = dataclasses.asdict(self)
        values["view"] = self.view.value
        values["ppo"]["net_arch"] = list(self.ppo.net_arch)
        values["task"] = {k: _lists(v) for k, v in values["task"].items()}
        return values

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrainConfig:
        """A config from a (nested) mapping (:mod:`envs.options_io`, the env's and the policy's reader).

        Raises:
            ConfigError: an unknown key (with the valid ones), a value of the wrong kind or one
                the config rejects.
        """
        return from_mapping(cls, values, "training config", ConfigError)

    @classmethod
    def from_yaml(cls, path: str | Path, **overrides: Any) -> TrainConfig:
        """A config from a YAML file (``configs/agents/*.yaml``), then keyword overrides."""
        try:
            values = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"cannot read training config {path}: {exc}") from exc
        if not isinstance(values, Mapping):
            raise ConfigError(f"training config {path} must hold a mapping")
        return cls.from_dict({**values, **overrides})


def _lists(value: Any) -> Any:
    """Tuples (nested ones too) as lists, for YAML."""
    if isinstance(value, tuple | list):
        return [_lists(v) for v in value]
    return value
