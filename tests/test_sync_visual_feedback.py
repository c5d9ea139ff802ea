import numpy as np
import pytest

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError, PerceptionStateError
from baseline.perception.transforms import invert, make_transform, rot_z
from baseline.sync.mask import MaskBuilder, MaskOptions, ReferenceMask
from baseline.sync.visual_feedback import (
    HomographyDecomposer,
    ReferencePlane,
    VisualFeedback,
    VisualFeedbackOptions,
)

W, H = 320, 240
K = np.array([[290.0, 0.0, 160.0], [0.0, 290.0, 120.0], [0.0, 0.0, 1.0]])
TEXEL = 0.002  # plane metres per texture pixel
D = 0.9


def _texture(rng, size=300):
    import cv2

    tex = rng.integers(0, 256, (size // 6, size // 6)).astype(np.uint8)
    tex = cv2.resize(tex, (size, size), interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(tex, (3, 3), 0)


def _render(tex, T_cam_plane):
    """Image of the textured plane (texture centred on the plane origin) seen at T_cam_plane."""
    import cv2

    n = tex.shape[0]
    S = np.array([[TEXEL, 0, -TEXEL * n / 2], [0, TEXEL, -TEXEL * n / 2], [0, 0, 1]])
    Hm = K @ np.column_stack([T_cam_plane[:3, 0], T_cam_plane[:3, 1], T_cam_plane[:3, 3]]) @ S
    img = cv2.warpPerspective(tex, Hm, (W, H), flags=cv2.INTER_LINEAR, borderValue=128)
    mask = cv2.warpPerspective(np.ones_like(tex), Hm, (W, H), flags=cv2.INTER_NEAREST) > 0
    return img, mask


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


@pytest.fixture(scope="module")
def setup():
    rng = np.random.default_rng(3)
    tex = _texture(rng)
    T0 = make_transform(np.eye(3), np.array([0.0, 0.0, D]))
    img0, mask0 = _render(tex, T0)
    ref = MaskBuilder(MaskOptions(edge_blur_px=0, erode_px=2)).build(img0, mask0.astype(int), [1])
    return tex, T0, ref


HOMOGRAPHY = VisualFeedbackOptions(estimator="homography")  # the paper's Eqs. 11-15


def _vf(ref, **kw):
    # camera in observer = identity rotation convention irrelevant here: use identity frames
    kw.setdefault("estimator", "homography")
    return VisualFeedback(
        ref, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4), VisualFeedbackOptions(**kw)
    )


def test_decomposition_of_exact_homography():
    R = _rot_y(0.2) @ rot_z(0.1)
    t = np.array([0.05, -0.02, 1.1])
    Hm = 3.7 * K @ np.column_stack([R[:, 0], R[:, 1], t])
    T, S, ok = HomographyDecomposer(K).decompose(Hm)
    assert ok
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], t, atol=1e-9)
    np.testing.assert_allclose(S, 1.0, atol=1e-9)


def test_singular_value_check_rejects_a_non_rotation():
    A = np.column_stack([[1.0, 0, 0], [0, 0.6, 0], [0, 0, 1.0]])
    _, S, ok = HomographyDecomposer(K).decompose(K @ A)
    assert not ok and np.max(np.abs(S - 1)) > 0.1


@pytest.mark.parametrize(
    "R, t",
    [
        (np.eye(3), np.array([0.03, 0.0, 0.0])),
        (np.eye(3), np.array([0.0, 0.02, -0.05])),
        (_rot_y(0.17), np.array([0.0, 0.0, 0.0])),
        (rot_z(0.05) @ _rot_y(-0.1), np.array([-0.02, 0.01, 0.04])),
    ],
)
def test_known_homography_recovers_the_motion(setup, R, t):
    tex, T0, ref = setup
    M = T0 @ make_transform(R, t) @ invert(T0)  # motion about the plane's centre, camera frame
    img, _ = _render(tex, M @ T0)
    vf = _vf(ref)
    res = None
    for _ in range(3):  # tracking starts from the reference, converges from the last detection
        res = vf.update(img)
    assert res.valid, res.reason
    np.testing.assert_allclose(res.camera_motion[:3, 3], M[:3, 3], atol=3e-3)
    np.testing.assert_allclose(res.camera_motion[:3, :3], R, atol=1e-2)
    assert res.n_features >= 20
    assert res.unmatched_ratio < 0.2


def test_identity_gives_zero_velocity_and_halves_sum_to_the_relative_one(setup):
    tex, T0, ref = setup
    img, _ = _render(tex, T0)
    res = _vf(ref).update(img)
    assert res.valid
    assert np.allclose(res.displacement, 0.0, atol=1e-3)
    # facing robots: observed 0.96 m ahead, turned by pi; observed moved 2 cm towards the observer
    N = make_transform(rot_z(np.pi), np.array([0.96, 0, 0]))
    C = make_transform(np.array([[0, 0, 1.0], [-1, 0, 0], [0, -1, 0]]), np.array([0.05, 0, 0.3]))
    vf = VisualFeedback(
        ref,
        K,
        ReferencePlane.fronto_parallel(D),
        C,
        N,
        VisualFeedbackOptions(estimator="homography", gain=1.0, max_linear_speed=1.0),
    )
    M = make_transform(np.eye(3), np.array([0.0, 0.0, -0.02]))  # closer to the camera
    img2, _ = _render(tex, M @ T0)
    for _ in range(3):
        res = vf.update(img2)
    assert res.valid
    assert res.displacement.x == pytest.approx(0.02, abs=2e-3)
    assert res.velocity_observed.vx == pytest.approx(-0.01, abs=1e-3)  # backs off
    assert res.velocity_observer.vx == pytest.approx(-0.01, abs=1e-3)  # backs off too


def test_unseen_robot_is_invalid_and_resets(setup):
    _, _, ref = setup
    vf = _vf(ref)
    res = vf.update(np.full((H, W), 128, np.uint8))
    assert not res.valid and res.reason
    assert res.velocity_observer == (0.0, 0.0, 0.0)


def test_errors_name_the_problem(setup):
    _, _, ref = setup
    with pytest.raises(PerceptionConfigError, match="quality_level"):
        VisualFeedbackOptions(quality_level=1.5)
    with pytest.raises(PerceptionConfigError, match="method"):
        VisualFeedbackOptions(method="svd")
    flat = ReferenceMask(
        np.full((H, W), 128, np.uint8), np.ones((H, W), bool), np.full((H, W), 255, np.uint8)
    )
    with pytest.raises(PerceptionStateError, match="GFTT features"):
        VisualFeedback(flat, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4), HOMOGRAPHY)


def test_fitted_plane_matches_fronto_parallel():
    pts = np.column_stack([np.random.default_rng(0).uniform(-0.2, 0.2, (50, 2)), np.full(50, D)])
    plane = ReferencePlane.fitted(pts)
    np.testing.assert_allclose(plane.plane_in_camera[:3, :3], np.eye(3), atol=1e-9)
    assert invert(plane.plane_in_camera)[2, 3] == pytest.approx(-D)


def test_scene_rendering_recovers_a_displacement_of_the_observed_robot():
    import benchmarks.visual_feedback as bench

    rig = bench.build_rig()  # headless EGL rendering is part of the set-up
    try:
        rng = np.random.default_rng(0)
        case = bench.run_case(rig, "idle", "y", 0.1, 5, rng)
    finally:
        rig.views.close()
    assert case["pnp"]["valid_pct"] == 100
    assert case["pnp"]["error"] < 0.005
    # the paper's planar model: the forearm and face details lie off the torso's plane
    assert case["homography"]["error"] < 0.02


def test_head_rotation_from_kinematics_is_not_a_displacement(setup):
    tex, T0, ref = setup
    Rc = _rot_y(0.04) @ np.array([[1, 0, 0], [0, np.cos(0.05), -np.sin(0.05)],
                                  [0, np.sin(0.05), np.cos(0.05)]])  # fmt: skip
    C0 = make_transform(np.array([[0, 0, 1.0], [-1, 0, 0], [0, -1, 0]]), np.array([0.05, 0, 0.3]))
    C_now = C0 @ make_transform(Rc, np.zeros(3))  # the camera turned in the chest frame
    img, _ = _render(tex, make_transform(Rc.T, np.zeros(3)) @ T0)
    N = make_transform(rot_z(np.pi), np.array([0.96, 0, 0]))
    vf = VisualFeedback(ref, K, ReferencePlane.fronto_parallel(D), C0, N, HOMOGRAPHY)
    for _ in range(3):
        res = vf.update(img, C_now)
    assert res.valid
    np.testing.assert_allclose(res.displacement, 0.0, atol=3e-3)
    vf.reset()
    for _ in range(3):
        res = vf.update(img)  # without the kinematics the head turn looks like a motion
    assert not res.valid or np.abs(res.displacement).max() > 0.02


def test_reacquisition_after_a_loss_finds_a_large_jump(setup):
    tex, T0, ref = setup
    M = make_transform(np.eye(3), np.array([0.1, 0.0, 0.0]))  # ~32 px sideways at once
    img, _ = _render(tex, M @ T0)
    blank = np.full((H, W), 128, np.uint8)
    for margin in (60, 0):
        # a one-level pyramid alone cannot reach 32 px
        vf = _vf(ref, reacquire_margin_px=margin, reset_to_prediction=False, lk_levels=1)
        assert not vf.update(blank).valid  # lost
        res = [vf.update(img) for _ in range(3)][-1]
        right = res.valid and abs(res.camera_motion[0, 3] - 0.1) < 3e-3
        assert right == (margin > 0), res.reason


@pytest.mark.parametrize("R, t", [(np.eye(3), np.array([0.03, -0.01, -0.04])), (_rot_y(0.17), np.zeros(3))])
def test_pnp_with_the_reference_depth_recovers_the_motion(setup, R, t):
    tex, T0, ref = setup
    depth = np.full((H, W), D, np.float32)  # the plane is fronto-parallel at D
    vf = VisualFeedback(ref, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4),
                        VisualFeedbackOptions(), depth)  # fmt: skip
    assert vf.options.estimator == "pnp"
    M = T0 @ make_transform(R, t) @ invert(T0)
    img, _ = _render(tex, M @ T0)
    for _ in range(3):
        res = vf.update(img)
    assert res.valid, res.reason
    np.testing.assert_allclose(res.camera_motion[:3, 3], M[:3, 3], atol=3e-3)
    np.testing.assert_allclose(res.camera_motion[:3, :3], R, atol=1e-2)
    with pytest.raises(PerceptionInputError, match="reference depth"):
        VisualFeedback(ref, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4))


@pytest.mark.parametrize("warp_model", ["depth", "homography"])
def test_tracking_from_the_warped_reference_converges_on_a_turned_plane(setup, warp_model):
    tex, T0, ref = setup
    depth = np.full((H, W), D, np.float32)
    opts = VisualFeedbackOptions(warp_model=warp_model, warp_max_rms_px=None)
    vf = VisualFeedback(ref, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4), opts, depth)
    M = T0 @ make_transform(_rot_y(0.17), np.array([0.02, 0.0, 0.03])) @ invert(T0)
    img, _ = _render(tex, M @ T0)
    first = vf.update(img)  # from the reference itself, full pyramid
    assert first.valid, first.reason
    assert vf._warp is not None and (vf._warp.points_pose is not None) == (warp_model == "depth")
    for _ in range(4):
        res = vf.update(img)  # from the reference warped to the last estimate, one level
    assert res.valid, res.reason
    np.testing.assert_allclose(res.camera_motion[:3, 3], M[:3, 3], atol=1.5e-3)
    np.testing.assert_allclose(res.camera_motion[:3, :3], M[:3, :3], atol=5e-3)
    vf.update(np.full((H, W), 128, np.uint8))  # lost: the next frame starts from the reference
    assert vf._warp is None
    # a pose that does not explain the tracked points well enough is not warped to
    strict = VisualFeedbackOptions(warp_model=warp_model, warp_max_rms_px=1e-6)
    vf = VisualFeedback(ref, K, ReferencePlane.fronto_parallel(D), np.eye(4), np.eye(4), strict, depth)
    assert vf.update(img).valid and vf._warp is None


def test_warp_options_are_checked():
    with pytest.raises(PerceptionConfigError, match="warp_model"):
        VisualFeedbackOptions(warp_model="mesh")
    with pytest.raises(PerceptionConfigError, match="lk_levels_warped"):
        VisualFeedbackOptions(lk_levels_warped=-1)
    with pytest.raises(PerceptionConfigError, match="warp_max_rms_px"):
        VisualFeedbackOptions(warp_max_rms_px=0.0)
    with pytest.raises(PerceptionConfigError, match="warp_passes"):
        VisualFeedbackOptions(warp_passes=0)
