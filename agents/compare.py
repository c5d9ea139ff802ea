"""Train a residual PPO agent on a base policy in one process, and compare it with the base alone.

The first residual sketch (all 25 joints of both robots, one seed, SB3's default exploration), kept
for ``benchmarks.residual --base hold|scripted``; ``agents.train`` trains the walking task's
residuals (per robot or centralised, vectorised, resumable).

    python -m agents.compare --base hold --timesteps 20000 --out runs/agents/residual [--map paper_1]
        [--faults none] [--max-cycles 500] [--eval-episodes 3]

``--base hold`` holds the nominal posture (a quick sanity baseline); ``--base scripted`` uses the
paper's scripted pipeline (``baseline.policy.ScriptedPolicy``, cameras on and calibrated as in
``evaluation.evaluate``, much slower). The model is saved as ``OUT/model.zip``; ``OUT/compare.json``
holds, for the base alone and for base + residual, the mean episode return and each evaluation
episode's summary (``EpisodeSummary``: return, length, how it ended, the distance left to the goal,
the mean sync error), over ``--eval-episodes`` seeded episodes (seeds 1000, 1001, ...; they differ
only under a fault set that draws noise, such as ``noise``). ``benchmarks.residual`` runs this on
the scripted pipeline and prints the comparison.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.residual import HoldPosture, ResidualEnv, ResidualOptions
from envs import cotransport_v1
from envs.errors import ConfigError


@dataclass(frozen=True)
class TrainOptions:
    """Options of a residual training run.

    Attributes:
        base: ``"hold"`` or ``"scripted"``.
        map: env map.
        timesteps: PPO environment steps.
        max_cycles: episode length in control ticks.
        residual_scale: largest residual [rad].
        seed: seed of PPO and of the env.
        n_steps: PPO rollout length.
        faults: a fault set of ``evaluation.episode.FAULTS`` for training and evaluation.
    """

    base: str = "hold"
    map: str = "paper_1"
    timesteps: int = 20000
    max_cycles: int = 500
    residual_scale: float = 0.05
    seed: int = 0
    n_steps: int = 512
    faults: str = "none"

    def __post_init__(self) -> None:
        from evaluation.episode import FAULTS

        if self.base not in BASES:
            raise ConfigError(f"unknown base policy {self.base!r}; choices: {', '.join(BASES)}")
        if self.faults not in FAULTS:
            raise ConfigError(f"unknown fault set {self.faults!r}; choices: {', '.join(FAULTS)}")
        for name in ("timesteps", "max_cycles", "n_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"TrainOptions.{name} must be an integer >= 1, got {value!r}")


BASES = ("hold", "scripted")
"""The base policies ``--base`` names."""


@dataclass(frozen=True)
class EpisodeSummary:
    """One evaluation episode of the residual env (ground truth from the env's infos, for metrics).

    Attributes:
        seed: the reset seed.
        episode_return: the summed shared reward.
        ticks: control ticks stepped (10 ms each).
        end: the env's termination cause (``goal_reached``, ``fall``, ...) or ``truncated``.
        distance_to_goal: the table centre's distance to the goal at the end [m].
        sync_x_mm: mean sync error in X over the episode [mm].
        sync_y_mm: mean sync error in Y [mm].
        sync_yaw_mrad: mean sync error in yaw [mrad].
    """

    seed: int
    episode_return: float
    ticks: int
    end: str
    distance_to_goal: float
    sync_x_mm: float
    sync_y_mm: float
    sync_yaw_mrad: float


def make_env(options: TrainOptions) -> ResidualEnv:
    """The residual env for these options."""
    from envs.fault_sets import fault_set
    from envs.maps.resolve import resolve_map

    cameras = options.base == "scripted"
    spec = resolve_map(options.map)
    faults = fault_set(options.faults, spec).env_options()
    env = cotransport_v1.parallel_env(map=spec, cameras=cameras, max_cycles=options.max_cycles, **faults)
    if options.base == "hold":
        base: Any = HoldPosture()
    elif options.base == "scripted":
        from baseline.policy import ScriptedPolicy

        base = ScriptedPolicy.for_env(env)
    return ResidualEnv(env, base, ResidualOptions(residual_scale=options.residual_scale))


def _end(terminated: bool, truncated: bool, info: dict[str, Any]) -> str | None:
    """How a step ended its episode: the env's termination cause, ``truncated``, or None (it goes on)."""
    if terminated:
        return str(info.get("termination", "terminated"))
    return "truncated" if truncated else None


class EpisodeEnds(gym.Wrapper):
    """Records how each episode ended while PPO trains on the wrapped residual env.

    Attributes:
        ends: per finished episode, the env's termination cause or ``truncated``.
    """

    def __init__(self, env: ResidualEnv) -> None:
        super().__init__(env)
        self.ends: list[str] = []

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        """Steps the env; notes the end of an episode."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        end = _end(terminated, truncated, info)
        if end is not None:
            self.ends.append(end)
        return obs, reward, terminated, truncated, info


def run_episode(env: ResidualEnv, act: Any, seed: int) -> EpisodeSummary:
    """One episode, where ``act(obs)`` gives the residual action.

    Args:
        env: the residual env.
        act: observation -> residual action in [-1, 1].
        seed: the reset seed.

    Returns:
        The episode's summary.
    """
    obs, _ = env.reset(seed=seed)
    total, ticks, end = 0.0, 0, None
    sync: list[np.ndarray] = []
    info: dict[str, Any] = {}
    while end is None:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += reward
        ticks += 1
        if "sync_error" in info:  # ground truth, for the summary only: the agent sees ``obs``
            sync.append(np.asarray(info["sync_error"], dtype=float))
        end = _end(terminated, truncated, info)
    mean = np.mean(sync, axis=0) if sync else np.full(3, np.nan)
    return EpisodeSummary(
        seed=seed,
        episode_return=float(total),
        ticks=ticks,
        end=end,
        distance_to_goal=float(info.get("distance_to_goal", np.nan)),
        sync_x_mm=float(1e3 * mean[0]),
        sync_y_mm=float(1e3 * mean[1]),
        sync_yaw_mrad=float(1e3 * mean[2]),
    )


def train(options: TrainOptions, out: Path, eval_episodes: int = 3) -> dict[str, Any]:
    """Trains PPO, saves it, and compares it with the base policy alone.

    Returns:
        ``base``, ``timesteps``, ``base_return`` and ``residual_return`` (means over the
        evaluation episodes), ``train_s`` (wall time of the training [s]) and ``episodes``:
        ``{"base": [...], "residual": [...]}``, each an ``EpisodeSummary`` as a dict;
        ``training_episodes``: how the training's episodes ended (cause -> count; the last one,
        cut off by the step budget, is not counted).
    """
    from stable_baselines3 import PPO

    if eval_episodes < 1:
        raise ConfigError(f"eval_episodes must be >= 1, got {eval_episodes}")
    env = make_env(options)
    log = EpisodeEnds(env)
    model = PPO("MlpPolicy", log, n_steps=options.n_steps, batch_size=64, seed=options.seed, verbose=0)
    started = time.perf_counter()
    model.learn(total_timesteps=options.timesteps)
    train_s = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    seeds = range(1000, 1000 + eval_episodes)
    base = [run_episode(env, lambda _o: zero, s) for s in seeds]
    learned = [run_episode(env, lambda o: model.predict(o, deterministic=True)[0], s) for s in seeds]
    result = {
        "base": options.base,
        "timesteps": options.timesteps,
        "options": asdict(options),
        "base_return": float(np.mean([e.episode_return for e in base])),
        "residual_return": float(np.mean([e.episode_return for e in learned])),
        "train_s": train_s,
        "training_episodes": dict(sorted(Counter(log.ends).items())),
        "episodes": {"base": [asdict(e) for e in base], "residual": [asdict(e) for e in learned]},
    }
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    env.close()
    return result


def main() -> None:
    """Command line entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default="hold", choices=list(BASES))
    p.add_argument("--map", default="paper_1")
    p.add_argument("--timesteps", type=int, default=20000)
    p.add_argument("--max-cycles", type=int, default=500)
    p.add_argument("--eval-episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--faults", default="none", help="a fault set of evaluation.episode.FAULTS")
    p.add_argument("--out", type=Path, default=Path("runs/agents/residual"))
    args = p.parse_args()
    options = TrainOptions(
        base=args.base, map=args.map, timesteps=args.timesteps, max_cycles=args.max_cycles, seed=args.seed,
        faults=args.faults,
    )  # fmt: skip
    result = train(options, args.out, args.eval_episodes)
    print(f"{'policy':<24}{'mean return':>12}")
    print(f"{options.base:<24}{result['base_return']:>12.3f}")
    print(f"{options.base + ' + residual':<24}{result['residual_return']:>12.3f}")
    print(f"wrote {args.out}/model.zip and compare.json")


if __name__ == "__main__":
    main()
