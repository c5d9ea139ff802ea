"""Head-camera rendering: what the speed-ups (``CameraRig.render_rgbd``, worker threads) must not change."""

import threading

import mujoco
import numpy as np
import pytest

from envs import cotransport_v1, robot_mjcf, robot_visuals
from envs.config import CotransportOptions
from envs.errors import ConfigError
from envs.robot import ACTUATED_JOINT_NAMES, nominal_posture

NOMINAL = np.delete(nominal_posture(), 8).astype(np.float32)  # RHipYawPitch is not actuated
HEAD_YAW = ACTUATED_JOINT_NAMES.index("HeadYaw")
HEAD_PITCH = ACTUATED_JOINT_NAMES.index("HeadPitch")


@pytest.fixture(scope="module")
def env():
    e = cotransport_v1.parallel_env(map="paper_1", cameras=True, max_cycles=10**6)
    e.reset(seed=0)
    yield e
    e.close()


def look(env, yaw, pitch, steps=40):
    """Turns both heads (servo targets) and lets them get there."""
    action = NOMINAL.copy()
    action[HEAD_YAW], action[HEAD_PITCH] = yaw, pitch
    for _ in range(steps):
        env.step({a: action for a in env.agents})


@pytest.mark.parametrize(("yaw", "pitch"), [(0.0, 0.0), (0.9, 0.3), (-1.2, -0.4), (2.0, 0.5)])
def test_frustum_culling_changes_no_pixel(env, yaw, pitch):
    look(env, yaw, pitch)
    rig = env._camera_rig()
    groups = env.model.geom_group.copy()
    rig.cull = False
    try:
        full = rig.render_rgbd(env.data, env._cameras, 320, 240)
    finally:
        rig.cull = True
    culled = rig.render_rgbd(env.data, env._cameras, 320, 240)
    assert np.array_equal(env.model.geom_group, groups)  # the model's groups are restored
    for camera, (rgb, depth), (rgb_c, depth_c) in zip(env._cameras, full, culled, strict=True):
        assert rig._outside_view(env.data, camera, 320 / 240).any()  # something was culled
        assert np.array_equal(rgb, rgb_c)
        assert np.array_equal(depth, depth_c)


def test_overview_is_the_same_before_and_after_a_head_capture(env):
    before = env.render_camera("overview", 160, 120)
    env._capture_all()
    assert np.array_equal(env.render_camera("overview", 160, 120), before)


def test_marks_are_the_strips_details_and_camera_as_visual_only_meshes(env):
    marks = robot_visuals.link_marks()
    boxes = [b for groups in marks.values() for _, bs in groups for b in bs]
    details = sum(len(v) for v in robot_visuals._printed_details().values())
    strips = sum(len(v) for v in robot_visuals._STRIPS.values())
    assert len(boxes) == details + strips + 1  # + the camera housing
    assert {rgba for groups in marks.values() for rgba, _ in groups} == {
        robot_visuals.MARK_BLACK,
        "0.3 0.32 0.36 1",
    }
    model = env.model
    mesh = int(mujoco.mjtGeom.mjGEOM_MESH)
    for prefix in ("r1/", "r2/"):
        ids = [
            i
            for i in range(model.ngeom)
            if model.geom(i).name.startswith(prefix) and "_marks" in model.geom(i).name
        ]
        assert len(ids) == sum(len(g) for g in marks.values())
        assert all(model.geom_type[i] == mesh for i in ids)
        assert not model.geom_contype[ids].any() and not model.geom_conaffinity[ids].any()
    # every box is in its link's mesh: 24 vertices each (4 per face, the face's normal)
    mark_meshes = [m for m in range(model.nmesh) if "_marks" in model.mesh(m).name]
    assert sum(int(model.mesh_vertnum[m]) for m in mark_meshes) == 24 * len(boxes)


def test_limbs_and_feet_are_drawn_as_meshes_over_hidden_collision_primitives(env):
    model = env.model
    for prefix in ("r1/", "r2/"):
        for link in ("LThigh", "RTibia", "LBicep", "RForeArm", "l_wrist", "r_ankle"):
            collision, visual = model.geom(f"{prefix}{link}_geom"), model.geom(f"{prefix}{link}_visual")
            assert collision.contype[0] and collision.group[0] == robot_mjcf.COLLISION_GROUP
            assert visual.type[0] == mujoco.mjtGeom.mjGEOM_MESH and visual.group[0] == 0
            assert not visual.contype[0] and not visual.conaffinity[0]
            assert visual.bodyid[0] == collision.bodyid[0]
            # the same place (the mesh's frame is its centroid: the primitive's centre)
            assert np.allclose(env.data.geom_xpos[visual.id], env.data.geom_xpos[collision.id], atol=1e-6)
            assert visual.rbound[0] >= collision.rbound[0] - 1e-6  # culling stays conservative
        torso, head = model.geom(f"{prefix}torso_geom"), model.geom(f"{prefix}Head_geom")
        assert torso.group[0] == 0 and head.group[0] == 0  # drawn as primitives


def test_capsule_mesh_has_the_builtin_outline():
    p0, p1, r = np.array([0.01, 0.0, 0.0]), np.array([0.1, 0.02, -0.03]), 0.024
    verts, normals, faces = robot_visuals._capsule_mesh(p0, p1, r)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    t = np.clip((verts - p0) @ axis, 0.0, np.linalg.norm(p1 - p0))
    closest = p0 + t[:, None] * axis
    assert np.allclose(np.linalg.norm(verts - closest, axis=1), r)  # on the capsule's surface
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.allclose((verts - closest) / r, normals)  # smooth normals, outward
    # counter-clockwise from outside: each face's normal agrees with its vertices' normals
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    assert (np.einsum("ij,ij->i", np.cross(b - a, c - a), normals[faces].sum(axis=1)) > 0).all()
    assert len(faces) == 2 * robot_visuals.BODY_SLICES * (2 * robot_visuals.BODY_CAP_RINGS)  # 2 fans + quads


# ---------------------------------------------------------------- head cameras on worker threads
FAULTS = {
    "image_noise_std": 3.0,
    "depth_noise_std": 0.01,
    "motion_blur": True,
    "encoder_noise_std": 0.001,
    "camera_blackouts": [(0.1, 0.2)],
}


def rollout(steps=45, seed=3, **options):
    """Observations of a wiggling pair (the reset's first), every field copied."""
    e = cotransport_v1.parallel_env(map="paper_1", max_cycles=10**6, **options)
    obs, _ = e.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(0)
    for t in range(steps):
        action = NOMINAL + np.float32(0.05 * np.sin(0.1 * t)) + rng.normal(0, 0.01, 25).astype(np.float32)
        action[HEAD_YAW] = 0.8 * np.sin(0.2 * t)  # a turning head: motion blur
        obs, *_ = e.step({a: action for a in e.agents})
        out.append(obs)
    e.close()
    return out


@pytest.fixture(scope="module")
def synchronous():
    return rollout(faults=FAULTS)


@pytest.mark.parametrize(("latency", "threads"), [(1, 1), (0, 2), (2, 2), (6, 1)])
def test_frames_drawn_on_workers_are_the_synchronous_frames_delayed(synchronous, latency, threads):
    delayed = rollout(faults=FAULTS, camera_latency_ticks=latency, camera_threads=threads)
    fresh_sync = [t for t, o in enumerate(synchronous) if o["r1"]["frame_fresh"]]
    fresh = [t for t, o in enumerate(delayed) if o["r1"]["frame_fresh"]]
    # the frame at reset is not delayed (there is no earlier state); every later one by `latency`
    expected = [0] + [t + latency for t in fresh_sync[1:] if t + latency < len(synchronous)]
    assert fresh == expected
    black = 0
    for t, obs in enumerate(delayed):
        # the frame shown at t is the synchronous frame shown `latency` ticks earlier (held between)
        shown = max(s for s in fresh_sync if s + (latency if s else 0) <= t)
        for agent in obs:
            for key in ("joint_pos", "joint_vel", "odometry", "gyro"):  # the same noise stream
                assert np.array_equal(obs[agent][key], synchronous[t][agent][key]), (t, agent, key)
            for key in ("rgb", "depth"):
                assert np.array_equal(obs[agent][key], synchronous[shown][agent][key]), (t, agent, key)
        black += int(obs["r1"]["rgb"].max() == 0)
    assert black > 0  # the blackout window was delivered late too


def test_same_seed_same_actions_identical_with_a_camera_worker():
    a = rollout(steps=200, seed=11, faults=FAULTS, camera_latency_ticks=1)
    b = rollout(steps=200, seed=11, faults=FAULTS, camera_latency_ticks=1)
    for t, (oa, ob) in enumerate(zip(a, b, strict=True)):
        for agent in oa:
            for key in oa[agent]:
                assert np.array_equal(oa[agent][key], ob[agent][key]), (t, agent, key)


def head_camera_threads():
    return [t for t in threading.enumerate() if t.name.startswith("head-cameras")]


def test_reset_render_and_close_with_a_capture_in_flight():
    before = len(head_camera_threads())
    e = cotransport_v1.parallel_env(map="paper_1", camera_latency_ticks=3, max_cycles=10**6)
    reference = cotransport_v1.parallel_env(map="paper_1", max_cycles=10**6)
    first, _ = e.reset(seed=0)
    reference.reset(seed=0)
    assert first["r1"]["frame_fresh"] == 1  # the frame at reset is there at once
    for _ in range(7):  # the capture at tick 7 is now being drawn
        e.step({a: NOMINAL for a in e.agents})
        reference.step({a: NOMINAL for a in reference.agents})
    assert e._worker.busy and len(head_camera_threads()) == before + 1
    # render() reads the current state with the rig's own context: the worker changes nothing
    assert np.array_equal(
        e.render_camera("overview", 160, 120), reference.render_camera("overview", 160, 120)
    )
    obs, _ = e.reset(seed=0)  # drops the capture in flight
    assert not e._worker.busy
    for agent in obs:
        for key in obs[agent]:
            assert np.array_equal(obs[agent][key], first[agent][key]), (agent, key)
    for _ in range(7):
        e.step({a: NOMINAL for a in e.agents})
    assert e._worker.busy
    e.close()  # joins the worker with a capture in flight
    assert len(head_camera_threads()) == before
    e.close()  # twice is fine
    reference.close()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"camera_latency_ticks": 7}, "frame period"),
        ({"camera_latency_ticks": -1}, "integer >= 0"),
        ({"camera_latency_ticks": 1, "camera_threads": 0}, "camera_threads must be >= 1"),
        ({"camera_threads": 3}, "camera_threads must be None or an integer in"),
        ({"robots": 1, "camera_threads": 2}, "camera_threads must be None or an integer in"),
    ],
)
def test_camera_worker_options_are_checked(options, message):
    with pytest.raises(ConfigError, match=message):
        CotransportOptions.from_dict(options)


def test_depth_noise_never_gives_a_return_beyond_the_range():
    # A surface beyond depth_range has no return; noise on it must not pull it into the range.
    clean = cotransport_v1.parallel_env(map="paper_1", depth_range=(0.3, 1.0))
    noisy = cotransport_v1.parallel_env(
        map="paper_1", depth_range=(0.3, 1.0), faults={"depth_noise_std": 0.05}
    )
    truth, _ = clean.reset(seed=5)
    seen, _ = noisy.reset(seed=5)
    for agent in truth:
        beyond = truth[agent]["depth"] == 0.0
        assert beyond.mean() > 0.2  # much of the view lies beyond 1 m
        assert not (seen[agent]["depth"][beyond] > 0.0).any()
        returned = truth[agent]["depth"] > 0.0
        assert not np.array_equal(seen[agent]["depth"][returned], truth[agent]["depth"][returned])
    clean.close()
    noisy.close()
