"""The residual walking task: a zero residual is the walking base exactly; residuals act on the legs."""

import pickle

import numpy as np
import pytest

from agents.residual import LEG_JOINTS, TRAINING_SEEDS
from agents.walking_task import WalkingTaskOptions, centralised_env, make_walking_env, per_robot_env
from envs.errors import ConfigError

# An early slip and push, so that the short runs below see both faults.
OPTIONS = WalkingTaskOptions(foot_slip=((0.3, (0.8, 1.2), 0.2),), pushes=(((0.4, 0.6), 0.2, (5.0, 10.0)),))
TICKS = 120


def base_states(seed):
    env, base = make_walking_env(OPTIONS)
    obs, _ = env.reset(seed=seed)
    base.reset(obs)
    states = []
    for _ in range(TICKS):
        obs, *_ = env.step(base(obs))
        states.append(env.state().copy())
    return np.array(states)


def test_a_zero_residual_reproduces_the_base_exactly_centralised_and_per_robot():
    expected = base_states(seed=7)
    central = centralised_env(OPTIONS)
    central.reset(seed=7)
    zero = np.zeros(central.action_space.shape, np.float32)
    got = []
    for _ in range(TICKS):
        central.step(zero)
        got.append(central.env.state().copy())
    assert np.array_equal(np.array(got), expected)
    view = per_robot_env(OPTIONS)
    view.reset(seed=7)
    got = []
    for _ in range(TICKS):
        view.step({a: np.zeros(11, np.float32) for a in view.agents})
        got.append(view.state().copy())
    assert np.array_equal(np.array(got), expected)
    assert not np.array_equal(expected, base_states(seed=8))  # the seed draws the faults


def test_a_residual_moves_only_the_leg_targets_by_at_most_the_bound():
    view = per_robot_env(OPTIONS)
    view.reset(seed=0)
    base = {a: view.core.base[a].copy() for a in view.agents}
    view.step({"r1": np.full(11, 5.0, np.float32), "r2": np.zeros(11, np.float32)})  # clipped to 1
    targets = view.env._targets
    low, high = view.env._act_low, view.env._act_high
    want = base["r1"].copy()
    want[list(LEG_JOINTS)] += OPTIONS.max_residual
    assert np.allclose(targets[0], np.clip(want, low, high))
    assert np.allclose(targets[1], np.clip(base["r2"], low, high))


def test_each_robot_observes_its_own_proprioception_base_action_and_id():
    view = per_robot_env(OPTIONS)
    obs, _ = view.reset(seed=0)
    assert set(obs) == {"r1", "r2"}
    for i, agent in enumerate(("r1", "r2")):
        assert obs[agent].shape == view.observation_space(agent).shape == (72 + 25 + 2,)
        assert np.array_equal(obs[agent][:97], view.core.features(agent))
        assert np.array_equal(obs[agent][72:97], view.core.base[agent].astype(np.float32))
        assert np.array_equal(obs[agent][97:], np.eye(2)[i])
    assert not np.array_equal(obs["r1"][:72], obs["r2"][:72])
    assert view.action_space("r1").shape == (11,)


def test_the_per_robot_view_runs_episodes_to_their_end_and_pickles():
    # (pettingzoo.test.parallel_api_test resets with options={"options": 1}, which the env rejects
    # by design: its reset options are validated.)
    view = per_robot_env(WalkingTaskOptions(max_cycles=30))
    for seed in (0, 1):
        view.reset(seed=seed)
        ticks = 0
        while view.agents:
            actions = {a: view.action_space(a).sample() for a in view.agents}
            obs, rewards, terms, truncs, infos = view.step(actions)
            assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(infos) == {"r1", "r2"}
            ticks += 1
        assert ticks <= 30 and (any(terms.values()) or all(truncs.values()))
    copy = pickle.loads(pickle.dumps(view))
    a, _ = copy.reset(seed=3)
    b, _ = view.reset(seed=3)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_unseeded_resets_draw_training_seeds_from_the_first_seed():
    def seeds(first):
        view = per_robot_env(WalkingTaskOptions(max_cycles=2))
        view.reset(seed=first)
        drawn = []
        for _ in range(3):
            view.reset()
            drawn.append(view.core.episode_seed)
        return drawn

    drawn = seeds(5)
    assert drawn == seeds(5) and drawn != seeds(6)
    assert all(s in TRAINING_SEEDS for s in drawn)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"max_residual": 0.0}, "max_residual must be a positive number"),
        ({"path_length": 4.0}, "path_length must be <= 2.5"),
        ({"pushes": ((1.0, 0.2),)}, r"\(t_start, duration, force\)"),
        ({"max_cycles": 0}, "max_cycles must be None or an integer"),
        ({"spead": 0.1}, "valid options: .*speed"),
    ],
)
def test_bad_task_options_are_named(values, message):
    with pytest.raises(ConfigError, match=message):
        WalkingTaskOptions.from_dict(values)
