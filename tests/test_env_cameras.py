"""Head-camera rendering: what the speed-ups of ``CameraRig.render_rgbd`` must not change."""

import mujoco
import numpy as np
import pytest

from envs import cotransport_v0, robot
from envs.robot import ACTUATED_JOINT_NAMES, nominal_posture

NOMINAL = np.delete(nominal_posture(), 8).astype(np.float32)  # RHipYawPitch is not actuated
HEAD_YAW = ACTUATED_JOINT_NAMES.index("HeadYaw")
HEAD_PITCH = ACTUATED_JOINT_NAMES.index("HeadPitch")


@pytest.fixture(scope="module")
def env():
    e = cotransport_v0.parallel_env(map="paper_1", cameras=True, max_cycles=10**6)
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
    marks = robot.link_marks()
    boxes = [b for groups in marks.values() for _, bs in groups for b in bs]
    details = sum(len(v) for v in robot._printed_details().values())
    strips = sum(len(v) for v in robot._STRIPS.values())
    assert len(boxes) == details + strips + 1  # + the camera housing
    assert {rgba for groups in marks.values() for rgba, _ in groups} == {
        robot.MARK_BLACK,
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
    # every box is in its mesh: 24 vertices each (4 per face, the face's normal)
    assert model.nmeshvert == 24 * len(boxes)
