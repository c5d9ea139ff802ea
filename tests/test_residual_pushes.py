"""The pushes fault: seeded horizontal forces on the torsos, validated like the other faults."""

import numpy as np
import pytest

from envs import cotransport_v1
from envs.config import FaultOptions
from envs.errors import ConfigError
from envs.randomisation import draw_pushes
from envs.robot import nominal_posture

HOLD = np.delete(nominal_posture(), 8)


def torso_path(ticks=40, seed=0, **faults):
    env = cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=200, faults=faults)
    _, infos = env.reset(seed=seed)
    path = []
    for _ in range(ticks):
        _, _, _, _, infos = env.step({a: HOLD for a in env.agents})
        path.append(np.array([infos[a]["torso_pose"][:2] for a in ("r1", "r2")]))
    return np.array(path)


def test_a_push_moves_the_torsos_and_the_same_seed_pushes_the_same_way():
    calm = torso_path()
    push = [(0.05, 0.2, 25.0)]
    pushed = torso_path(pushes=push)
    assert np.array_equal(calm[0], pushed[0])  # nothing before the push starts (t = 0.05 s)
    moved = np.linalg.norm(pushed[-1] - calm[-1], axis=1)
    assert (moved > 0.003).all(), moved  # both robots' torsos, by millimetres
    assert np.array_equal(pushed, torso_path(pushes=push))
    assert not np.allclose(pushed, torso_path(seed=1, pushes=push))  # another direction


def test_episodes_without_pushes_are_unchanged_and_ranges_are_drawn_per_reset():
    assert np.array_equal(torso_path(ticks=5), torso_path(ticks=5, pushes=()))
    faults = FaultOptions(pushes=[[[1.0, 2.0], [0.1, 0.3], [5.0, 15.0]]])
    assert faults.randomised
    env = cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=5, faults=faults)
    drawn = []
    for seed in (0, 1, 0):
        env.reset(seed=seed)
        drawn.append((env._faults.pushes, env._push_forces.copy()))
    ((t0, duration, force),) = drawn[0][0]
    assert 1.0 <= t0 <= 2.0 and 0.1 <= duration <= 0.3 and 5.0 <= force <= 15.0
    assert drawn[0][0] == drawn[2][0] and np.array_equal(drawn[0][1], drawn[2][1])
    assert drawn[0][0] != drawn[1][0]
    assert np.allclose(np.linalg.norm(drawn[0][1], axis=-1), force)  # horizontal, |F| = force


def test_draw_pushes_gives_windows_and_one_direction_per_robot():
    windows, forces = draw_pushes(((1.0, 0.5, 10.0), (3.0, 0.2, 4.0)), 2, np.random.default_rng(0))
    assert np.allclose(windows, [[1.0, 1.5], [3.0, 3.2]])
    assert forces.shape == (2, 2, 2)
    assert np.allclose(np.linalg.norm(forces, axis=-1), [[10.0, 10.0], [4.0, 4.0]])
    assert draw_pushes((), 2, np.random.default_rng(0))[1].shape == (0, 2, 2)


@pytest.mark.parametrize(
    ("pushes", "message"),
    [
        ([(1.0, 0.2)], r"\(t_start, duration, force\)"),
        ([(-1.0, 0.2, 5.0)], "pushes t_start must be >= 0"),
        ([(1.0, 0.0, 5.0)], "pushes duration must be > 0"),
        ([(1.0, 0.2, -5.0)], "pushes force must be >= 0"),
        ([(1.0, 0.2, (9.0, 3.0))], "low <= high"),
        ([(1.0, 0.2, float("nan"))], "a number or a \\(low, high\\) range"),
    ],
)
def test_bad_pushes_raise_a_config_error_naming_the_valid_form(pushes, message):
    with pytest.raises(ConfigError, match=message):
        FaultOptions(pushes=pushes)
    env = cotransport_v1.parallel_env(map="paper_1", cameras=False, max_cycles=5)
    with pytest.raises(ConfigError, match=message):
        env.reset(seed=0, options={"faults": {"pushes": pushes}})
    env.reset(seed=0)  # still usable
