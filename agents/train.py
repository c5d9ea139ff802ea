"""Train a residual PPO agent on top of a base policy, and compare it with the base alone.

    python -m agents.train --base hold --timesteps 20000 --out runs/agents/residual [--map paper_1]

``--base hold`` holds the nominal posture (a quick sanity baseline); ``--base scripted`` uses the
paper's scripted pipeline (``baseline.policy.ScriptedPolicy``, cameras on, much slower). The model is
saved as ``OUT/model.zip``; ``OUT/compare.json`` holds the mean episode return of base and
base + residual over ``--eval-episodes`` seeded episodes.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.residual import HoldPosture, ResidualEnv, ResidualOptions
from envs import cotransport_v0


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
    """

    base: str = "hold"
    map: str = "paper_1"
    timesteps: int = 20000
    max_cycles: int = 500
    residual_scale: float = 0.05
    seed: int = 0
    n_steps: int = 512


def make_env(options: TrainOptions) -> ResidualEnv:
    """The residual env for these options."""
    cameras = options.base == "scripted"
    env = cotransport_v0.parallel_env(map=options.map, cameras=cameras, max_cycles=options.max_cycles)
    if options.base == "hold":
        base: Any = HoldPosture()
    elif options.base == "scripted":
        from baseline.policy import ScriptedPolicy

        base = ScriptedPolicy.for_env(env)
    else:
        raise ValueError(f"unknown base policy {options.base!r}; choices: hold, scripted")
    return ResidualEnv(env, base, ResidualOptions(residual_scale=options.residual_scale))


def episode_return(env: ResidualEnv, act: Any, seed: int) -> float:
    """Return of one episode, where ``act(obs)`` gives the residual action."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += reward
        done = terminated or truncated
    return total


def train(options: TrainOptions, out: Path, eval_episodes: int = 3) -> dict[str, float]:
    """Trains PPO, saves it, and compares it with the base policy alone.

    Returns:
        ``{"base_return": ..., "residual_return": ..., "timesteps": ...}``.
    """
    from stable_baselines3 import PPO

    env = make_env(options)
    model = PPO("MlpPolicy", env, n_steps=options.n_steps, batch_size=64, seed=options.seed, verbose=0)
    model.learn(total_timesteps=options.timesteps)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    seeds = range(1000, 1000 + eval_episodes)
    base = [episode_return(env, lambda _o: zero, s) for s in seeds]
    learned = [episode_return(env, lambda o: model.predict(o, deterministic=True)[0], s) for s in seeds]
    result = {
        "base": options.base,
        "timesteps": options.timesteps,
        "base_return": float(np.mean(base)),
        "residual_return": float(np.mean(learned)),
    }
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    env.close()
    return result


def main() -> None:
    """Command line entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default="hold", choices=["hold", "scripted"])
    p.add_argument("--map", default="paper_1")
    p.add_argument("--timesteps", type=int, default=20000)
    p.add_argument("--max-cycles", type=int, default=500)
    p.add_argument("--eval-episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/agents/residual"))
    args = p.parse_args()
    options = TrainOptions(
        base=args.base, map=args.map, timesteps=args.timesteps, max_cycles=args.max_cycles, seed=args.seed
    )
    result = train(options, args.out, args.eval_episodes)
    print(f"{'policy':<24}{'mean return':>12}")
    print(f"{options.base:<24}{result['base_return']:>12.3f}")
    print(f"{options.base + ' + residual':<24}{result['residual_return']:>12.3f}")
    print(f"wrote {args.out}/model.zip and compare.json")


if __name__ == "__main__":
    main()
