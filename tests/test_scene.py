"""The scene: standing in full dynamics, rendering, bad input."""

import mujoco
import numpy as np
import pytest

from envs import geometry as geo
from envs.errors import ConfigError, SceneError
from envs.scene import Box, Cylinder, SceneOptions, build_scene
from envs.scene_welds import weld_residuals


@pytest.fixture(scope="module")
def pair():
    return build_scene(SceneOptions(obstacles=(Box(2.5, 0.8, 0.3, 0.3, 0.4), Cylinder(2.5, -0.8, 0.15, 0.5))))


def test_welds_hold_exactly_at_reset(pair):
    data = mujoco.MjData(pair.model)
    pair.reset(data)
    assert weld_residuals(pair, data).max() < 1e-9
    assert len(pair.weld_ids) == 4


def test_standing_pair_holds_the_table_for_10_s(pair):
    model = pair.model
    data = mujoco.MjData(model)
    pair.reset(data)
    table = model.body("table").id
    z0 = data.xpos[table][2]
    torso = [model.body(p + "torso").id for p in pair.prefixes]
    worst_weld = 0.0
    for _ in range(int(10.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        worst_weld = max(worst_weld, weld_residuals(pair, data).max())
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert abs(data.xpos[table][2] - z0) < 0.005
    assert worst_weld < 0.002
    for b in torso:
        assert data.xpos[b][2] > 0.28  # no fall: the torso stays at standing height
        assert data.xmat[b][8] > np.cos(np.radians(10))  # upright within 10 degrees


def test_each_head_camera_sees_the_other_robot_and_depth_is_metric(pair):
    model = pair.model
    data = mujoco.MjData(model)
    pair.reset(data)
    renderer = mujoco.Renderer(model, 240, 320)
    try:
        for me, other in ((0, 1), (1, 0)):
            cam = pair.prefixes[me] + "head_camera"
            renderer.enable_segmentation_rendering()
            renderer.update_scene(data, camera=cam)
            seg = renderer.render()
            renderer.disable_segmentation_rendering()
            is_other = (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(
                seg[..., 0], pair.robot_geoms[other]
            )
            assert is_other.mean() >= 0.05
            renderer.enable_depth_rendering()
            renderer.update_scene(data, camera=cam)
            depth = renderer.render()
            renderer.disable_depth_rendering()
            # The depth of the pixel through the optical axis equals the ray-cast distance.
            cam_id = model.camera(cam).id
            origin = data.cam_xpos[cam_id]
            axis = -data.cam_xmat[cam_id].reshape(3, 3)[:, 2]
            geomid = np.array([-1], dtype=np.int32)
            head = model.body(pair.prefixes[me] + "Head").id
            dist = mujoco.mj_ray(model, data, origin, axis, None, 1, head, geomid)
            # The centre of a 320 x 240 image lies between pixels: average the four around it.
            centre = depth[119:121, 159:161].mean()
            assert dist > 0.5
            assert centre == pytest.approx(dist, abs=0.01)
    finally:
        renderer.close()


def test_single_robot_scene_has_no_table():
    scene = build_scene(SceneOptions(robots=1, table=False))
    assert scene.model.nu == 25 and scene.table_qpos == -1 and scene.weld_ids == ()


def test_plain_floor_option_builds():
    scene = build_scene(SceneOptions(floor="plain", obstacles=(Box(1.0, 0.8, 0.3, 0.2, 0.4),)))
    assert scene.model.ntex == 0  # a plain room: floor, walls and obstacles without texture


def test_unknown_scene_option_is_named():
    with pytest.raises(ConfigError, match="florr") as info:
        SceneOptions.from_dict({"florr": "plain"})
    assert "floor" in str(info.value)  # the message lists the valid options


def test_obstacle_outside_the_room_is_named():
    with pytest.raises(SceneError, match="obstacle 1"):
        SceneOptions(obstacles=(Box(1.0, 0.0, 0.2, 0.2, 0.3), Box(9.0, 0.0, 0.2, 0.2, 0.3)))


def test_bad_floor_and_table_without_pair_are_rejected():
    with pytest.raises(SceneError, match="floor"):
        SceneOptions(floor="carpet")
    with pytest.raises(SceneError, match="robots=2"):
        SceneOptions(robots=1, table=True)


def test_table_dimensions_follow_the_geometry(pair):
    model = pair.model
    top = model.geom("table_top")
    assert 2 * top.size[0] == pytest.approx(geo.TABLE_TOP_LENGTH)
    assert 2 * top.size[1] == pytest.approx(geo.TABLE_TOP_WIDTH)
    leg = model.geom("table_leg0")
    assert 2 * leg.size[1] == pytest.approx(geo.TABLE_LEG_LENGTH)
    assert 2 * leg.size[0] == pytest.approx(0.04)
    table = model.body("table").id
    assert model.body_subtreemass[table] == pytest.approx(geo.TABLE_DEFAULT_MASS)
    data = mujoco.MjData(model)
    pair.reset(data)
    leg_bottom = data.geom_xpos[model.geom("table_leg0").id][2] - leg.size[1]
    assert leg_bottom > 0.03  # the legs do not reach the ground


def test_camera_intrinsics_project_a_world_point_onto_its_rendered_pixel(pair):
    from envs.robot import CAMERA_CV_FROM_SITE, camera_intrinsics

    model = pair.model
    data = mujoco.MjData(model)
    pair.reset(data)
    renderer = mujoco.Renderer(model, 240, 320)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera="r1/head_camera")
    seg = renderer.render()[..., 0]
    renderer.close()
    # Project robot 2's head centre (a sphere geom) with K and the camera site's pose.
    site = model.site("r1/head_camera").id
    R = data.site_xmat[site].reshape(3, 3) @ CAMERA_CV_FROM_SITE
    head = model.geom("r2/Head_geom").id
    p = R.T @ (data.geom_xpos[head] - data.site_xpos[site])
    uvw = camera_intrinsics() @ p
    u, v = (uvw[:2] / uvw[2]).round().astype(int)
    head_body = model.geom_bodyid[head]
    assert model.geom_bodyid[seg[v, u]] == head_body  # the head sphere or its face strip


def _face_normals(verts, faces):
    a, b, c = (verts[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("half", [(0.2, 0.15, 0.25), (2.55, 0.05, 0.25)])
def test_textured_box_mesh_is_the_box_with_world_unit_texture(half):
    from envs.scene_xml import CLUTTER_TEXTURE_SIZE, _textured_box_mesh

    verts, normals, uvs, faces = _textured_box_mesh(half)
    assert np.allclose(np.abs(verts), half)  # every vertex is a corner
    # Faces wind counter-clockwise seen from outside: their normals are the vertex normals.
    assert np.allclose(_face_normals(verts, faces), normals[faces[:, 0]])
    assert np.allclose((verts * normals).sum(1), (np.abs(normals) @ np.asarray(half)))
    # Each face's texture spans its two edges in units of CLUTTER_TEXTURE_SIZE (no stretching).
    for f in range(6):
        idx = np.arange(4 * f, 4 * f + 4)
        axis = int(np.argmax(np.abs(normals[idx[0]])))
        edges = sorted(2 * h for a, h in enumerate(half) if a != axis)
        spans = sorted(np.ptp(uvs[idx], axis=0) * CLUTTER_TEXTURE_SIZE)
        assert np.allclose(spans, edges)


def test_textured_cylinder_mesh_has_its_radius_height_and_outward_faces():
    from envs.scene_xml import CLUTTER_TEXTURE_SIZE, _textured_cylinder_mesh

    r, hh = 0.12, 0.2
    verts, normals, uvs, faces = _textured_cylinder_mesh(r, hh, slices=24)
    radial = np.hypot(verts[:, 0], verts[:, 1])
    side = np.abs(normals[:, 2]) < 0.5
    assert np.allclose(radial[side], r) and np.allclose(np.abs(verts[:, 2]), hh)
    fn = _face_normals(verts, faces)
    centroid = verts[faces].mean(1)
    assert np.all((fn * centroid).sum(1) > 0)  # every face looks away from the axis' centre
    # The side's texture runs the circumference in world units.
    assert np.isclose(np.ptp(uvs[side, 0]) * CLUTTER_TEXTURE_SIZE, 2 * np.pi * r)


def test_textured_room_draws_walls_and_obstacles_as_meshes_over_hidden_colliders():
    import mujoco

    from envs.robot_mjcf import COLLISION_GROUP

    obstacles = (Box(1.0, 0.8, 0.3, 0.2, 0.4, 0.3), Cylinder(1.5, -0.8, 0.1, 0.4))
    for floor, meshes in (("textured", True), ("plain", False)):
        scene = build_scene(SceneOptions(floor=floor, obstacles=obstacles))
        m = scene.model
        solid = [*scene.obstacle_geoms, *scene.wall_geoms]
        assert len(solid) == 6
        for g in solid:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
            visual = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"visual_{name}")
            assert (visual >= 0) == meshes
            assert (m.geom_group[g] == COLLISION_GROUP) == meshes  # hidden only under a mesh
            if meshes:
                assert m.geom_type[visual] == mujoco.mjtGeom.mjGEOM_MESH
                assert m.geom_contype[visual] == 0 and m.geom_conaffinity[visual] == 0
                assert m.geom_bodyid[visual] == m.geom_bodyid[g]
                assert m.mat_texid[m.geom_matid[visual]].max() >= 0
                d = mujoco.MjData(m)
                mujoco.mj_forward(m, d)
                assert np.allclose(d.geom_xpos[visual], d.geom_xpos[g], atol=1e-6)
        assert (m.ntex > 0) == meshes
