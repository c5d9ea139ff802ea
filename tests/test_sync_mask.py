import numpy as np
import pytest

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.sync.mask import MJOBJ_GEOM, MaskBuilder, MaskOptions, robot_mask
from baseline.sync.visual_feedback import ReferencePlane, VisualFeedback, VisualFeedbackOptions


def _synthetic(rng):
    h, w = 120, 160
    img = rng.integers(0, 256, (h, w, 3)).astype(np.uint8)
    seg = np.full((h, w, 2), -1, np.int32)
    seg[30:90, 50:110] = (7, MJOBJ_GEOM)  # the robot: geom 7
    seg[10:20, 10:20] = (3, MJOBJ_GEOM)  # another geom (the floor, the table...)
    seg[100:110, 10:20] = (7, 1)  # id 7 but not a geom (a body, say): not the robot
    return img, seg


def test_mask_excludes_the_background():
    img, seg = _synthetic(np.random.default_rng(0))
    ref = MaskBuilder(MaskOptions(background_grey=128, edge_blur_px=3, erode_px=2)).build(img, seg, [7])
    expected = np.zeros(seg.shape[:2], bool)
    expected[30:90, 50:110] = True
    assert (ref.mask == expected).all()
    assert (ref.image[~ref.mask] == 128).all()  # background uniformly grey
    assert (ref.feature_mask[~ref.mask] == 0).all()
    inner = np.zeros_like(expected)
    inner[32:88, 52:108] = True
    assert (ref.feature_mask.astype(bool) == inner).all()  # eroded by 2 px
    # the blurred band: pixels next to the contour are blended towards grey
    assert np.abs(ref.image[60, 50].astype(int) - 128) < np.abs(img[60, 50].mean() - 128) + 1


def test_features_lie_on_the_robot_only():
    rng = np.random.default_rng(1)
    img, seg = _synthetic(rng)
    ref = MaskBuilder().build(img, seg, [7])
    K = np.array([[150.0, 0, 79.5], [0, 150.0, 59.5], [0, 0, 1]])
    opts = VisualFeedbackOptions(estimator="homography")
    vf = VisualFeedback(ref, K, ReferencePlane.fronto_parallel(1.0), np.eye(4), np.eye(4), opts)
    u, v = np.rint(vf.reference_points).astype(int).T
    assert ref.mask[v, u].all()
    assert vf.n_features > 20


def test_mask_from_mujoco_segmentation_rendering():
    import mujoco

    from envs.scene import SceneOptions, build_scene

    scene = build_scene(SceneOptions())
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    renderer = mujoco.Renderer(scene.model, 120, 160)  # headless EGL: part of the set-up
    renderer.update_scene(data, camera="r1/head_camera")
    rgb = renderer.render().copy()
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera="r1/head_camera")
    seg = renderer.render().copy()
    renderer.close()
    ref = MaskBuilder().build(rgb, seg, scene.robot_geoms[1])
    others = np.isin(seg[..., 0], np.concatenate([scene.robot_geoms[0], scene.table_geoms]))
    assert ref.mask.any() and not (ref.mask & others).any()
    assert (ref.image[~ref.mask] == 128).all()
    assert 0.01 < ref.mask.mean() < 0.5


def test_errors_name_the_problem():
    img, seg = _synthetic(np.random.default_rng(0))
    with pytest.raises(PerceptionInputError, match="empty"):
        MaskBuilder().build(img, seg, [42])
    with pytest.raises(PerceptionInputError, match="geom_ids is empty"):
        robot_mask(seg, [])
    with pytest.raises(PerceptionInputError, match="sizes differ"):
        MaskBuilder().build(img[:10], seg, [7])
    with pytest.raises(PerceptionConfigError, match="background_grey"):
        MaskOptions(background_grey=300)
