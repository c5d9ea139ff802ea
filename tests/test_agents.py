"""Residual agents: the Gymnasium view is valid, residuals act on top of the base, PPO trains."""

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from agents.residual import HoldPosture, ResidualEnv, ResidualOptions
from agents.train import TrainOptions, train
from envs import cotransport_v0
from envs.errors import ConfigError


def make(scale=0.05):
    env = cotransport_v0.parallel_env(map="paper_1", cameras=False, max_cycles=60)
    return ResidualEnv(env, HoldPosture(), ResidualOptions(residual_scale=scale))


def test_residual_env_passes_the_sb3_checker():
    check_env(make(), warn=True)


def test_zero_residual_is_the_base_policy_and_residuals_add_to_it():
    env = make(scale=0.1)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    env.step(np.zeros(env.action_space.shape, np.float32))
    base = HoldPosture().targets
    assert np.allclose(env.env._targets[0], np.clip(base, env.env._act_low, env.env._act_high))
    a = np.zeros(env.action_space.shape, np.float32)
    a[0] = 1.0  # robot 1's HeadYaw
    env.step(a)
    assert env.env._targets[0][0] == pytest.approx(base[0] + 0.1)


def test_bad_residual_shape_and_scale():
    env = make()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ConfigError, match="residual_scale"):
        ResidualOptions(residual_scale=0.0)


def test_ppo_trains_saves_and_compares(tmp_path):
    result = train(TrainOptions(timesteps=128, n_steps=64, max_cycles=40), tmp_path, eval_episodes=1)
    assert (tmp_path / "model.zip").exists() and (tmp_path / "compare.json").exists()
    assert np.isfinite(result["base_return"]) and np.isfinite(result["residual_return"])
