"""cotransport_v1: PettingZoo conformance, determinism, spaces, rewards, episode end, faults."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, state_test

from envs import cotransport_v1
from envs.config import CotransportOptions
from envs.errors import ActionError, ConfigError
from envs.maps.spec import BoxObstacle, MapSpec, Pose2D
from envs.robot import ACTUATED_JOINT_NAMES, nominal_posture

SMALL = MapSpec(
    name="small",
    room=(-1.0, -1.0, 3.0, 1.0),
    obstacles=(BoxObstacle(2.5, 0.7, 0.3, 0.3, 0.4),),
    start=Pose2D(0.0, 0.0, 0.0),
    goal=Pose2D(1.5, 0.0, 0.0),
)


def make(**kw):
    kw.setdefault("map", SMALL)
    kw.setdefault("cameras", False)
    return cotransport_v1.parallel_env(**kw)


NOMINAL = np.delete(nominal_posture(), 8).astype(np.float32)  # RHipYawPitch is not actuated


def hold(env, obs):
    """Servo targets at the nominal carrying posture for every live agent."""
    return {a: NOMINAL.copy() for a in env.agents}


@pytest.fixture(scope="module")
def env():
    e = make()
    yield e
    e.close()


class _ApiTestEnv(cotransport_v1.CotransportEnv):
    """PettingZoo's ``parallel_api_test`` resets with a dummy ``{"options": 1}`` to check that the
    argument exists; ``cotransport_v1`` rejects unknown reset options by design, so this drops
    that one dummy (``test_reset_options_*`` check the rejection)."""

    def reset(self, seed=None, options=None):
        return super().reset(seed=seed, options=None if options == {"options": 1} else options)


def test_parallel_api_1000_cycles():
    e = _ApiTestEnv(map=SMALL, cameras=False, max_cycles=1000)
    parallel_api_test(e, num_cycles=1000)


def test_parallel_seed_test():
    parallel_seed_test(lambda: make(faults={"encoder_noise_std": 0.002}), num_cycles=100)


def test_aec_api_test():
    from pettingzoo.utils import conversions

    api_test(conversions.parallel_to_aec(_ApiTestEnv(map=SMALL, cameras=False)), num_cycles=100)


def test_render_test():
    render_test(
        lambda render_mode=None: cotransport_v1.env(map=SMALL, cameras=False, render_mode=render_mode)
    )


def test_state_test():
    state_test(cotransport_v1.env(map=SMALL, cameras=False), make(), num_cycles=20)


@pytest.mark.parametrize("latency", [0, 1])  # head views drawn on the env's thread / on a worker
def test_same_seed_same_actions_give_identical_rollouts_for_500_steps(latency):
    opts = dict(
        cameras=True,
        faults={"encoder_noise_std": 0.001, "image_noise_std": 3.0},
        gyro_noise_std=0.01,
        camera_latency_ticks=latency,
    )
    a, b = make(**opts), make(**opts)
    oa, ia = a.reset(seed=7)
    ob, ib = b.reset(seed=7)
    rng = np.random.default_rng(0)
    nominal = {k: v["joint_pos"].copy() for k, v in oa.items()}
    for t in range(500):
        wiggle = 0.05 * math.sin(0.05 * t) + rng.normal(0, 0.01, 25)
        actions = {k: nominal[k] + wiggle for k in a.agents}
        oa, ra, ta, tra, ia = a.step(actions)
        ob, rb, tb, trb, ib = b.step(actions)
        assert ra == rb and ta == tb and tra == trb
        for agent in oa:
            for key in oa[agent]:
                assert np.array_equal(oa[agent][key], ob[agent][key]), (t, agent, key)
            for key in ia[agent]:
                assert np.array_equal(
                    np.asarray(ia[agent][key], dtype=object), np.asarray(ib[agent][key], dtype=object)
                )
        if not a.agents:
            break
    a.close()
    b.close()


def test_observation_space_is_the_same_cached_object(env):
    assert env.observation_space("r1") is env.observation_space("r1")
    assert env.action_space("r2") is env.action_space("r2")
    assert env.action_space("r1").shape == (len(ACTUATED_JOINT_NAMES),)


def test_metadata_and_agents():
    e = make()
    assert e.metadata["name"] == "cotransport_v1"
    assert set(e.metadata["render_modes"]) == {"rgb_array", "human"}
    assert e.possible_agents == ["r1", "r2"]
    assert make(robots=1).possible_agents == ["r1"]


def test_reward_is_the_sum_of_its_named_terms(env):
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(30):
        actions = {a: obs[a]["joint_pos"] + rng.normal(0, 0.05, 25) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
        for a in rewards:
            terms = infos[a]["reward_terms"]
            assert set(terms) == {"progress", "sync", "tilt", "collision", "fall", "effort"}
            assert rewards[a] == pytest.approx(sum(terms.values()), abs=1e-12)
        if not env.agents:
            break


def test_standing_pair_observations_are_sane(env):
    obs, infos = env.reset(seed=0)
    for _ in range(100):
        obs, _, term, trunc, infos = env.step(hold(env, obs))
    assert env.agents == ["r1", "r2"]
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        total = obs[a]["fsr"].sum()
        assert 40 < total < 70  # the robot (5.3 kg) plus its share of the table, on its FSRs
        assert np.abs(obs[a]["odometry"][:2]).max() < 0.01  # standing still: no odometry drift
        assert obs[a]["accel"][2] == pytest.approx(9.81, abs=0.5)
        assert infos[a]["hand_drift"] < 0.002 and infos[a]["table_tilt"] < 0.02
        assert np.abs(infos[a]["sync_error"][:2]).max() < 0.01
    # The goal, seen in each robot's odometry frame: 1.5 m ahead of the table centre.
    assert obs["r1"]["goal"][0] == pytest.approx(1.5 + 0.48, abs=1e-4)
    assert obs["r2"]["goal"][0] == pytest.approx(-(1.5 - 0.48), abs=1e-4)


def test_odometry_follows_a_walked_shift_but_is_blind_to_slip():
    from envs.sensors import LegKinematics, LegOdometry

    odo = LegOdometry()
    from envs.robot import nominal_posture

    q = nominal_posture().copy()
    odo.reset(q)
    assert np.allclose(odo.update(q, 30.0, 25.0), 0.0, atol=1e-12)
    # Left foot supports, the torso leans 2 cm forward over it (hip/ankle pitch): odometry sees it.
    q2 = q.copy()
    q2[4] -= 0.1
    q2[6] += 0.1
    moved = odo.update(q2, 30.0, 25.0)
    kin = LegKinematics()
    shift = kin.torso_in_soles(q2)[0] - kin.torso_in_soles(q)[0]
    assert abs(moved[0]) > 0.005
    assert moved == pytest.approx(shift, abs=1e-9)  # the left sole stood still
    # Support handed to the right foot: the torso pose is continuous through the switch.
    again = odo.update(q2, 10.0, 40.0)
    assert np.allclose(again, moved, atol=1e-12)


def test_compiled_leg_kinematics_match_the_reference_model():
    from envs.proprio_kernels import _torso_in_sole
    from envs.robot import joint_limits
    from envs.sensors import LegKinematics, leg_chains

    links, joints, lengths, soles = leg_chains()
    kin = LegKinematics()
    lower, upper = joint_limits()
    rng = np.random.default_rng(0)
    out = np.empty(3)
    for _ in range(50):
        q = rng.uniform(lower, upper)
        reference = kin.torso_in_soles(q)
        for leg in range(2):
            _torso_in_sole(q, links[leg], joints[leg], lengths[leg], soles[leg], out)
            assert out[:2] == pytest.approx(reference[leg][:2], abs=1e-12)
            assert math.remainder(out[2] - reference[leg][2], 2 * math.pi) == pytest.approx(0, abs=1e-12)


def test_env_odometry_is_the_reference_leg_odometry_of_the_encoders():
    """The env's compiled odometry integrates what ``LegOdometry`` integrates (noise-free encoders)."""
    from envs.sensors import LegOdometry, joints_to_full

    e = make()
    obs, _ = e.reset(seed=0)
    low, high = e._act_low.astype(float), e._act_high.astype(float)

    def measured(i):
        q = np.clip(e.data.qpos[e.scene.actuated_qpos[i]], low, high)
        fsr = e.data.sensordata[e._fsr[i] : e._fsr[i] + 8]
        return joints_to_full(q), fsr[:4].sum(), fsr[4:].sum()

    reference = [LegOdometry(), LegOdometry()]
    for i in range(2):
        reference[i].reset(measured(i)[0])
    rng = np.random.default_rng(3)
    switched = set()
    for t in range(150):
        sway = 0.08 * math.sin(0.1 * t)  # shift the weight from foot to foot
        actions = {a: NOMINAL + rng.normal(0, 0.01, 25) for a in e.agents}
        for a in actions:
            actions[a][[3, 7, 8, 12]] += (sway, -sway, sway, -sway)  # hip and ankle rolls
        obs, *_ = e.step(actions)
        for i, a in enumerate(e.agents):
            pose = reference[i].update(*measured(i))
            switched.add((i, reference[i].support))
            assert obs[a]["odometry"] == pytest.approx(pose.astype(np.float32), abs=1e-6), (t, a)
    assert len(switched) >= 3  # the support foot changed along the way


def test_observations_returned_earlier_never_change():
    e = make(cameras=True, faults={"encoder_noise_std": 0.001})
    obs, infos = e.reset(seed=0)

    def snapshot(obs, infos):
        values = {a: {k: np.copy(v) for k, v in o.items()} for a, o in obs.items()}
        return values, infos["r1"]["torso_pose"].copy()

    kept, copies = [(obs, infos)], [snapshot(obs, infos)]
    for _ in range(12):
        obs, _, _, _, infos = e.step(hold(e, obs))
        kept.append((obs, infos))
        copies.append(snapshot(obs, infos))
    for (o, i), (oc, pc) in zip(kept, copies, strict=True):
        for a in o:
            for k in o[a]:
                assert np.array_equal(o[a][k], oc[a][k]), (a, k)
        assert np.array_equal(i["r1"]["torso_pose"], pc)
    e.close()


def test_head_cameras_rendered_together_match_each_camera_alone():
    e = make(cameras=True)
    e.reset(seed=0)
    rig = e._camera_rig()
    together = rig.render_rgbd(e.data, e._cameras, 320, 240)
    for i, camera in enumerate(e._cameras):
        ((rgb, depth),) = rig.render_rgbd(e.data, [camera], 320, 240)
        # each view is drawn alone into a buffer of its size: the same pixels either way
        assert np.array_equal(together[i][0], rgb)
        assert np.array_equal(together[i][1], depth)
        assert together[i][0].flags.c_contiguous and together[i][1].flags.c_contiguous
    e.close()


@pytest.mark.parametrize("name", ["paper_1", "paper_2", "paper_3", "paper_4", "paper_5"])
def test_named_maps_smoke(name):
    e = make(map=name)
    obs, _ = e.reset(seed=0)
    for _ in range(100):
        obs, _, _, _, infos = e.step(hold(e, obs))
        for a in obs:
            assert e.observation_space(a).contains(obs[a])
            assert all(np.all(np.isfinite(v)) for v in obs[a].values())
    assert e.agents == ["r1", "r2"], infos
    assert np.all(np.isfinite(e.state()))


@pytest.mark.parametrize("seed", range(20))
def test_generated_maps_smoke(seed):
    e = make(map=f"generated:{seed}")
    obs, _ = e.reset(seed=seed)
    for _ in range(100):
        obs, _, _, _, infos = e.step(hold(e, obs))
    assert e.agents == ["r1", "r2"], infos
    for a in obs:
        assert e.observation_space(a).contains(obs[a])
    assert np.all(np.isfinite(e.state()))


def test_cameras_deliver_frames_at_15_hz_and_hold_them_between():
    e = make(cameras=True)
    obs, _ = e.reset(seed=0)
    fresh = [obs["r1"]["frame_fresh"]]
    for _ in range(100):
        obs, *_ = e.step(hold(e, obs))
        fresh.append(obs["r1"]["frame_fresh"])
    assert sum(fresh) in (15, 16)  # 1.01 s at 15 Hz
    assert obs["r1"]["rgb"].dtype == np.uint8 and obs["r1"]["depth"].dtype == np.float32
    valid = obs["r1"]["depth"][obs["r1"]["depth"] > 0]
    assert valid.size > 0.5 * obs["r1"]["depth"].size and valid.max() <= 4.0
    mask = e.reference_segmentation("r1")
    assert 0.05 < mask.mean() < 0.5
    e.close()


def test_camera_blackout_gives_black_frames():
    e = make(cameras=True, faults={"camera_blackouts": [(0.0, 0.5)]})
    obs, _ = e.reset(seed=0)
    assert obs["r1"]["rgb"].max() == 0 and obs["r1"]["depth"].max() == 0
    for _ in range(60):
        obs, *_ = e.step(hold(e, obs))
    assert obs["r1"]["rgb"].max() > 0
    e.close()


def test_moved_obstacle_and_foot_slip_faults():
    e = make(faults={"moved_obstacles": [(0, 0.2, 2.0, -0.6, 0.3)], "foot_slip": [(0.1, 0.3, 0.05)]})
    obs, _ = e.reset(seed=0)
    body = e.model.body("obstacle0").mocapid[0]
    assert e.data.mocap_pos[body][:2] == pytest.approx([2.5, 0.7])
    friction = e.model.geom_friction[e._foot_geoms, 0]
    for _ in range(15):
        obs, *_ = e.step(hold(e, obs))
    assert np.allclose(e.model.geom_friction[e._foot_geoms, 0], 0.05)
    for _ in range(20):
        obs, *_ = e.step(hold(e, obs))
    assert e.data.mocap_pos[body][:2] == pytest.approx([2.0, -0.6])
    assert np.allclose(e.model.geom_friction[e._foot_geoms, 0], friction)


def _at_goal(goal_x: float = 0.02, **kw):
    spec = MapSpec(name="g", room=SMALL.room, obstacles=(), start=Pose2D(0, 0, 0), goal=Pose2D(goal_x, 0, 0))
    return make(map=spec, **kw)


def test_a_pair_standing_at_the_goal_is_delivered_after_settle_time():
    e = _at_goal()
    obs, _ = e.reset(seed=0)
    action = hold(e, obs)
    ticks = 0
    while e.agents:
        _, _, term, trunc, infos = e.step(action)
        ticks += 1
    assert infos["r1"]["termination"] == "goal_reached" and term["r1"] and not trunc["r1"]
    # Within the tolerance from the first tick, delivered once still for settle_time (2 s); the
    # first few ticks the pair sinks onto its feet (not still yet).
    assert infos["r1"]["goal_entry_time"] == pytest.approx(0.01)
    settle_ticks = e.options.settle_time / e.options.control_dt
    assert settle_ticks <= ticks < settle_ticks + 30


def _drive(e, velocity: float) -> None:
    """Holds both robots' and the table's horizontal velocity at ``velocity`` along x [m/s]."""
    for dof in [*e.scene.root_dof, int(e.model.jnt_dofadr[e.model.joint("table_root").id])]:
        e.data.qvel[dof] = velocity


def test_passing_through_the_goal_is_not_a_delivery():
    # The goal 5 cm ahead: the pair, pushed through it at 5 cm/s, is inside the 10 cm tolerance
    # for about 4 s without standing still, and must not count as delivered.
    e = _at_goal(goal_x=0.05, max_cycles=700)
    obs, _ = e.reset(seed=0)
    action = hold(e, obs)
    entered, ends = None, []
    for _ in range(600):
        _drive(e, 0.05)
        _, _, term, _, infos = e.step(action)
        entered = entered or infos["r1"]["goal_entry_time"]
        ends.append(infos["r1"]["termination"])
        if not e.agents:
            break
    assert entered is not None and entered < 0.5, "the pair should have entered the tolerance"
    assert "goal_reached" not in ends
    assert infos["r1"]["distance_to_goal"] > e.options.goal_tolerance  # it went on, through and out


def test_settling_counts_from_the_last_motion():
    e = _at_goal()
    obs, _ = e.reset(seed=0)
    action = hold(e, obs)
    for _ in range(150):  # still inside the tolerance but moving for 1.5 s: no delivery yet
        _drive(e, 0.03 if e.num_cycles % 40 < 20 else -0.03)
        _, _, _, _, infos = e.step(action)
        assert infos["r1"]["termination"] != "goal_reached"
    moved_until = e.data.time
    while e.agents:
        _, _, _, _, infos = e.step(action)
    assert infos["r1"]["termination"] == "goal_reached"
    assert infos["r1"]["time"] >= moved_until + e.options.settle_time - 0.011


def test_fall_terminates():
    e = make()
    obs, _ = e.reset(seed=0)
    crouch = {a: e.action_space(a).low.copy() for a in e.agents}
    for _ in range(400):
        obs, _, term, _, infos = e.step(crouch)
        if not e.agents:
            break
    assert infos["r1"]["termination"] in ("fall", "grasp_broken")
    assert any(term.values())


def test_collision_terminates():
    e = make(faults={"moved_obstacles": [(0, 0.05, 0.62, 0.0, 0.0)]})  # into robot 2 (torso at x = 0.48)
    obs, _ = e.reset(seed=0)
    for _ in range(50):
        obs, _, term, _, infos = e.step(hold(e, obs))
        if not e.agents:
            break
    assert infos["r2"]["termination"] == "collision"
    assert infos["r2"]["robot_collision"]


def test_truncation_at_max_cycles():
    e = make(max_cycles=5)
    obs, _ = e.reset(seed=0)
    for _ in range(5):
        obs, _, term, trunc, _ = e.step(hold(e, obs))
    assert trunc == {"r1": True, "r2": True} and not any(term.values()) and e.agents == []
    with pytest.raises(ActionError, match="reset"):
        e.step({})


def test_single_robot_env():
    e = make(
        robots=1,
        map=MapSpec(name="s", room=SMALL.room, obstacles=(), start=Pose2D(0, 0, 0), goal=Pose2D(1, 0, 0)),
    )
    obs, infos = e.reset(seed=0)
    assert list(obs) == ["r1"] and e.state_space.shape == e.state().shape
    for _ in range(50):
        obs, *_ = e.step(hold(e, obs))
    assert e.agents == ["r1"]


# ----------------------------------------------------------------------------- bad input
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(["nan", "inf", "shape", "agent", "text"]),
    index=st.integers(0, 24),
    length=st.integers(0, 40).filter(lambda n: n != 25),
)
def test_bad_actions_raise_clear_errors_and_the_env_keeps_working(env, kind, index, length):
    obs, _ = env.reset(seed=0)
    good = hold(env, obs)
    bad = {k: v.copy() for k, v in good.items()}
    if kind == "nan":
        bad["r1"][index] = np.nan
        match = "r1.*NaN"
    elif kind == "inf":
        bad["r2"][index] = np.inf
        match = "r2.*infinite"
    elif kind == "shape":
        bad["r1"] = np.zeros(length)
        match = r"r1.*shape \(25,\)"
    elif kind == "agent":
        bad["r3"] = good["r1"]
        match = "unknown agent 'r3'"
    else:
        bad["r2"] = ["a"] * 25
        match = "r2.*not numeric"
    before = env.data.qpos.copy()
    with pytest.raises(ValueError, match=match):
        env.step(bad)
    assert np.array_equal(env.data.qpos, before)  # nothing was applied
    obs, rewards, *_ = env.step(good)
    assert env.agents == ["r1", "r2"] and np.isfinite(rewards["r1"])


def test_out_of_range_actions_are_clipped(env):
    obs, _ = env.reset(seed=0)
    action = hold(env, obs)
    action["r1"] = action["r1"].copy()
    action["r1"][0] = 10.0  # HeadYaw beyond its 2.09 rad limit
    env.step(action)
    assert env._targets[0][0] == pytest.approx(env.action_space("r1").high[0])


@settings(max_examples=20, deadline=None)
@given(
    key=st.text(min_size=1, max_size=12).filter(lambda k: k not in CotransportOptions.__dataclass_fields__)
)
def test_unknown_config_keys_list_the_valid_ones(key):
    with pytest.raises(ConfigError, match="valid options") as info:
        cotransport_v1.parallel_env(**{key: 1})
    assert "camera_rate_hz" in str(info.value)


def test_unknown_nested_keys_and_bad_values():
    with pytest.raises(ConfigError, match="progres"):
        make(reward={"progres": 1.0})
    with pytest.raises(ConfigError, match="substeps"):
        make(substeps=0)
    with pytest.raises(ConfigError, match="camera_rate_hz"):
        make(camera_rate_hz=500.0)
    with pytest.raises(ConfigError, match="obstacle index 5"):
        make(faults={"moved_obstacles": [(5, 1.0, 0.0, 0.0, 0.0)]})


def test_yaml_config_file(tmp_path):
    path = tmp_path / "env.yaml"
    path.write_text("cameras: false\nmax_cycles: 7\nreward:\n  progress: 3.0\n")
    e = cotransport_v1.parallel_env(config=str(path), map=SMALL)
    assert e.options.max_cycles == 7 and e.options.reward.progress == 3.0
    path.write_text("camras: false\n")
    with pytest.raises(ConfigError, match="camras"):
        cotransport_v1.parallel_env(config=str(path))


def test_malformed_map_yaml_is_a_clear_error(tmp_path):
    from envs.errors import MapError

    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nroom: [0, 0, 3]\nstart: {x: 1, y: 1}\ngoal: {x: 2, y: 2}\n")
    with pytest.raises(MapError, match="room"):
        make(map=str(path))
    e = make()  # the env builds normally afterwards
    e.reset(seed=0)


def test_flatten_wrapper():
    from envs.wrappers import FlattenObservation

    e = FlattenObservation(make(cameras=True), depth_shape=(12, 16))
    obs, _ = e.reset(seed=0)
    assert obs["r1"].shape == (72 + 192,) and obs["r1"].dtype == np.float32
    assert e.observation_space("r1").contains(obs["r1"])
    obs, *_ = e.step({a: np.asarray(e.unwrapped._targets[i], np.float32) for i, a in enumerate(e.agents)})
    assert e.observation_space("r2").contains(obs["r2"])


def test_shipped_configs_load():
    from pathlib import Path

    for path in sorted(Path(__file__).parents[1].glob("configs/env/*.yaml")):
        options = CotransportOptions.from_yaml(path)
        assert options.map == "paper_1"
