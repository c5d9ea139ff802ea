"""Per-episode randomisation of ``cotransport_v1``: seeds, reset options, fault ranges, fair moves."""

import math

import numpy as np
import pytest

from envs import cotransport_v1
from envs.config import EPISODE_OPTIONS, FaultOptions
from envs.depth_model import depth_edges as _depth_edges
from envs.errors import ConfigError
from envs.fault_sets import FAULT_SETS, fault_set, moved_obstacle_fault
from envs.maps.spec import BoxObstacle, MapSpec, Pose2D
from envs.randomisation import draw_faults, rotate_about
from envs.robot import nominal_posture

SMALL = MapSpec(
    name="small",
    room=(-1.0, -1.0, 3.0, 1.0),
    obstacles=(BoxObstacle(2.5, 0.7, 0.3, 0.3, 0.4),),
    start=Pose2D(0.0, 0.0, 0.0),
    goal=Pose2D(1.5, 0.0, 0.0),
)
NOMINAL = np.delete(nominal_posture(), 8).astype(np.float32)
JITTER = {"start_jitter": (0.05, 0.05, 0.05), "posture_jitter": 0.01}
RANDOM_FAULTS = {
    "faults": {
        "foot_slip": [((0.05, 0.2), (0.3, 0.5), (0.1, 0.4))],
        "encoder_noise_std": (0.0005, 0.002),
        "depth_noise_std": (0.001, 0.003),
        "depth_edge_dropout": 0.5,
    },
    **JITTER,
}


def make(**kw):
    kw.setdefault("map", SMALL)
    kw.setdefault("cameras", False)
    return cotransport_v1.parallel_env(**kw)


def rollout(env, seed, options, steps=60):
    obs, infos = env.reset(seed=seed, options=options)
    first = (obs, infos["r1"]["table_pose"].copy(), env._faults)
    frames = []
    for _ in range(steps):
        obs, _, _, _, _ = env.step({a: NOMINAL for a in env.agents})
        frames.append(obs)
    return first, frames, env.state()


def _same(a, b) -> bool:
    return all(
        np.array_equal(a[agent][k], b[agent][k]) for agent in a for k in a[agent]
    )  # bit for bit: array_equal on float arrays compares every value exactly


def test_the_same_seed_gives_a_bitwise_identical_episode():
    env = make(cameras=True, camera_width=64, camera_height=48)
    (obs_a, pose_a, faults_a), frames_a, state_a = rollout(env, 7, RANDOM_FAULTS)
    (obs_b, pose_b, faults_b), frames_b, state_b = rollout(env, 7, RANDOM_FAULTS)
    env.close()
    assert faults_a == faults_b and np.array_equal(pose_a, pose_b)
    assert _same(obs_a, obs_b) and all(_same(x, y) for x, y in zip(frames_a, frames_b, strict=True))
    assert np.array_equal(state_a, state_b)


def test_different_seeds_give_different_starts_and_fault_draws():
    env = make()
    draws = [rollout(env, seed, RANDOM_FAULTS, steps=0)[0] for seed in (1, 2, 3)]
    poses = [d[1] for d in draws]
    faults = [d[2] for d in draws]
    assert all(not np.allclose(poses[0], p) for p in poses[1:])
    assert len({f.foot_slip for f in faults}) == 3 and len({f.encoder_noise_std for f in faults}) == 3
    for pose in poses:  # within the jitter's bounds of the map's start
        assert abs(pose[0]) <= 0.05 + 1e-6 and abs(pose[1]) <= 0.05 + 1e-6 and abs(pose[2]) <= 0.05 + 1e-6
    for f in faults:
        ((t0, t1, mu),) = f.foot_slip
        assert 0.05 <= t0 <= 0.2 and 0.3 <= t1 <= 0.5 and 0.1 <= mu <= 0.4


def test_no_jitter_keeps_the_maps_start_whatever_the_seed():
    env = make()
    a = rollout(env, 1, None, steps=0)[0][1]
    b = rollout(env, 2, None, steps=0)[0][1]
    assert np.array_equal(a, b)


def test_the_goal_observation_follows_the_jittered_start():
    env = make()
    obs, infos = env.reset(seed=3, options=JITTER)
    torso = infos["r1"]["torso_pose"]
    goal = np.array([SMALL.goal.x, SMALL.goal.y, SMALL.goal.theta])
    c, s = math.cos(torso[2]), math.sin(torso[2])
    d = goal[:2] - torso[:2]
    expected = (c * d[0] + s * d[1], -s * d[0] + c * d[1])
    assert np.allclose(obs["r1"]["goal"][:2], expected, atol=0.01)  # the torso vs the nominal pose


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"bogus": 1}, "valid reset options"),
        ({"max_cycles": 5}, "set when the env is built"),
        ({"start_jitter": (0.1, 0.1)}, "start_jitter"),
        ({"posture_jitter": -0.1}, "posture_jitter"),
        ({"faults": {"foot_slip": [((3.0, 15.0), (10.0, 20.0), 0.2)]}}, "t_start must be before t_end"),
        ({"faults": {"encoder_noise_std": (0.2, 0.1)}}, "low <= high"),
        ({"faults": {"slipp": []}}, "valid options"),
        ({"faults": {"plain_floor": True}}, "plain_floor"),
        ({"faults": {"moved_obstacles": [(4, 1.0, 0.0, 0.0, 0.0)]}}, "obstacle index 4"),
        ("realistic", "must be a mapping"),
    ],
)
def test_bad_reset_options_are_clear_errors_and_the_env_stays_usable(options, message):
    env = make()
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: NOMINAL for a in env.agents})
    time_before = env.data.time
    with pytest.raises(ConfigError, match=message):
        env.reset(seed=1, options=options)
    assert env.data.time == time_before and env.agents  # the episode under way is untouched
    env.step({a: NOMINAL for a in env.agents})
    obs, _ = env.reset(seed=1, options=JITTER)
    assert set(obs) == {"r1", "r2"}


def test_every_episode_option_is_a_constructor_option_too():
    env = make(**{k: v for k, v in RANDOM_FAULTS.items()})
    assert set(EPISODE_OPTIONS) <= set(env.options.__dataclass_fields__)
    env.reset(seed=0)
    assert not env._faults.randomised


def test_draw_faults_leaves_plain_values_alone_and_stays_in_ranges():
    rng = np.random.default_rng(0)
    plain = FaultOptions(encoder_noise_std=0.001)
    assert draw_faults(plain, rng) is plain
    ranged = FaultOptions(camera_blackouts=[[[1, 2], [3, 4]]], image_noise_std=[1, 3])
    assert ranged.randomised
    for _ in range(20):
        drawn = draw_faults(ranged, rng)
        ((t0, t1),) = drawn.camera_blackouts
        assert 1 <= t0 <= 2 and 3 <= t1 <= 4 and 1 <= drawn.image_noise_std <= 3 and not drawn.randomised


def test_rotate_about_turns_a_pose_rigidly():
    q = np.array([math.cos(0.15), 0.0, 0.0, math.sin(0.15)])  # yaw 0.3
    p, turned = rotate_about(np.array([1.0, 0.0, 0.3]), q, np.zeros(2), np.array([0.1, -0.2, math.pi / 2]))
    assert np.allclose(p, [0.1, 0.8, 0.3])
    yaw = 2 * math.atan2(turned[3], turned[0])
    assert math.isclose(yaw, 0.3 + math.pi / 2) and math.isclose(np.linalg.norm(turned), 1.0)


def test_a_moved_obstacle_slides_and_halts_short_of_the_pair():
    # Obstacle 0 is sent onto robot 2 (its torso at x = 0.48); sliding at 1 m/s it must stop
    # obstacle_clearance short of it, with no collision.
    clearance = 0.3
    env = make(faults={"moved_obstacles": [(0, 0.05, 0.62, 0.0, 0.0)], "obstacle_speed": 1.0,
                       "obstacle_clearance": clearance})  # fmt: skip
    env.reset(seed=0)
    path = []
    for _ in range(400):
        _, _, _, _, infos = env.step({a: NOMINAL for a in env.agents})
        path.append(env._obstacle_pose[0][:2])
        assert infos["r2"]["termination"] == "" and not infos["r2"]["robot_collision"]
    steps = np.hypot(*np.diff(np.array(path), axis=0).T)
    assert steps.max() <= 1.0 * env.options.control_dt + 1e-9  # no jump
    torso = infos["r2"]["torso_pose"][:2]
    ob = SMALL.obstacles[0]
    rel = np.abs(np.array(path[-1]) - torso) - (ob.size_x / 2, ob.size_y / 2)  # the box stays unturned
    gap = math.hypot(*np.maximum(rel, 0.0)) - 0.2
    assert clearance - 0.02 <= gap <= clearance + 0.05
    assert math.hypot(*(np.array(path[-1]) - (2.5, 0.7))) > 1.0  # it did move


def test_moved_fault_slides_the_obstacle_nearest_the_midpoint():
    options = moved_obstacle_fault(SMALL)
    ((index, t, x, y, _),) = options["faults"]["moved_obstacles"]
    assert index == 0 and t == 20.0 and options["faults"]["obstacle_speed"] > 0
    assert math.isclose(x, 2.5 + 0.5 * (0.75 - 2.5)) and math.isclose(y, 0.35)


def test_depth_edges_mark_both_sides_of_a_jump():
    depth = np.full((4, 6), 2.0, np.float32)
    depth[:, 3:] = 1.0
    edges = _depth_edges(depth, 0.04)
    assert edges[:, 2].all() and edges[:, 3].all() and not edges[:, [0, 1, 4, 5]].any()
    assert not _depth_edges(depth * 0 + 1.5, 0.04).any()


def test_depth_edge_dropout_removes_returns_only_at_edges():
    env = make(cameras=True, camera_width=64, camera_height=48)
    clean, _ = env.reset(seed=0)
    dropped, _ = env.reset(seed=0, options={"faults": {"depth_edge_dropout": 1.0}})
    env.close()
    a, b = clean["r1"]["depth"], dropped["r1"]["depth"]
    lost = (a > 0) & (b == 0)
    assert lost.any() and np.array_equal(lost, _depth_edges(a, 0.04) & (a > 0))


@pytest.mark.parametrize("name", sorted(FAULT_SETS))
def test_every_named_fault_set_builds_and_resets(name):
    fs = fault_set(name, SMALL)
    env = make(**fs.build)
    env.reset(seed=0, options={**fs.reset, **JITTER})
    env.step({a: NOMINAL for a in env.agents})
    assert make(**fs.env_options()).options is not None


def test_unknown_fault_set_names_the_choices():
    with pytest.raises(ConfigError, match="realistic"):
        fault_set("realstic")
