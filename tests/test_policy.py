"""The scripted pipeline end to end, and its option checks."""

import numpy as np
import pytest

from baseline.errors import OptionsError
from baseline.policy import ScriptedPolicy, ScriptedPolicyOptions
from envs import cotransport_v1
from evaluation.episode import FAULTS, run_episode
from evaluation.evaluate import main


@pytest.mark.slow
def test_policy_delivers_the_table_on_a_short_straight_map():
    m = run_episode("configs/maps/straight.yaml", 0, "none", "reflection+visual", 40.0, progress=False)
    assert m.termination == "goal_reached", (m.termination, m.phase, m.reason)
    assert m.success and not m.fell and m.collisions == 0
    assert m.final_distance_m < 0.1
    assert m.estimate_error_m < 0.05 and abs(m.estimate_error_yaw) < 0.05  # the pair knows where it is
    assert m.plans >= 1 and m.max_hand_drift_mm < 20
    # The empty room's walls and its one box stay clear of the pair, which follows its plan.
    assert 0.05 < m.min_clearance_m <= 0.3
    assert 0.0 <= m.track_error_mean_m <= m.track_error_max_m < 0.05
    assert 0.0 <= m.belief_track_error_max_m < 0.05


def test_clearance_is_the_smallest_geom_distance_and_goes_negative_on_contact():
    import mujoco

    from evaluation.episode import CLEARANCE_RANGE, _Clearance

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml", cameras=False)
    env.reset(seed=0)
    clearance = _Clearance(env)
    model, data, scene = env.model, env.data, env.scene
    movers = [g for g in np.concatenate([*scene.robot_geoms, scene.table_geoms])
              if model.geom_contype[g] or model.geom_conaffinity[g]]  # fmt: skip
    fixed = np.concatenate([scene.obstacle_geoms, scene.wall_geoms])

    def brute_force():  # every pair, no bounding-sphere shortcut
        return min(min(mujoco.mj_geomDistance(model, data, int(a), int(b), CLEARANCE_RANGE, None)
                       for a in movers for b in fixed), CLEARANCE_RANGE)  # fmt: skip

    assert clearance.sample() == pytest.approx(brute_force(), abs=1e-12)
    assert 0.05 < clearance.sample() <= CLEARANCE_RANGE  # the pair stands in the middle of the room
    # The box, moved into the table top (mocap), overlaps it: a negative distance.
    table = data.xpos[model.body("table").id]
    data.mocap_pos[model.body_mocapid[model.body("obstacle0").id]] = [table[0], table[1], 0.2]
    mujoco.mj_forward(model, data)
    assert clearance.sample() < 0.0
    assert clearance.sample() == pytest.approx(brute_force(), abs=1e-12)


def test_an_episode_ended_by_a_collision_has_no_clearance_left(tmp_path):
    # A box jumps onto the table 1 s in: the contact tick itself is sampled, so the episode's
    # closest approach is a touch (<= 0), not the last 0.1 s sample before it.
    spec = tmp_path / "jump.yaml"
    spec.write_text(
        "name: jump\nroom: [0.0, 0.0, 4.0, 3.0]\nstart: {x: 1.2, y: 1.5, theta: 0.0}\n"
        "goal: {x: 2.2, y: 1.5, theta: 0.0}\n"
        "obstacles:\n- {type: box, x: 3.7, y: 0.4, size_x: 0.3, size_y: 0.3, height: 0.4}\n"
        "moving:\n- {index: 0, time_s: 1.05, pose: {x: 1.2, y: 1.5, theta: 0.0}}\n"
    )
    m = run_episode(str(spec), 0, max_seconds=3.0, progress=False)
    assert m.termination == "collision" and m.collisions >= 1 and not m.success
    assert m.min_clearance_m <= 0.0


def test_track_error_is_the_distance_to_the_nearest_planned_table_pose():
    from types import SimpleNamespace

    from evaluation.episode import _track_error

    # 1 m along x in 100 s (1 cm/s), then the same way back in the next 100 s.
    x = np.concatenate([np.linspace(0.0, 1.0, 101), np.linspace(1.0, 0.0, 101)[1:]])
    plan = SimpleNamespace(table=np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]),
                           times=np.arange(len(x), dtype=float))  # fmt: skip
    assert _track_error(plan, np.array([0.505, 0.03, 0.4]), due=50.0) == pytest.approx(np.hypot(0.005, 0.03))
    # Only the plan due within 5 s counts: 10 s late, the pair is 5 cm behind where it is due.
    assert _track_error(plan, np.array([0.40, 0.0, 0.0]), due=50.0) == pytest.approx(0.05)
    # On the way back (due at 150 s: x = 0.5), the outbound pass at x = 0.4 does not count.
    assert _track_error(plan, np.array([0.40, 0.0, 0.0]), due=150.0) == pytest.approx(0.05)
    assert _track_error(plan, np.array([0.48, 0.0, 0.0]), due=150.0) == pytest.approx(0.0, abs=1e-12)
    # A clock past the end measures from the last pose.
    assert _track_error(plan, np.array([0.0, 0.3, 0.0]), due=500.0) == pytest.approx(0.3)


def test_policy_uses_observations_only_and_returns_valid_actions():
    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(initial_head_scan=False))
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    for _ in range(30):
        actions = policy.act(obs)
        for a in env.agents:
            assert actions[a].shape == (25,) and np.all(np.isfinite(actions[a]))
        obs, *_ = env.step(actions)
    assert policy.status.phase in ("looking", "walking")
    assert policy.status.plans == 1  # planned once the first frames were mapped


def test_bad_policy_options_are_named():
    with pytest.raises(OptionsError, match="sync"):
        ScriptedPolicyOptions(sync="telepathy")
    with pytest.raises(ValueError, match="unknown fault"):
        run_episode("configs/maps/straight.yaml", 0, "earthquake", progress=False)
    assert "blackout" in FAULTS and "plain" in FAULTS


def test_evaluate_cli_writes_json_csv_and_plots(tmp_path):
    rows = main(
        [
            "--maps",
            "configs/maps/straight.yaml",
            "--max-seconds",
            "2",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert len(rows) == 1
    assert (tmp_path / "episodes.json").exists() and (tmp_path / "episodes.csv").exists()
    assert list(tmp_path.glob("*_map.png")) and list(tmp_path.glob("*_sync.png"))
    assert list(tmp_path.glob("*_margins.png"))
    clearance = np.array(rows[0].trace["clearance"])
    assert len(clearance) == 20 and np.all(np.diff(clearance[:, 0]) > 0)  # 2 s: every 0.1 s


def test_a_torso_tilt_stops_the_pair_and_it_stands_before_planning_again():
    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    options = ScriptedPolicyOptions(tilt_stop=0.15, tilt_hold=1.5)
    policy = ScriptedPolicy.for_env(env, options)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    while policy.status.phase != "walking":
        obs, *_ = env.step(policy.act(obs))
    for _ in range(50):
        obs, *_ = env.step(policy.act(obs))
    assert policy.status.phase == "walking"  # the straight carry itself stays below the limit
    tilted = {a: dict(o) for a, o in obs.items()}
    tilted["r2"]["torso_rp"] = np.array([0.0, 0.2], dtype=np.float32)  # robot 2 pitches 0.2 rad
    obs, *_ = env.step(policy.act(tilted))
    assert policy.status.phase == "stopped" and "tilt" in policy.status.reason
    plans, stopped_at = policy.status.plans, policy.time
    while policy.time < stopped_at + 1.4:
        obs, *_ = env.step(policy.act(obs))
        assert policy.status.phase == "stopped" and policy.status.plans == plans  # standing, no plan
    while policy.time < stopped_at + 3.0 and policy.status.phase == "stopped":
        obs, *_ = env.step(policy.act(obs))
    assert policy.status.phase == "walking" and policy.status.plans == plans + 1  # planned again
    with pytest.raises(OptionsError, match="tilt_stop"):
        ScriptedPolicyOptions(tilt_stop=0.0)


def test_localisation_benchmark_compares_the_fused_pose_with_ground_truth():
    from benchmarks.localisation import run

    rows = run("configs/maps/straight.yaml", 3.0, 1.0)
    robots = [r for r in rows if r["robot"] != "-"]
    assert [r["robot"] for r in robots[:2]] == ["r1", "r2"] and len(robots) == 6
    assert rows[-1]["phase"] == "time limit"
    for r in robots:
        assert 0.0 <= r["fused_xy_mm"] < 50.0 and abs(r["fused_yaw_mrad"]) < 50.0
    assert np.isnan(robots[0]["leg_forward_mm"]) and np.isfinite(robots[-1]["leg_forward_mm"])
    assert np.isnan(robots[0]["leg_yaw_mrad"]) and abs(robots[-1]["leg_yaw_mrad"]) < 50.0
    assert all(0.0 <= r["vo_valid_pct"] <= 100.0 for r in robots)
    assert all(np.isfinite(r["stance_slip_mm"]) and abs(r["stance_slip_mm"]) < 30.0 for r in robots)
    assert all(np.isfinite(r["vo_camera_yaw_mrad"]) and abs(r["vo_camera_yaw_mrad"]) < 10.0 for r in robots)


def test_the_true_head_camera_looks_along_the_robots_heading_in_opencv_axes():
    from benchmarks.localisation import _CameraHeading

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    _, infos = env.reset(seed=0)
    camera = _CameraHeading(env)
    for a in ("r1", "r2"):
        T = camera.true_camera(a)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9) and np.linalg.det(T[:3, :3]) > 0
        axis, down = T[:3, 2], T[:3, 1]  # OpenCV: z ahead, y down
        yaw = float(infos[a]["torso_pose"][2])
        assert abs(np.angle(np.exp(1j * (np.arctan2(axis[1], axis[0]) - yaw)))) < 0.1
        assert axis[2] < 0.0 and down[2] < -0.5  # looking somewhat down, image rows going down


def test_an_arrived_pair_off_the_goal_walks_the_rest_straight_and_no_further():
    from envs import geometry as geo
    from envs.se2 import compose

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(arrival_corrections=1))
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    while policy.status.phase != "walking":
        obs, *_ = env.step(policy.act(obs))
    table = policy.table_estimate()  # the pair's estimate (pair_estimate)
    own = compose(policy.status.fused_poses["r1"], np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0, 0.0]))
    assert np.allclose(table[:2], own[:2], atol=0.01)  # near robot 1's own, walking straight
    plans = policy.status.plans
    # Arrived, 8 cm and 0.05 rad short of the goal as the pair's pose sees it: a straight walk there.
    policy.status.phase = "arrived"
    policy.goal = policy.plan_goal = table + np.array([0.08, 0.0, 0.05])  # the planned goal is the task's
    obs, *_ = env.step(policy.act(obs))
    assert policy.status.phase == "walking" and policy.plan.primitives == ("direct",)
    assert policy.status.plans == plans  # no lattice plan
    assert np.allclose(policy.plan.table[0, :2], table[:2], atol=0.01)
    assert np.allclose(policy.plan.table[-1], policy.goal, atol=1e-9)
    v_max = policy.planner_options.trajectory.v1_max
    assert 0.08 / v_max <= policy.plan.duration < 4.0  # at the speed limits
    # The correction budget is spent: arrived off the goal again, the pair stands.
    policy.status.phase = "arrived"
    obs, *_ = env.step(policy.act(obs))
    assert policy.status.phase == "arrived"
    with pytest.raises(OptionsError, match="arrival"):
        ScriptedPolicyOptions(arrival_tolerance=(0.0, 0.1))


def test_robot2_yaw_source_places_robot_2_by_the_visual_feedback_with_the_chosen_yaw():
    from types import SimpleNamespace

    from envs.se2 import compose, wrap_angle

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    shift = np.array([0.01, -0.02, 0.03])
    poses = {}
    for source in ("planned", "visual", "own"):
        policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(robot2_yaw=source, pair_estimate="robot1"))
        policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
        policy.pair.fused = {"r1": np.array([0.1, 0.2, 0.3]), "r2": np.array([0.9, 0.3, -2.5])}
        policy.pair.vf_result = SimpleNamespace(valid=True)
        policy.pair.vf_recent = [(0.0, shift)]
        poses[source] = policy._pair_poses()[1]
    expected = compose(compose(np.array([0.1, 0.2, 0.3]), policy.start["r2"]), shift)
    for r2 in poses.values():
        np.testing.assert_allclose(r2[:2], expected[:2], atol=1e-12)  # the position: always visual
    assert poses["visual"][2] == pytest.approx(expected[2], abs=1e-12)
    assert poses["own"][2] == pytest.approx(-2.5, abs=1e-12)
    # No plan yet: the start's relative yaw (the pair facing each other).
    assert poses["planned"][2] == pytest.approx(wrap_angle(0.3 + policy.start["r2"][2]), abs=1e-12)

    # On a plan: robot 1's fused yaw plus the plan's relative yaw at the sample due now.
    class Plan:
        times = np.array([0.0, 1.0, 2.0])
        robot1 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.2]])
        robot2 = np.array([[0.8, 0.0, np.pi], [0.8, 0.0, np.pi - 0.2], [0.8, 0.0, np.pi - 0.4]])

        def __len__(self):
            return 3

    policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(robot2_yaw="planned", pair_estimate="robot1"))
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    policy.pair.fused = {"r1": np.array([0.1, 0.2, 0.3]), "r2": np.array([0.9, 0.3, -2.5])}
    policy.pair.vf_result = SimpleNamespace(valid=True)
    policy.pair.vf_recent = [(0.0, shift)]
    policy.plan, policy._plan_start, policy.time = Plan(), 0.0, 1.0
    assert policy._pair_poses()[1][2] == pytest.approx(wrap_angle(0.3 + np.pi - 0.3), abs=1e-12)
    with pytest.raises(OptionsError, match="robot2_yaw"):
        ScriptedPolicyOptions(robot2_yaw="compass")


def test_the_mean_pair_estimate_places_robot_1_midway_between_its_own_and_robot_2s_fusion():
    from types import SimpleNamespace

    from envs import geometry as geo
    from envs.se2 import compose, inverse

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    shift = np.array([0.01, -0.02, 0.03])
    r1_own = np.array([0.1, 0.2, 3.1])
    r1_true = np.array([0.16, 0.12, -3.1])  # where robot 2's fusion says robot 1 is (yaw across +-pi)
    estimates = {}
    for mode in ("robot1", "mean"):
        policy = ScriptedPolicy.for_env(env, ScriptedPolicyOptions(pair_estimate=mode))
        policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
        offset = compose(policy.start["r2"], shift)
        policy.pair.fused = {"r1": r1_own.copy(), "r2": compose(r1_true, offset)}
        policy.pair.vf_result = SimpleNamespace(valid=True)
        policy.pair.vf_recent = [(0.0, shift)]
        estimates[mode] = (policy._pair_poses(), policy.table_estimate())
    (r1, r2), table = estimates["mean"]
    np.testing.assert_allclose(r1[:2], [0.13, 0.16], atol=1e-12)
    assert np.cos(r1[2] - np.pi) == pytest.approx(1.0, abs=1e-12)  # the circular mean: pi, not 0
    # Robot 2 keeps the measured offset from the mean, and the table follows the mean.
    np.testing.assert_allclose(compose(inverse(r1), r2), compose(policy.start["r2"], shift), atol=1e-12)
    np.testing.assert_allclose(
        table, compose(r1, np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0, 0.0])), atol=1e-12
    )
    np.testing.assert_allclose(estimates["robot1"][0][0], r1_own, atol=0)  # robot 1's own, untouched
    with pytest.raises(OptionsError, match="pair_estimate"):
        ScriptedPolicyOptions(pair_estimate="median")


def test_a_handover_carries_the_correction_the_previous_blend_had_reached():
    from types import SimpleNamespace

    class Walker:  # records the handed-over trajectories; its odometry is the map's
        lead = None

        def __init__(self):
            self.handed = []

        def handover(self):
            return 0.5, True  # the kept footsteps run 0.5 s

        def commands_from_odometry(self, poses, estimate):
            return poses

        def set_trajectory(self, times, poses, lead=None):
            self.handed.append((times, poses))

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    times = np.arange(0.0, 20.0, 0.1)
    plan = SimpleNamespace(times=times, robot1=np.zeros((times.size, 3)), robot2=np.zeros((times.size, 3)))
    first = {}
    fused = SimpleNamespace(pose=np.zeros(3))  # the pair's best pose (both robots at the map's origin)
    for carry in (True, False):
        options = ScriptedPolicyOptions(correction_carry=carry, correction_time=5.0)
        policy = ScriptedPolicy.for_env(env, options)
        policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
        policy.walkers = {a: Walker() for a in ("r1", "r2")}
        policy._estimates = {a: SimpleNamespace(torso_planar=np.zeros(3)) for a in ("r1", "r2")}
        fused.pose = np.zeros(3)
        policy._pair_poses = lambda: (fused.pose.copy(), fused.pose.copy())
        policy.time = 0.0
        policy._follow(plan, 0.0, continuing=False)
        for t, shift in ((1.0, 0.03), (2.0, 0.06)):  # the fused pose moves 3 cm per handover
            policy.time = t
            fused.pose = np.array([-shift, 0.0, 0.0])  # odometry = map + shift
            policy._follow(plan, t)
        (t1, p1), (t2, p2) = policy.walkers["r1"].handed[1:]
        # The second handover takes over 1 s into the first one's blend (both start 0.5 s ahead).
        due = p1[np.searchsorted(t1, 1.0 - 1e-9)]
        first[carry] = (p2[0], due)
        # Along each handed trajectory the correction grows at (target - start) / 5 s at most.
        assert np.max(np.abs(np.diff(p2[:, 0]))) <= (0.06 - p2[0, 0]) * 0.1 / 5.0 + 1e-12
    start, due = first[True]
    np.testing.assert_allclose(start, due, atol=1e-12)  # carried: no jump at the handover
    np.testing.assert_allclose(due, [0.03 / 5.0, 0.0, 0.0], atol=1e-12)  # 1 s of a 5 s blend of 3 cm
    start, due = first[False]
    np.testing.assert_allclose(start - due, [0.03 * 4.0 / 5.0, 0.0, 0.0], atol=1e-12)  # the old jump


def test_a_stopped_pair_against_an_obstacle_backs_the_table_out_straight():
    from baseline.planning import Costmap

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    options = ScriptedPolicyOptions(reposition_attempts=1)
    policy = ScriptedPolicy.for_env(env, options)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    policy.pair.fused = {"r1": np.zeros(3), "r2": np.array([0.76, 0.0, np.pi])}
    table = policy.table_estimate()
    res = policy.planner_options.lattice.resolution
    occ = np.zeros((160, 160), dtype=bool)  # 4 m x 4 m around the pair
    origin = (-2.0, -2.0)
    xs = origin[0] + (np.arange(160) + 0.5) * res
    occ[76:84, (xs > 1.03) & (xs < 1.08)] = True  # a post against robot 2's back (planner model)
    costmap = Costmap(occ, res, origin)
    forward, back = (0.1, 0.0, 0.0), (-0.1, 0.0, 0.0)
    assert policy._reposition(costmap, (forward, back))  # forward stays in the post: skipped
    assert policy.plan.primitives == ("direct",) and policy.status.repositions == 1
    np.testing.assert_allclose(policy.plan.table[0], table, atol=1e-9)
    np.testing.assert_allclose(policy.plan.table[-1], table + np.array([-0.1, 0.0, 0.0]), atol=1e-9)
    assert policy._hold_until > policy.time + float(policy.plan.times[-1])  # plans again after it
    # The budget is spent: no more moves.
    assert not policy._reposition(costmap, (back,))
    with pytest.raises(OptionsError, match="reposition_attempts"):
        ScriptedPolicyOptions(backoff_moves=((0.1, 0.0),))


def test_a_stopped_pair_with_no_path_turns_its_heads_through_the_scan_and_back():
    from types import SimpleNamespace

    from envs.robot import ACTUATED_JOINT_NAMES

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    options = ScriptedPolicyOptions(head_scan=(0.8, -0.8), head_scan_dwell=1.0, head_scans=1, scan_moves=())
    policy = ScriptedPolicy.for_env(env, options)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    no_path = SimpleNamespace(found=False, status=SimpleNamespace(name="NO_PATH"))
    policy.planner = SimpleNamespace(
        plan=lambda *_: no_path, set_costmap=lambda _: None, options=None,
        free_goal_near=lambda goal, _: (goal, 0.0),  # the goal's footprint is free
    )  # fmt: skip
    policy._plan_fresh()
    assert policy.status.phase == "stopped" and policy.status.head_scans == 1
    assert "turning the heads" in policy.status.reason
    assert policy._hold_until == pytest.approx(policy.time + 3.0)  # two angles and back, 1 s each
    yaw = ACTUATED_JOINT_NAMES.index("HeadYaw")
    nominal = float(obs["r1"]["joint_pos"][yaw])
    odometry_frames = []  # times of the visual odometry's frames: none while the heads turn
    update = policy.vo["r1"].update
    policy.vo["r1"].update = lambda *args: (odometry_frames.append(policy.time), update(*args))[1]
    seen = {a: [] for a in env.agents}
    for _ in range(320):
        obs, *_ = env.step(policy.act(obs))
        for a in env.agents:
            seen[a].append(float(obs[a]["joint_pos"][yaw]) - nominal)
    for a in env.agents:
        head = np.array(seen[a])
        assert head[90] == pytest.approx(0.8, abs=0.05) and head[190] == pytest.approx(-0.8, abs=0.05)
        assert abs(head[-1]) < 0.05  # back at the nominal after the scan
    assert not policy.head_scan.active
    assert odometry_frames and min(odometry_frames) >= 3.0 - 1e-9  # back to the odometry after it
    # The budget is spent: the next no-path stop stands without a scan.
    policy._plan_fresh()
    assert policy.status.head_scans == 1 and not policy._scan_heads()
    with pytest.raises(OptionsError, match="head_scan"):
        ScriptedPolicyOptions(head_scan=(3.0,))


def test_the_initial_head_scan_maps_before_the_first_plan():
    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    options = ScriptedPolicyOptions(head_scan=(0.6,), head_scan_dwell=0.5, initial_head_scan=True)
    policy = ScriptedPolicy.for_env(env, options)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    phases = []
    for _ in range(150):
        obs, *_ = env.step(policy.act(obs))
        phases.append((policy.time, policy.status.phase, policy.status.plans))
    first_plan = next(t for t, _, plans in phases if plans == 1)
    # Three frames (0.2 s at 15 Hz), then one angle and back at 0.5 s each, then the plan.
    assert 1.0 <= first_plan <= 1.3, first_plan
    assert all(p == "looking" for t, p, _ in phases if t < first_plan)
    assert policy.status.head_scans == 0  # the initial scan is not one of the stopped pair's


def test_a_goal_with_a_mapped_cell_under_its_footprint_is_shifted_to_the_nearest_free_pose():
    from baseline.planning import Costmap, LatticePlanner

    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml")
    obs, _ = env.reset(seed=0)
    policy = ScriptedPolicy.for_env(env)
    policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
    policy.goal = np.array([1.0, 0.0, 0.0])
    res = policy.planner_options.lattice.resolution
    origin = (-2.0, -2.0)
    ys = origin[1] + (np.arange(160) + 0.5) * res

    def wall_at(y_edge: float) -> Costmap:  # a wall along x, from y_edge up (beside the goal)
        occ = np.zeros((160, 160), dtype=bool)
        occ[ys >= y_edge, :] = True
        return Costmap(occ, res, origin)

    # The nearest wall that touches the goal's footprint (the planner's model, margin included).
    for y_edge in np.arange(0.6, 0.0, -res):
        policy.planner = LatticePlanner(wall_at(y_edge), policy.planner_options)
        state = policy.planner.lattice_state(tuple(policy.goal))
        if not np.isfinite(policy.planner.footprint_cost(state)):
            break
    policy._choose_plan_goal()
    shift = policy.plan_goal - policy.goal
    assert policy.status.goal_shift == pytest.approx(0.025)
    assert np.hypot(shift[0], shift[1]) == pytest.approx(0.025) and shift[1] < 0  # away from the wall
    assert shift[2] == 0.0
    assert np.isfinite(policy.planner.footprint_cost(policy.planner.lattice_state(tuple(policy.plan_goal))))
    # One cell further in, 5 cm clears it; two cells in, nothing does (the plan will name the goal).
    policy.planner = LatticePlanner(wall_at(y_edge - res), policy.planner_options)
    policy._choose_plan_goal()
    assert policy.status.goal_shift == pytest.approx(0.05) and policy.plan_goal[1] < 0
    policy.planner = LatticePlanner(wall_at(y_edge - 2 * res), policy.planner_options)
    policy._choose_plan_goal()
    assert policy.status.goal_shift == 0.0 and np.array_equal(policy.plan_goal, policy.goal)
    # With the wall gone, the task goal again.
    policy.planner = LatticePlanner(wall_at(1.9), policy.planner_options)
    policy._choose_plan_goal()
    assert policy.status.goal_shift == 0.0 and np.array_equal(policy.plan_goal, policy.goal)
    with pytest.raises(OptionsError, match="goal_shifts"):
        ScriptedPolicyOptions(goal_shifts=(0.0,))


def test_benchmark_episodes_run_on_one_core_with_single_threaded_helpers():
    import os
    import subprocess
    import sys

    cores = sorted(os.sched_getaffinity(0))
    code = (
        "import os, cv2; from benchmarks.common import use_one_core; "
        f"c = use_one_core({cores[-1]}); "
        "print(c, sorted(os.sched_getaffinity(0)), os.environ['LP_NUM_THREADS'], cv2.getNumThreads())"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    out = run.stdout.split()
    assert out == [str(cores[-1]), f"[{cores[-1]}]", "0", "1"]
    from benchmarks.common import use_one_core

    with pytest.raises(ValueError, match="not one of this process's cores"):
        use_one_core(max(cores) + 1000)
    assert sorted(os.sched_getaffinity(0)) == cores  # the bad call changed nothing


def test_policy_overrides_read_each_field_kind_and_name_bad_ones():
    base = ScriptedPolicyOptions()
    o = base.with_overrides(
        ["mirrored_gait=yes", "tilt_stop=0.15", "goal_shifts=0.02,0.04", "head_scans=1", "sync=reflection",
         "backoff_moves=-0.1,0,0;-0.1,0.1,0.2", "scan_moves=", "tilt_stop=0.2"]
    )  # fmt: skip
    assert o.mirrored_gait is True and o.tilt_stop == 0.2  # a later pair wins
    assert o.goal_shifts == (0.02, 0.04) and o.head_scans == 1 and o.sync == "reflection"
    assert o.backoff_moves == ((-0.1, 0.0, 0.0), (-0.1, 0.1, 0.2)) and o.scan_moves == ()
    assert base.with_overrides(["tilt_stop=none", "mirrored_gait=off"]).tilt_stop is None
    assert base.with_overrides([]) == base and base.mirrored_gait is False  # the base is untouched
    for pairs, words in [
        (["nope=1"], ["unknown policy option 'nope'", "mirrored_gait", "tilt_stop"]),
        (["mirrored_gait"], ["not KEY=VALUE"]),
        (["walking=1"], ["stage's options dataclass", "set it in Python"]),
        (["mirrored_gait=perhaps"], ["mirrored_gait", "'true'"]),
        (["head_scans=1.5"], ["head_scans"]),
        (["arrival_tolerance=0.1"], ["needs 2 comma-separated numbers"]),
        (["backoff_moves=-0.1,0"], ["3 numbers"]),
        (["sync=fast"], ["sync must be one of"]),  # the dataclass's own validation
        (["goal_shifts=0.6"], ["goal_shifts"]),
    ]:
        with pytest.raises(OptionsError) as err:
            base.with_overrides(pairs)
        for w in words:
            assert w in str(err.value), (pairs, str(err.value))


def test_policy_overrides_set_stage_fields_from_the_pipelines_own_stage_defaults():
    from baseline.policy import STAGES, default_stage_options

    base = ScriptedPolicyOptions()
    o = base.with_overrides(
        ["walking.gait.zmp_inset=0.02", "planner.trajectory.omega_max=0.2",
         "walking.balance.ankle_roll_damping=0.03", "walking.compliance=none",
         "fusion.max_innovation=0.01,0.02"]
    )  # fmt: skip
    # Each stage starts from the pipeline's choice, not the class's default: hand_task stays off,
    # the planner keeps its expansion budget and path timing apart from the one field set.
    walking, planner = default_stage_options("walking"), default_stage_options("planner")
    assert o.walking.gait.zmp_inset == 0.02 and o.walking.hand_task is walking.hand_task is False
    assert o.walking.gait.step_height == walking.gait.step_height  # the rest of the stage kept
    assert o.planner.trajectory.omega_max == 0.2 and o.planner.max_expansions == planner.max_expansions
    assert o.planner.trajectory.v1_max == planner.trajectory.v1_max == 0.06
    # A part that is off (None) starts from its class's defaults; none switches one off.
    assert o.walking.balance.ankle_roll_damping == 0.03 and o.walking.compliance is None
    assert walking.compliance is not None and walking.balance is None
    assert o.fusion.max_innovation == (0.01, 0.02)
    assert base.walking == walking and base.stage("walking") == walking  # the base is untouched
    assert ScriptedPolicyOptions(walking=None).walking == walking  # None stands for the default
    assert all(base.stage(s) == default_stage_options(s) for s in STAGES)
    for pairs, words in [
        (["walking.nope=1"], ["walking.nope", "WalkingOptions has fields", "hand_task"]),
        (["walking.gait=1"], ["holds an options dataclass", "walking.gait.FIELD=VALUE"]),
        (["walking.gait=none"], ["holds an options dataclass"]),
        (["tilt_stop.x=1"], ["has no fields", "STAGE.FIELD"]),
        (["planner.trajectory.omega_max=fast"], ["planner.trajectory.omega_max", "float"]),
        (["walking.alpha=0.2,0.2"], ["walking.alpha", "sum to 1"]),  # the stage's own validation
        (["nope.x=1"], ["unknown policy option 'nope'"]),
    ]:
        with pytest.raises(OptionsError) as err:
            base.with_overrides(pairs)
        for w in words:
            assert w in str(err.value), (pairs, str(err.value))
    with pytest.raises(OptionsError, match="valid stages"):
        base.stage("gait")


def test_benchmark_clis_pass_policy_overrides_to_every_episode(monkeypatch, capsys):
    import sys

    import benchmarks.common
    import benchmarks.pipeline as pipeline
    import benchmarks.sync as sync

    monkeypatch.setattr(benchmarks.common, "use_one_core", lambda core=None: 0)  # keep pytest unpinned
    seen = []

    def fake_episode(map_name, seed, fault="none", sync_mode="reflection+visual", max_seconds=300.0,
                     video=None, progress=True, policy_options=None, env_options=None):  # fmt: skip
        seen.append((map_name, sync_mode, policy_options, env_options))
        raise RuntimeError("stop here")

    for module, argv in [(pipeline, ["--skip-paper", "--generated", "1", "--faults", ""]),
                         (sync, ["--modes", "reflection"])]:  # fmt: skip
        monkeypatch.setattr(module, "run_episode", fake_episode)
        monkeypatch.setattr(
            sys, "argv", ["x", *argv, "--policy", "mirrored_gait=true", "--policy", "tilt_stop=0.2"]
        )
        with pytest.raises(RuntimeError, match="stop here"):
            module.main()
        map_name, sync_mode, options, _ = seen[-1]
        assert options.mirrored_gait is True and options.tilt_stop == 0.2
        assert sync_mode == ("reflection" if module is sync else "reflection+visual")
        monkeypatch.setattr(sys, "argv", ["x", *argv, "--policy", "nope=1"])
        with pytest.raises(SystemExit):
            module.main()
        assert "unknown policy option 'nope'" in capsys.readouterr().err
    assert len(seen) == 2
    with pytest.raises(SystemExit):
        main(["--policy", "walking=1", "--maps", "configs/maps/straight.yaml"])
    assert "set it in Python" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--env", "camera_rate=7.5", "--maps", "configs/maps/straight.yaml"])
    assert "camera_rate_hz" in capsys.readouterr().err  # the valid options named


def test_pipeline_benchmark_runs_the_paper_maps_per_fault_set_and_seed(monkeypatch, tmp_path, capsys):
    import json
    import sys

    import benchmarks.common
    import benchmarks.pipeline as pipeline
    from evaluation.episode import EpisodeMetrics

    monkeypatch.setattr(benchmarks.common, "use_one_core", lambda core=None: 0)  # keep pytest unpinned

    def fake_episode(map_name, seed, fault="none", sync_mode="reflection+visual", max_seconds=300.0,
                     video=None, progress=True, policy_options=None, env_options=None):  # fmt: skip
        envs_seen.append(env_options)
        return EpisodeMetrics(map=map_name, seed=seed, faults=fault, sync=sync_mode, success=seed == 0,
                              time_s=10.0, real_time_factor=2.0)  # fmt: skip

    envs_seen: list = []
    monkeypatch.setattr(pipeline, "run_episode", fake_episode)
    out = tmp_path / "p.json"
    argv = ["x", "--generated", "2", "--faults", "slip", "--paper-faults", "none,noise", "--seeds", "0,1",
            "--json", str(out), "--env", "camera_rate_hz=7.5", "--env", "camera_latency_ticks=2"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    pipeline.main()
    data = json.loads(out.read_text())
    assert set(data["summary"]) == {"paper", "paper/noise", "generated", "faults"}
    for group, n in (("paper", 10), ("paper/noise", 10), ("generated", 4), ("faults", 2)):
        eps = data["episodes"][group]
        assert data["summary"][group]["episodes"] == n and len(eps) == n
        assert data["summary"][group]["success_rate"] == 0.5  # seed 0 of every pair
        assert sorted({e["seed"] for e in eps}) == [0, 1]
    assert {e["faults"] for e in data["episodes"]["paper/noise"]} == {"noise"}
    assert {e["faults"] for e in data["episodes"]["faults"]} == {"slip"}
    assert "paper/noise: 5/10 delivered" in capsys.readouterr().out
    # --env reaches every episode, recorded in the JSON; a bad one exits naming the valid options.
    given = {"camera_rate_hz": 7.5, "camera_latency_ticks": 2}
    assert len(envs_seen) == 26 and all(e == given for e in envs_seen) and data["env_overrides"] == given
    for bad, named in (("camra=1", "camera_rate_hz"), ("camera_rate_hz=-1", "positive"),
                       ("map=paper_2", "set by the benchmark"), ("camera_rate_hz", "KEY=VALUE")):  # fmt: skip
        monkeypatch.setattr(sys, "argv", ["x", "--generated", "0", "--skip-paper", "--env", bad])
        with pytest.raises(SystemExit):
            pipeline.main()
        assert named in capsys.readouterr().err
    with pytest.raises(OptionsError, match="max_cycles"):
        run_episode("configs/maps/straight.yaml", 0, env_options={"max_cycles": 5})


def test_depth_median_filters_what_the_policy_maps_and_keeps_the_noisy_start_plannable():
    from baseline.perception.mapping import MappingOptions, median_depth

    with pytest.raises(OptionsError, match="depth_median_px"):
        ScriptedPolicyOptions(depth_median_px=4)
    env = cotransport_v1.parallel_env(map="configs/maps/straight.yaml", faults={"depth_noise_std": 0.005})
    maps = {}
    for median in (0, 5):
        obs, _ = env.reset(seed=0)
        band = MappingOptions(obstacle_min_height=0.12, ground_max_height=0.05)
        opts = ScriptedPolicyOptions(initial_head_scan=False, depth_median_px=median, mapping=band)
        policy = ScriptedPolicy.for_env(env, opts)
        policy.reset(obs, {a: env.reference_segmentation(a) for a in env.agents})
        assert policy.mapper.options.obstacle_min_height == 0.12  # the given mapping options kept
        seen: list[np.ndarray] = []
        policy.mapper.update = lambda depth, *args, _up=policy.mapper.update, _seen=seen: (
            _seen.append(depth) or _up(depth, *args)
        )
        checked = 0
        for _ in range(60):
            before = len(seen)
            actions = policy.act(obs)
            if len(seen) > before:  # a fresh frame: robot 1's image first, as the policy uses it
                expected = median_depth(obs["r1"]["depth"], 5) if median else obs["r1"]["depth"]
                assert np.array_equal(seen[before], expected)
                checked += 1
            obs, *_ = env.step(actions)
        assert checked >= 3
        maps[median] = policy.mapper.grid().occupied.sum()
    assert maps[5] < maps[0]  # the filtered depth maps fewer phantom obstacle cells


def test_an_episode_ends_only_after_the_policy_has_checked_its_arrival():
    from types import SimpleNamespace

    from evaluation.episode import _EpisodeEnd

    still = {"table": [np.zeros(3)] * 600}  # the table has not moved for 6 s
    status = SimpleNamespace(phase="walking", repositions=0, head_scans=0)
    end = _EpisodeEnd()
    assert not end.update(status, still)
    status.phase = "arrived"  # the walkers finished on this tick; the policy checks it on the next
    assert not end.update(status, still)
    status.phase = "walking"  # off the goal by its estimate: it walks the rest
    assert not end.update(status, still)
    status.phase = "arrived"
    # Arrived and still for 5 s: longer than the env's 2 s settle, which delivers the table first
    # when it is within the goal's tolerances.
    assert not any(end.update(status, still) for _ in range(500))
    assert end.update(status, still)
    moving = {"table": [np.full(3, 0.001 * i) for i in range(300)]}
    assert not _EpisodeEnd(arrived_ticks=0).update(status, moving)
    # Stopped with no safe path: over after 10 s with no new move or head scan.
    status.phase = "stopped"
    end = _EpisodeEnd()
    assert not any(end.update(status, still) for _ in range(1000))
    status.repositions = 1  # it moved to try again on this tick: the count starts over after it
    assert not any(end.update(status, still) for _ in range(1001))
    assert end.update(status, still)


def test_the_estimate_error_compares_the_policys_belief_with_the_truth_in_the_map_frame():
    from envs.se2 import difference
    from evaluation.episode import _MapFrame

    goal_world, goal_map = np.array([2.0, 1.0, 0.5]), np.array([1.0, -0.5, -0.3])
    np.testing.assert_allclose(_MapFrame(goal_world, goal_map)(goal_world), goal_map, atol=1e-12)
    # 10 cm along the world's x is 10 cm along the direction the map frame's yaw (0.8 rad) sees it
    moved = _MapFrame(goal_world, goal_map)(goal_world + [0.1, 0.0, 0.0])
    np.testing.assert_allclose(moved[:2] - goal_map[:2], [0.1 * np.cos(0.8), -0.1 * np.sin(0.8)], atol=1e-12)
    error = difference(np.array([0.03, -0.04, -3.1]), np.array([0.0, 0.0, 3.1]))  # estimate - truth
    np.testing.assert_allclose(error, [-0.03, 0.04, 6.2 - 2 * np.pi], atol=1e-12)


def test_stage_benchmark_splits_an_episode_into_parts_that_add_up_and_unpatches_after():
    import mujoco

    import benchmarks.stages as stages
    from baseline.perception.visual_odometry import VisualOdometry

    originals = (VisualOdometry.update, mujoco.mj_step, ScriptedPolicy.act)
    result = stages.run("configs/maps/straight.yaml", 2.0, env={"camera_rate_hz": 7.5})
    assert (VisualOdometry.update, mujoco.mj_step, ScriptedPolicy.act) == originals  # restored
    assert "update" in vars(VisualOdometry) and "_deform" in vars(ScriptedPolicy)
    rows = {r["stage"].strip(): r for r in result["rows"] if r["stage"].strip() != "other"}
    assert rows["env step"]["calls"] == 200 and rows["policy act"]["calls"] == 200  # 2 s of 10 ms ticks
    assert rows["walking control"]["calls"] == 400 and rows["visual odometry"]["calls"] > 0
    assert 14 <= rows["head cameras (render + read)"]["calls"] <= 15  # 7.5 Hz over 2 s, not the reset's
    # A parent's children and its "other" row add up to it; the top level and the set-up to the wall.
    out = result["rows"]
    for i, r in enumerate(out):
        level = (len(r["stage"]) - len(r["stage"].lstrip())) // 2
        kids, j = [], i + 1
        while j < len(out) and (len(out[j]["stage"]) - len(out[j]["stage"].lstrip())) // 2 > level:
            if (len(out[j]["stage"]) - len(out[j]["stage"].lstrip())) // 2 == level + 1:
                kids.append(out[j]["wall_s"])
            j += 1
        if kids:
            assert sum(kids) == pytest.approx(r["wall_s"], rel=1e-9)
            assert all(k >= 0.0 for k in kids)
    top = [r["wall_s"] for r in out if not r["stage"].startswith(" ")]
    assert sum(top) == pytest.approx(result["wall_s"], rel=1e-9)
    assert result["sim_s"] == pytest.approx(2.0, abs=0.011)
    assert result["real_time_factor"] == pytest.approx(result["sim_s"] / result["wall_s"])
    physics = rows["physics (mj_step)"]["wall_s"]
    assert result["physics_ratio"] == pytest.approx(result["wall_s"] / physics)
    assert result["physics_ratio"] > 1
    r = rows["visual odometry"]
    assert r["ms_per_sim_s"] == pytest.approx(1000.0 * r["wall_s"] / result["sim_s"])
    assert r["rtf_without"] > result["real_time_factor"]
    with pytest.raises(AttributeError, match="no such function"):
        with stages.timed_stages((("x", "", "baseline.policy:ScriptedPolicy.no_such_stage"),)):
            pass
    assert ScriptedPolicy.act is originals[2]


def test_the_pipeline_yaml_holds_the_default_choices_and_bad_files_are_named(tmp_path):
    assert ScriptedPolicyOptions.from_yaml("configs/baseline/pipeline.yaml") == ScriptedPolicyOptions()
    mine = tmp_path / "mine.yaml"
    mine.write_text(
        "mirrored_gait: true\nwalking:\n  gait:\n    zmp_inset: 0.02\nbackoff_moves: [[-0.1, 0, 0]]\n"
    )
    o = ScriptedPolicyOptions.from_yaml(mine)
    assert o.mirrored_gait and o.walking.gait.zmp_inset == 0.02 and o.backoff_moves == ((-0.1, 0.0, 0.0),)
    assert o.walking.hand_task is False  # the rest of the stage is the pipeline's
    mine.write_text("walking:\n  nope: 1\n")
    with pytest.raises(OptionsError, match="mine.yaml.*walking.nope"):
        ScriptedPolicyOptions.from_yaml(mine)
    with pytest.raises(OptionsError, match="missing.yaml"):
        ScriptedPolicyOptions.from_yaml(tmp_path / "missing.yaml")


def test_inflation_stage_reaches_the_planners_costmap():
    from baseline.perception.mapping import MappingOptions
    from baseline.planning import InflationOptions
    from baseline.policy.pair_map import PairMap

    o = ScriptedPolicyOptions().with_overrides(["inflation.mode=exponential", "inflation.radius=0.25"])
    assert o.inflation == InflationOptions(mode="exponential", radius=0.25)
    assert ScriptedPolicyOptions().inflation == InflationOptions()
    pair_map = PairMap(np.zeros(2), 2.0, MappingOptions(), 0.025, 0.12, o.inflation)
    poses = (np.array([-0.4, 0.0, 0.0]), np.array([0.4, 0.0, np.pi]))
    assert pair_map.costmap(poses).inflation == o.inflation
    with pytest.raises(OptionsError, match="mode"):
        ScriptedPolicyOptions().with_overrides(["inflation.mode=cone"])


def test_the_pipelines_plans_keep_the_pair_rigid():
    """The arms hold the table in the walking frame, so the pipeline plans no relative angle."""
    from baseline.planning import Costmap, LatticePlanner
    from baseline.policy import default_stage_options
    from envs.maps import load_map

    options = default_stage_options("planner")
    spec = load_map("paper_4")
    costmap = Costmap.from_occupancy_grid(spec.occupancy_grid(options.lattice.resolution))
    plan = LatticePlanner(costmap, options).plan(spec.start, spec.goal).trajectory
    assert plan is not None and len(plan.times) > 100
    np.testing.assert_allclose(plan.configs[:, 3:], 0.0, atol=1e-9)  # both relative angles
    turn = plan.robot2[:, 2] - plan.robot1[:, 2]
    rel = np.arctan2(np.sin(turn), np.cos(turn))
    np.testing.assert_allclose(np.abs(rel), np.pi, atol=1e-9)  # the robots face each other throughout
