import numpy as np
import pytest

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.fusion import FusionOptions, OdometryFusion
from baseline.perception.synthetic import K, camera_pose, floor_texture, render_floor
from baseline.perception.transforms import (
    compose2d,
    invert,
    make_transform,
    rot_z,
    transform_from_pose2d,
)
from baseline.perception.visual_odometry import (
    VisualOdometry,
    VisualOdometryOptions,
    VisualOdometryResult,
)
from envs.se2 import wrap_angle

# OpenCV camera in the chest frame: 5 cm ahead, 0.3 m up, looking forward and 0.6 rad down
CAM_IN_CHEST = invert(transform_from_pose2d((0, 0, 0))) @ camera_pose(0.05, 0.0, 0.0, 0.3, 0.6)


def _path(n=60, step=0.015, turn=0.01):
    poses = [(0.0, 0.0, 0.0)]
    for _ in range(n - 1):
        poses.append(compose2d(poses[-1], (step, 0.0, turn)))
    return poses


def _camera(p):
    return transform_from_pose2d(p) @ CAM_IN_CHEST


@pytest.fixture(scope="module")
def textured():
    return floor_texture(np.random.default_rng(1))


def test_vo_on_textured_floor_follows_the_path(textured):
    vo = VisualOdometry(K)
    path = _path()
    res = None
    for p in path:
        img, depth = render_floor(textured, _camera(p))
        res = vo.update(img, depth)
        assert res.valid, res.reason
    assert res.segment == 0
    # the VO frame is the first camera frame
    truth = invert(_camera(path[0])) @ _camera(path[-1])
    assert np.linalg.norm(res.pose[:3, 3] - truth[:3, 3]) < 0.02  # < 2 % of ~0.9 m
    assert np.abs(res.pose[:3, :3] - truth[:3, :3]).max() < 0.02


def test_kept_landmarks_hold_the_pose_over_a_back_and_forth_walk(textured):
    # Four trips 12 cm forward (turning 60 mrad) and back, with a new keyframe on every frame
    # (keyframe_inliers above what a frame tracks): re-lifting every point at each keyframe's
    # estimated pose lets the errors add up; points kept at their first 3-D positions do not.
    xs = np.concatenate([np.linspace(0, 0.12, 9), np.linspace(0.12, 0, 9)[1:]])
    path = [(x, 0.0, 0.5 * x) for _ in range(4) for x in xs]
    frames = [render_floor(textured, _camera(p)) for p in path]
    truth = invert(_camera(path[0])) @ _camera(path[-1])
    errors, keyframes = {}, {}
    for keep in (False, True):
        vo = VisualOdometry(K, VisualOdometryOptions(keyframe_inliers=450, keep_landmarks=keep))
        results = [vo.update(*f) for f in frames]
        assert all(r.valid for r in results)
        keyframes[keep] = sum(r.keyframe for r in results)
        errors[keep] = np.linalg.norm(results[-1].pose[:3, 3] - truth[:3, 3])
    assert keyframes[False] == len(frames)
    assert errors[True] < 0.6 * errors[False] and errors[True] < 0.0025, errors


def test_the_forward_backward_check_drops_tracks_lost_in_an_occluded_patch(textured):
    # The camera moves 1 cm while a patch of the view turns to noise: Lucas-Kanade still reports
    # some points in the patch as tracked (PnP RANSAC rejects them later); tracked back to the
    # previous frame they do not come home, and the check drops them before PnP.
    img0, depth0 = render_floor(textured, _camera((0.0, 0.0, 0.0)))
    img1, depth1 = render_floor(textured, _camera((0.01, 0.0, 0.0)))
    img1 = img1.copy()
    patch = img1[60:180, 80:240]
    img1[60:180, 80:240] = np.random.default_rng(3).integers(0, 255, patch.shape, dtype=np.uint8)
    results = {}
    for check in (None, 1.0):
        vo = VisualOdometry(K, VisualOdometryOptions(lk_backward_px=check))
        vo.update(img0, depth0)
        results[check] = vo.update(img1, depth1)
        assert results[check].valid
    plain, checked = results[None], results[1.0]
    assert plain.n_inliers < plain.n_tracked  # outliers reached PnP without the check
    assert checked.n_tracked < plain.n_tracked and checked.n_inliers == checked.n_tracked
    truth = invert(_camera((0.0, 0.0, 0.0))) @ _camera((0.01, 0.0, 0.0))
    assert np.linalg.norm(checked.pose[:3, 3] - truth[:3, 3]) < 0.002
    with pytest.raises(PerceptionConfigError, match="lk_backward_px"):
        VisualOdometryOptions(lk_backward_px=0.0)


def _wall_view(rng, n=80, noise_px=0.0):
    """Points on a wall 2-2.4 m ahead seen from a keyframe and a frame moved 4 cm sideways
    and turned 20 mrad: the exact planar depth of the current view, the points in the keyframe
    and their (noisy) pixels in the current view."""
    import cv2

    T_cam_kf = make_transform(cv2.Rodrigues(np.array([0.004, 0.02, -0.003]))[0], np.array([0.04, 0.01, 0.03]))
    normal, offset = np.array([0.2, 0.0, 1.0]), 2.2  # the wall in the current view: n . P = d
    K_inv = np.linalg.inv(K)
    u, v = np.meshgrid(np.arange(320.0), np.arange(240.0))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ K_inv.T
    depth = (offset / (rays @ normal)).astype(np.float32)  # planar depth: P = ray * z, ray_z = 1
    pixels = np.column_stack([rng.uniform(10, 309, n), rng.uniform(10, 229, n)])
    point_rays = np.column_stack([pixels, np.ones(n)]) @ K_inv.T
    current = point_rays * (offset / (point_rays @ normal))[:, None]
    kf_points = (current - T_cam_kf[:3, 3]) @ T_cam_kf[:3, :3]
    return T_cam_kf, kf_points, pixels + rng.normal(0.0, noise_px, pixels.shape), depth


def test_the_depth_refinement_recovers_the_pose_and_tells_a_turn_from_a_sideways_step():
    import cv2

    vo = VisualOdometry(K, VisualOdometryOptions(depth_weight=3.0))
    # exact pixels and depth: converges from 5 cm and 30 mrad off to the pose itself
    T, points, pixels, depth = _wall_view(np.random.default_rng(0))
    start = make_transform(cv2.Rodrigues(np.array([0.0, 0.03, 0.0]))[0], np.array([0.05, 0.0, 0.0])) @ T
    assert np.abs(vo._refine_with_depth(start, points, pixels, depth) - T).max() < 1e-6
    # half-pixel noise: PnP alone mistakes part of the sideways step for a turn (points at one
    # depth slide alike under both); the measured depths tell them apart
    yaw_err = {"pnp": [], "depth": []}
    for seed in range(12):
        T, points, pixels, depth = _wall_view(np.random.default_rng(seed), noise_px=0.5)
        _, rvec, tvec = cv2.solvePnP(points, pixels, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        pnp = make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
        refined = vo._refine_with_depth(pnp, points, pixels, depth)
        for name, est in (("pnp", pnp), ("depth", refined)):
            err = cv2.Rodrigues(est[:3, :3] @ T[:3, :3].T)[0].reshape(3)
            yaw_err[name].append(abs(err[1]))  # about the camera's vertical (y down)
    assert np.mean(yaw_err["depth"]) < 0.3 * np.mean(yaw_err["pnp"])
    with pytest.raises(PerceptionConfigError, match="depth_weight"):
        VisualOdometryOptions(depth_weight=0.0)


def test_vo_fails_honestly_on_plain_floor_and_fast_motion(textured):
    plain = floor_texture(np.random.default_rng(1), plain=True)
    vo = VisualOdometry(K)
    for p in _path(5):
        res = vo.update(*render_floor(plain, _camera(p)))
        assert not res.valid and "features" in res.reason
    vo = VisualOdometry(K, VisualOdometryOptions(max_step_translation=0.05))
    assert vo.update(*render_floor(textured, _camera((0, 0, 0)))).valid
    res = vo.update(*render_floor(textured, _camera((0.07, 0.0, 0.0))))
    assert not res.valid
    res = vo.update(*render_floor(textured, _camera((0.08, 0.0, 0.0))))
    assert res.valid and res.segment == 1  # a new segment, in a new frame


def test_vo_validates_inputs():
    with pytest.raises(PerceptionConfigError, match="min_depth"):
        VisualOdometryOptions(min_depth=2.0, max_depth=1.0)
    vo = VisualOdometry(K)
    with pytest.raises(PerceptionInputError, match="sizes differ"):
        vo.update(np.zeros((240, 320), np.uint8), np.zeros((10, 10), np.float32))


def _vo_result(truth_cam, segment_frame, segment, valid=True):
    return VisualOdometryResult(valid, invert(segment_frame) @ truth_cam, segment, 100, 100, False, "")


def _drifting_encoder(path, scale=1.05, yaw_rate=0.004):
    enc = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = compose2d((-a[0], -a[1], 0), b)
        c, s = np.cos(-a[2]), np.sin(-a[2])
        local = (scale * (c * d[0] - s * d[1]), scale * (s * d[0] + c * d[1]), b[2] - a[2])
        enc.append(compose2d(enc[-1], (local[0], local[1], local[2] + yaw_rate)))
    return enc


def _assert_pose_close(a, b, tol=1e-9):
    assert abs(a[0] - b[0]) < tol and abs(a[1] - b[1]) < tol
    assert abs(wrap_angle(a[2] - b[2])) < tol


def test_fusion_of_noise_free_inputs_reproduces_ground_truth():
    path = _path(80)
    start = (1.0, -0.5, 0.3)
    truth = [compose2d(start, p) for p in path]
    enc = _drifting_encoder(path)  # encoder frame: starts at its own origin, drifts
    vo_frame = transform_from_pose2d(truth[0]) @ CAM_IN_CHEST @ make_transform(rot_z(0.7), [0.3, 0, 0])
    fusion = OdometryFusion(start)
    for t, e in zip(truth, enc, strict=True):
        out = fusion.update(e, _vo_result(_camera(t), vo_frame, 0), CAM_IN_CHEST)
        assert out.visual
        _assert_pose_close(out.pose, t)
    # exact encoder, visual lost most of the time: still the ground truth
    fusion = OdometryFusion(start)
    for k, (t, p) in enumerate(zip(truth, path, strict=True)):
        lost = 10 <= k < 40 or k >= 60
        seg = 0 if k < 10 else 1
        frame = vo_frame if seg == 0 else make_transform(rot_z(-1.0), [5.0, 2.0, 0.1])
        out = fusion.update(p, _vo_result(_camera(t), frame, seg, valid=not lost), CAM_IN_CHEST)
        _assert_pose_close(out.pose, t)
        assert out.reanchored == (k in (0, 40))


def test_fusion_is_continuous_over_a_loss_and_reanchors():
    path = _path(90)
    enc = _drifting_encoder(path)
    vo_frame = transform_from_pose2d(path[0]) @ CAM_IN_CHEST
    fusion = OdometryFusion(path[0])
    poses, corrections = [], []
    for k, (t, e) in enumerate(zip(path, enc, strict=True)):
        valid = not 30 <= k < 60
        seg = 0 if k < 30 else 1
        frame = vo_frame if seg == 0 else make_transform(rot_z(2.0), [-3.0, 1.0, 0.2])
        out = fusion.update(e, _vo_result(_camera(t), frame, seg, valid), CAM_IN_CHEST)
        poses.append(np.array(out.pose))
        corrections.append(out.correction)
        if k < 30:
            _assert_pose_close(out.pose, t)
        elif k < 60:  # Eq. 7, second case: last correction applied to the encoder
            _assert_pose_close(out.pose, compose2d(corrections[29], e))
    steps = np.linalg.norm(np.diff(np.array(poses)[:, :2], axis=0), axis=1)
    assert steps.max() < 0.02  # each step ~1.5 cm (encoder scale 1.05): no jump at 30 or 60
    # after recovery the fused pose moves with the visual odometry exactly: the offset between
    # fused and truth is frozen at its value at the re-anchoring
    err60 = poses[60] - np.array(path[60])
    err89 = poses[89] - np.array(path[89])
    assert abs(wrap_angle(err60[2] - err89[2])) < 1e-9


def test_fusion_without_vision_is_rebased_encoder():
    enc = _drifting_encoder(_path(10))
    fusion = OdometryFusion((1.0, 2.0, 0.5), FusionOptions(use_visual=False))
    for e in enc:
        out = fusion.update(e, None, CAM_IN_CHEST)
    _assert_pose_close(out.pose, compose2d((1.0, 2.0, 0.5), enc[-1]))
    with pytest.raises(PerceptionInputError, match="encoder_pose"):
        fusion.update((0.0, np.nan, 0.0), None, CAM_IN_CHEST)


def test_recovery_in_the_same_segment_is_continuous_or_jumps_back_by_option():
    path = _path(50)
    enc = _drifting_encoder(path, scale=1.2)
    vo_frame = transform_from_pose2d(path[0]) @ CAM_IN_CHEST
    for mode in ("recovery", "new_segment"):
        fusion = OdometryFusion(path[0], FusionOptions(reanchor=mode))
        poses = []
        for k, (t, e) in enumerate(zip(path, enc, strict=True)):
            vis = _vo_result(_camera(t), vo_frame, 0, valid=not 10 <= k < 30)
            poses.append(np.array(fusion.update(e, vis, CAM_IN_CHEST).pose))
        jump = np.linalg.norm(poses[30][:2] - poses[29][:2])
        if mode == "recovery":
            assert jump < 0.025  # one step of the drifting encoder
        else:
            _assert_pose_close(poses[30], path[30])  # back on the visual estimate
            assert jump > 0.03
    with pytest.raises(PerceptionConfigError, match="reanchor"):
        FusionOptions(reanchor="never")


def test_ticks_without_an_image_are_no_visual_loss():
    # The control loop runs faster than the camera: between frames the fusion gets visual=None.
    # The visual odometry must still own the pose across those ticks (no re-anchoring on the
    # drifting encoder at the next frame).
    path = _path(60)
    enc = _drifting_encoder(path)
    vo_frame = transform_from_pose2d(path[0]) @ CAM_IN_CHEST
    fusion = OdometryFusion(path[0])
    for k, (t, e) in enumerate(zip(path, enc, strict=True)):
        image = k % 4 == 0
        out = fusion.update(e, _vo_result(_camera(t), vo_frame, 0) if image else None, CAM_IN_CHEST)
        if image:
            assert out.visual and out.reanchored == (k == 0)
            _assert_pose_close(out.pose, t)


def test_innovation_gate_drops_inconsistent_frames_and_reanchors():
    path = _path(40)
    vo_frame = transform_from_pose2d(path[0]) @ CAM_IN_CHEST
    fusion = OdometryFusion(path[0], FusionOptions(max_innovation=(0.005, 0.01)))
    for k, t in enumerate(path):
        seen = t
        if k == 20:  # the visual odometry jumps by 10 cm for one frame
            seen = compose2d(t, (0.10, 0.0, 0.0))
        out = fusion.update(t, _vo_result(_camera(seen), vo_frame, 0), CAM_IN_CHEST)
        if k == 20:
            assert not out.visual  # dropped: the encoder prediction is kept
        _assert_pose_close(out.pose, t)
        assert out.reanchored == (k in (0, 21))
    with pytest.raises(PerceptionConfigError, match="max_innovation"):
        FusionOptions(max_innovation=(0.0, 0.01))


def test_odometry_benchmark_reads_vo_overrides_and_names_bad_ones(capsys):
    import argparse

    from benchmarks.odometry import _vo_options

    p = argparse.ArgumentParser(prog="odometry")
    opts = _vo_options(p, ["keep_landmarks=true", "lk_backward_px=2", "max_features=300"])
    assert opts.keep_landmarks is True and opts.lk_backward_px == 2.0 and opts.max_features == 300
    assert _vo_options(p, ["lk_backward_px=none"]).lk_backward_px is None
    # Read as --policy reads a stage's fields (yes/no for flags too), overrides adding up.
    opts = _vo_options(p, ["keep_landmarks=yes", "depth_weight=3", "keep_landmarks=off"])
    assert opts.keep_landmarks is False and opts.depth_weight == 3.0
    for bad, named in (("foo=1", "lk_backward_px"), ("keep_landmarks=maybe", "yes"),
                       ("lk_backward_px=-1", "> 0 px"), ("max_features=lots", "max_features"),
                       ("depth_weight", "KEY=VALUE")):  # fmt: skip
        with pytest.raises(SystemExit):
            _vo_options(p, [bad])
        assert named in capsys.readouterr().err


def test_vo_replay_reproduces_the_online_odometry_and_round_trips_its_recording(
    tmp_path, monkeypatch, capsys
):
    from baseline.errors import OptionsError
    from benchmarks import vo_replay

    recordings, K = vo_replay.record("configs/maps/straight.yaml", 5.0)
    r1 = recordings["r1"]
    n = len(r1.grey)
    assert n >= 5 and r1.depth.shape == r1.grey.shape == r1.mask.shape and r1.truth.shape == (n, 4, 4)
    assert np.all(np.diff(r1.time) > 0) and r1.mask.any() and not r1.mask.all()  # the partner masked
    path = tmp_path / "frames.npz"
    vo_replay.save(path, recordings, K, {"map": "straight", "seconds": 3.0})
    again, K2, meta = vo_replay.load(path)
    assert "straight" in meta and np.array_equal(K2, K)
    for a in ("r1", "r2"):
        for field in ("grey", "depth", "mask", "truth", "time", "online", "online_valid"):
            assert np.array_equal(getattr(again[a], field), getattr(recordings[a], field)), (a, field)
    default = vo_replay.replay(again["r1"], K, vo_replay.variant_options(""))
    assert np.array_equal(default["poses"], r1.online) and np.array_equal(default["valid"], r1.online_valid)
    assert default["valid_pct"] == 100.0 and default["segments"] == 1
    assert 0.0 <= default["heading_max_mrad"] < 5.0 and 0.0 <= default["position_max_mm"] < 10.0
    # Without the depth refinement the poses differ (open loop, the same frames).
    plain = vo_replay.replay(again["r1"], K, vo_replay.variant_options("depth_weight=none"))
    assert not np.array_equal(plain["poses"], default["poses"]) and plain["frames"] == n
    # A variant where every frame is lost (more inliers than corners).
    lost = vo_replay.replay(again["r1"], K, vo_replay.variant_options("max_features=40,min_inliers=40"))
    assert lost["frames"] == n and lost["valid_pct"] < 100.0
    for bad, named in (("nope=1", "max_features"), ("depth_weight", "KEY=VALUE"), ("min_inliers=2", "6")):
        with pytest.raises(OptionsError, match=named):
            vo_replay.variant_options(bad)
    # A file that is not a recording, or one of another episode, stops with its name.
    import sys

    monkeypatch.setattr(vo_replay, "use_one_core", lambda core=None: 0)  # keep pytest unpinned
    junk = tmp_path / "junk.npz"
    junk.write_text("not an archive")
    other = ["--frames", str(path), "--map", "paper_2"]
    for argv, named in ((["--frames", str(junk)], "not a recording"), (other, "holds another recording")):
        monkeypatch.setattr(sys, "argv", ["vo_replay", *argv])
        with pytest.raises(SystemExit):
            vo_replay.main()
        assert named in capsys.readouterr().err


def test_the_compiled_depth_refinement_lands_on_the_true_pose_from_a_perturbed_guess():
    """Noise-free pixels and depths: the Gauss-Newton's optimum is the true pose (to 1e-9)."""
    import cv2

    from baseline.perception._odometry_kernels import _rotation_of, refine_pose_with_depth

    w = np.array([0.03, -0.2, 0.1])
    np.testing.assert_allclose(_rotation_of(w), cv2.Rodrigues(w)[0], atol=1e-12)
    rng = np.random.default_rng(4)
    points = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-0.5, 0.5, 200), rng.uniform(1, 3, 200)])
    R_true, t_true = cv2.Rodrigues(np.array([0.02, 0.05, -0.01]))[0], np.array([0.03, -0.01, 0.02])
    P = points @ R_true.T + t_true
    fx, fy, cx, cy = 277.0, 277.0, 160.0, 120.0
    pixels = np.column_stack([fx * P[:, 0] / P[:, 2] + cx, fy * P[:, 1] / P[:, 2] + cy])
    gain = np.full(200, 3.0 * fx) / P[:, 2]
    R0 = cv2.Rodrigues(np.array([0.0, 0.08, 0.0]))[0]
    R, t = refine_pose_with_depth(R0, np.zeros(3), points, pixels, P[:, 2].copy(), gain,
                                  np.array([fx, fy, cx, cy]), 20)  # fmt: skip
    np.testing.assert_allclose(R, R_true, atol=1e-9)
    np.testing.assert_allclose(t, t_true, atol=1e-9)
