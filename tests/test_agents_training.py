"""Residual training: seeded runs repeat, resumed runs continue, checkpoints carry the statistics."""

import csv
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents.per_robot import shared_policy_vec_env
from agents.train import build_vec_env, main, stats_path, train
from agents.train_config import PpoOptions, TrainConfig, View
from agents.walking_task import WalkingTaskOptions, per_robot_env
from envs.errors import ConfigError

ROOT = Path(__file__).parents[1]
TASK = WalkingTaskOptions(max_cycles=64)
PPO_TINY = PpoOptions(n_steps=64, batch_size=64, n_epochs=2)


def tiny(**values):
    return TrainConfig(**{"task": TASK, "ppo": PPO_TINY, "timesteps": 256, "checkpoint_every": 128, **values})


def parameters(path):
    model = PPO.load(path, device="cpu")
    return torch.cat([p.detach().flatten() for p in model.policy.parameters()]).numpy()


def test_ppo_seeds_the_supersuit_vec_env_and_a_new_policy_is_the_base_with_sized_noise():
    venv = shared_policy_vec_env(lambda: per_robot_env(TASK), 1)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=0, policy_kwargs={"log_std_init": -1.0})
    assert model.env.num_envs == 2  # one slot per robot, one policy
    model.learn(32)
    venv.close()
    norm = build_vec_env(tiny())
    from agents.train import _new_model

    model = _new_model(tiny(), VecNormalize(norm))
    obs = np.random.default_rng(0).normal(size=(5, 99)).astype(np.float32)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], np.zeros((5, 11), np.float32))
    std = torch.exp(model.policy.log_std).detach().numpy()
    assert np.allclose(std, PPO_TINY.exploration_std)
    norm.close()


@pytest.mark.parametrize("view", [View.PER_ROBOT, View.CENTRALISED])
def test_the_same_seed_trains_the_same_parameters_and_another_seed_others(tmp_path, view):
    runs = [train(tiny(view=view, seed=seed), tmp_path / f"{seed}_{i}") for i, seed in enumerate((3, 3, 4))]
    a, b, c = (parameters(r.model) for r in runs)
    assert runs[0].timesteps == 256
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_two_worker_processes_train_reproducibly_too(tmp_path):
    runs = [train(tiny(n_envs=2, timesteps=256), tmp_path / str(i)) for i in range(2)]
    assert runs[0].timesteps == 256
    assert np.array_equal(parameters(runs[0].model), parameters(runs[1].model))


def test_a_resumed_run_continues_the_counter_and_the_normalisation_statistics(tmp_path):
    first = train(tiny(), tmp_path)
    assert [p.name for p in first.checkpoints] == ["step_128.zip", "step_256.zip"]
    assert all(stats_path(p).is_file() for p in first.checkpoints)
    saved = VecNormalize.load(str(first.stats), build_vec_env(tiny()))
    count, mean = saved.obs_rms.count, saved.obs_rms.mean.copy()
    saved.close()
    before = parameters(first.model)
    resumed = train(tiny(timesteps=512), tmp_path, resume=first.model)
    assert (resumed.started_at, resumed.timesteps) == (256, 512)
    assert PPO.load(resumed.model, device="cpu").num_timesteps == 512
    stats = VecNormalize.load(str(resumed.stats), build_vec_env(tiny()))
    # The loaded statistics went on: the resumed part's first reset and its 128 steps, 2 slots each.
    assert count == pytest.approx(2 + 256, abs=1e-3)
    assert stats.obs_rms.count == pytest.approx(count + 2 + 256)
    assert not np.array_equal(stats.obs_rms.mean, mean)
    stats.close()
    assert not np.array_equal(parameters(resumed.model), before)
    with open(tmp_path / "logs" / "resume_256" / "progress.csv") as f:
        steps = [int(row["time/total_timesteps"]) for row in csv.DictReader(f)]
    assert steps and min(steps) > 256 and max(steps) == 512
    assert (tmp_path / "logs" / "progress.csv").is_file()
    assert list((tmp_path / "logs").glob("events.out.tfevents.*"))  # TensorBoard
    # The written config reads back as the run's.
    assert TrainConfig.from_yaml(tmp_path / "config.yaml") == tiny(timesteps=512)
    with pytest.raises(ConfigError, match="ask for more"):
        train(tiny(timesteps=512), tmp_path / "again", resume=resumed.model)


def test_the_configs_in_the_repository_load():
    for path in sorted((ROOT / "configs" / "agents").glob("*.yaml")):
        config = TrainConfig.from_yaml(path)
        assert config.view in tuple(View) and config.timesteps > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--n-envs", "0"], "n_envs must be an integer >= 1"),
        (["--seed", "-1"], "seed must be an integer >= 0"),
        (["--seed", "999999"], "training seeds"),
        (["--config", "configs/agents/none.yaml"], "cannot read training config"),
    ],
)
def test_bad_command_line_values_are_named(argv, message, monkeypatch):
    monkeypatch.chdir(ROOT)
    with pytest.raises(SystemExit, match=message):
        main(argv)


def test_bad_choices_and_keys_name_the_valid_ones(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--view", "swarm"])
    err = capsys.readouterr().err
    assert "invalid choice: 'swarm'" in err and "per_robot" in err.split("choose from")[1]
    bad = tmp_path / "bad.yaml"
    bad.write_text("view: per_robot\nppo: {n_step: 8}\n")
    with pytest.raises(SystemExit, match=r"valid options of ppo: \['batch_size'"):
        main(["--config", str(bad)])
    with pytest.raises(ConfigError, match="view must be one of per_robot, centralised"):
        TrainConfig(view="swarm")
    with pytest.raises(ConfigError, match="exploration_std must be a number in"):
        PpoOptions(exploration_std=0.0)
    with pytest.raises(ConfigError, match="missing .*vecnormalize.pkl"):
        train(tiny(), tmp_path, resume=tmp_path / "nothing.zip")
