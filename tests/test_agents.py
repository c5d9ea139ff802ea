"""Residual agents: the Gymnasium view is valid, residuals act on top of the base, PPO trains."""

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from agents.compare import TrainOptions, train
from agents.residual import HoldPosture, ResidualEnv, ResidualOptions
from envs import cotransport_v1
from envs.errors import ConfigError


def make(scale=0.05):
    env = cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=60)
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


class _RecordingBase(HoldPosture):
    """A base policy whose reset takes the calibration, as ScriptedPolicy's does."""

    def __init__(self):
        super().__init__()
        self.calibrations = []

    def reset(self, observations, calibration=None):
        self.calibrations.append(calibration)


class _PlainBase(HoldPosture):
    def __init__(self):
        super().__init__()
        self.resets = 0

    def reset(self, observations):
        self.resets += 1


def test_a_base_policy_that_takes_a_calibration_gets_each_cameras_mask_of_the_partner():
    env = cotransport_v1.parallel_env(map="paper_1", cameras=True, max_cycles=5)
    base = _RecordingBase()
    residual = ResidualEnv(env, base)
    residual.reset(seed=0)
    (calibration,) = base.calibrations
    assert set(calibration) == {"r1", "r2"}
    for agent in ("r1", "r2"):
        assert np.array_equal(calibration[agent], env.reference_segmentation(agent))
        assert calibration[agent].shape == env.observation_space(agent)["depth"].shape
        assert 0.05 < calibration[agent].mean() < 0.9  # the partner fills part of the view
    # Without cameras there is nothing to calibrate; a reset taking only observations still works.
    blind = ResidualEnv(cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=5), base)
    blind.reset(seed=0)
    assert base.calibrations[-1] is None
    plain = _PlainBase()
    ResidualEnv(cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=5), plain).reset(seed=0)
    assert plain.resets == 1


def test_scripted_base_in_the_residual_env_runs_with_its_visual_feedback():
    from agents.compare import TrainOptions, make_env

    env = make_env(TrainOptions(base="scripted", map="configs/maps/straight.yaml", max_cycles=5))
    env.reset(seed=0)
    assert env.base_policy.visual_feedback is not None


def test_episode_summary_counts_ticks_and_names_the_end():
    from agents.compare import run_episode

    env = make()  # 60 ticks, holding the posture: truncated
    zero = np.zeros(env.action_space.shape, np.float32)
    summary = run_episode(env, lambda _o: zero, seed=3)
    assert summary.seed == 3 and summary.ticks == 60 and summary.end == "truncated"
    assert np.isfinite([summary.episode_return, summary.distance_to_goal, summary.sync_x_mm]).all()
    assert summary.distance_to_goal > 0.5  # nobody walked


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("base", "teleport", "hold, scripted"),
        ("faults", "rain", "blackout"),
        ("timesteps", 0, "timesteps"),
        ("max_cycles", 2.5, "max_cycles"),
    ],
)
def test_bad_train_options_are_named(field, value, message):
    with pytest.raises(ConfigError, match=message):
        TrainOptions(**{field: value})
