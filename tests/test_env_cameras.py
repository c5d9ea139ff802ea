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
    # every box is in its link's mesh: 24 vertices each (4 per face, the face's normal)
    mark_meshes = [m for m in range(model.nmesh) if "_marks" in model.mesh(m).name]
    assert sum(int(model.mesh_vertnum[m]) for m in mark_meshes) == 24 * len(boxes)


def test_limbs_and_feet_are_drawn_as_meshes_over_hidden_collision_primitives(env):
    model = env.model
    for prefix in ("r1/", "r2/"):
        for link in ("LThigh", "RTibia", "LBicep", "RForeArm", "l_wrist", "r_ankle"):
            collision, visual = model.geom(f"{prefix}{link}_geom"), model.geom(f"{prefix}{link}_visual")
            assert collision.contype[0] and collision.group[0] == robot.COLLISION_GROUP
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
    verts, normals, faces = robot._capsule_mesh(p0, p1, r)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    t = np.clip((verts - p0) @ axis, 0.0, np.linalg.norm(p1 - p0))
    closest = p0 + t[:, None] * axis
    assert np.allclose(np.linalg.norm(verts - closest, axis=1), r)  # on the capsule's surface
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.allclose((verts - closest) / r, normals)  # smooth normals, outward
    # counter-clockwise from outside: each face's normal agrees with its vertices' normals
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    assert (np.einsum("ij,ij->i", np.cross(b - a, c - a), normals[faces].sum(axis=1)) > 0).all()
    assert len(faces) == 2 * robot.BODY_SLICES * (2 * robot.BODY_CAP_RINGS)  # 2 fans + quads
