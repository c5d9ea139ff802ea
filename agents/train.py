"""Train residual PPO agents on the walking task: per robot (shared policy) or centralised.

    python -m agents.train [--config configs/agents/walking_per_robot.yaml] [--n-envs 2]
        [--timesteps 200000] [--seed 0] [--resume OUT/model.zip] [--out runs/agents/walking]
        [--no-progress]

Command-line values override the config file's. ``--n-envs N`` runs N envs in N worker processes
(SuperSuit's for the per-robot view, SB3's ``SubprocVecEnv`` for the centralised one); every
numerical library runs one thread per process, so N workers keep N cores busy. The observations
(and rewards) are normalised by running statistics (``VecNormalize``).

Written under OUT: ``model.zip`` and ``model.vecnormalize.pkl`` (the normalisation statistics, with
which the model acts), ``checkpoints/step_<N>.zip`` and ``.vecnormalize.pkl`` every
``checkpoint_every`` timesteps, ``config.yaml`` (the resolved config), and the training curves in
``logs/`` (``progress.csv`` and TensorBoard events; a resumed run logs to ``logs/resume_<N>/``).
``--resume PATH`` loads a model and the statistics beside it and continues that run: its
timestep counter goes on up to ``--timesteps`` (the run's total), the statistics keep updating.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one thread per worker process: N workers, N cores

import argparse  # noqa: E402
import functools  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import yaml  # noqa: E402

from agents.train_config import TrainConfig, View  # noqa: E402
from envs.errors import ConfigError  # noqa: E402

STATS_SUFFIX = ".vecnormalize.pkl"
"""The normalisation statistics of ``NAME.zip`` are in ``NAME.vecnormalize.pkl``."""


@dataclass(frozen=True)
class TrainResult:
    """What a training run produced.

    Attributes:
        model: the final model [path].
        stats: its normalisation statistics [path].
        timesteps: the run's timestep counter at the end (resumed runs included).
        started_at: the counter when this process started (0, or the resumed checkpoint's).
        checkpoints: the checkpoints this process wrote.
        wall_s: wall time of the training [s].
    """

    model: Path
    stats: Path
    timesteps: int
    started_at: int
    checkpoints: tuple[Path, ...]
    wall_s: float


def stats_path(model: Path) -> Path:
    """The normalisation statistics beside a model file."""
    return model.with_name(model.stem + STATS_SUFFIX)


def _centralised(task: Any) -> Any:
    from agents.walking_task import centralised_env

    return centralised_env(task)


def _per_robot(task: Any) -> Any:
    from agents.walking_task import per_robot_env

    return per_robot_env(task)


def build_vec_env(config: TrainConfig) -> Any:
    """The task's vector env for the config's view, with episode statistics (``VecMonitor``)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if config.view is View.PER_ROBOT:
        from agents.per_robot import shared_policy_vec_env

        venv = shared_policy_vec_env(functools.partial(_per_robot, config.task), config.n_envs)
    else:
        fns = [functools.partial(_centralised, config.task)] * config.n_envs
        venv = SubprocVecEnv(fns, start_method="fork") if config.n_envs > 1 else DummyVecEnv(fns)
    return VecMonitor(venv)


def _new_model(config: TrainConfig, venv: Any) -> Any:
    """PPO with the residual starting at zero and exploration sized to the residual's bound."""
    from stable_baselines3 import PPO

    p = config.ppo
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        learning_rate=p.learning_rate,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        policy_kwargs={"log_std_init": math.log(p.exploration_std), "net_arch": list(p.net_arch)},
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    # The mean residual starts at exactly zero: the untrained policy is the base.
    net = model.policy.action_net
    net.weight.data.zero_()
    net.bias.data.zero_()
    return model


def _checkpoint_callback(every: int, folder: Path, written: list[Path]) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """Saves the model and the normalisation statistics every ``every`` timesteps."""

        def _on_training_start(self) -> None:
            self._next = (self.num_timesteps // every + 1) * every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                path = folder / f"step_{self.num_timesteps}.zip"
                save(self.model, path)
                written.append(path)
                self._next = (self.num_timesteps // every + 1) * every
            return True

    return Checkpoints()


def save(model: Any, path: Path) -> None:
    """Saves a model and, beside it, its env's normalisation statistics."""
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    model.get_vec_normalize_env().save(str(stats_path(path)))


def _load(config: TrainConfig, venv: Any, resume: Path) -> tuple[Any, Any]:
    """A saved model and its statistics on ``venv`` (the run goes on from its counter)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    stats = stats_path(resume)
    missing = [str(p) for p in (resume, stats) if not p.is_file()]
    if missing:
        raise ConfigError(
            f"--resume {resume}: missing {', '.join(missing)}; give a model NAME.zip that has its "
            f"NAME{STATS_SUFFIX} beside it (OUT/model.zip or OUT/checkpoints/step_N.zip)"
        )
    norm = VecNormalize.load(str(stats), venv)
    norm.training = True
    try:
        model = PPO.load(resume, env=norm, device="cpu")
    except ValueError as exc:  # another view's or task's spaces
        raise ConfigError(f"--resume {resume} does not fit this config's env: {exc}") from exc
    model.set_random_seed(resumed_seed(config, model.num_timesteps))
    return model, norm


def resumed_seed(config: TrainConfig, timesteps: int) -> int:
    """The seed of a run resumed at ``timesteps``: derived from both, its envs' in the training seeds."""
    import numpy as np

    from agents.residual import TRAINING_SEEDS

    state = np.random.SeedSequence([config.seed, timesteps]).generate_state(1)[0]
    return int(state) % (TRAINING_SEEDS.stop - config.slots)


def train(
    config: TrainConfig, out: Path, resume: Path | None = None, progress_bar: bool = False
) -> TrainResult:
    """Trains (or goes on training) a residual policy; writes the model, checkpoints and logs.

    Args:
        config: the run's config.
        out: the output folder.
        resume: a model to continue (its statistics beside it), or None for a new run.
        progress_bar: show SB3's progress bar (tqdm and rich).

    Returns:
        What was written and the run's timestep counter.
    """
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    out.mkdir(parents=True, exist_ok=True)
    venv = build_vec_env(config)
    torch.set_num_threads(config.torch_threads)
    if resume is None:
        norm = VecNormalize(venv, norm_obs=True, norm_reward=config.normalize_reward, gamma=config.ppo.gamma)
        model = _new_model(config, norm)
    else:
        model, norm = _load(config, venv, Path(resume))
    started = model.num_timesteps
    if started >= config.timesteps:
        venv.close()
        raise ConfigError(
            f"the run is at {started} timesteps already; ask for more (--timesteps > {started})"
        )
    logs = out / "logs" if resume is None else out / "logs" / f"resume_{started}"
    model.set_logger(configure(str(logs), ["csv", "tensorboard"]))
    (out / "config.yaml").write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
    written: list[Path] = []
    callback = _checkpoint_callback(config.checkpoint_every, out / "checkpoints", written)
    wall = time.perf_counter()
    model.learn(
        total_timesteps=config.timesteps - started,
        callback=callback,
        reset_num_timesteps=False,
        progress_bar=progress_bar,
    )
    wall = time.perf_counter() - wall
    path = out / "model.zip"
    save(model, path)
    norm.close()
    return TrainResult(path, stats_path(path), int(model.num_timesteps), started, tuple(written), wall)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The config file's values, with the command line's on top."""
    overrides = {
        key: value
        for key, value in (
            ("n_envs", args.n_envs),
            ("timesteps", args.timesteps),
            ("seed", args.seed),
            ("view", args.view),
        )  # fmt: skip
        if value is not None
    }
    if args.config is None:
        return replace(TrainConfig(), **overrides) if overrides else TrainConfig()
    return TrainConfig.from_yaml(args.config, **overrides)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (argparse names the valid choices of a bad value)."""
    p = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="a configs/agents/*.yaml file")
    p.add_argument("--view", choices=[v.value for v in View], help="per_robot (shared policy) or centralised")
    p.add_argument("--n-envs", type=int, help="parallel envs, one worker process each when above 1")
    p.add_argument("--timesteps", type=int, help="SB3 timesteps of the whole run (resumed runs included)")
    p.add_argument("--seed", type=int, help="seed of PPO and of the envs")
    p.add_argument("--resume", type=Path, help="continue from this model (NAME.zip, NAME.vecnormalize.pkl)")
    p.add_argument("--out", type=Path, default=Path("runs/agents/walking"))
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> TrainResult:
    """Command line entry point."""
    args = parse_args(argv)
    try:
        config = config_from_args(args)
    except ConfigError as exc:
        raise SystemExit(f"agents.train: {exc}") from None
    result = train(config, args.out, args.resume, progress_bar=not args.no_progress)
    print(
        f"trained {config.view.value} from {result.started_at} to {result.timesteps} timesteps in "
        f"{result.wall_s:.0f} s; wrote {result.model} and {result.stats.name}"
    )
    return result


if __name__ == "__main__":
    main()
