"""Visual feedback between the two robots (Sec. 4.3, Eqs. 11-15).

At initialisation, one robot's head camera looks at the other robot standing at the synchronised
position; the cut-out (:mod:`baseline.sync.mask`) gives the reference image and GFTT features. The
features are lifted to 3-D points on a plane (Eq. 11). Each frame, pyramidal Lucas-Kanade tracks
them from the reference image into the current image, starting from their last detection; a
homography between the plane points and the tracked pixels (RANSAC or LMEDS) is decomposed into the
camera pose of the plane (Eqs. 12-15) with the 10 % singular-value check. The change of that pose
from the reference is the other robot's displacement from the synchronised position; it becomes a
chest velocity split in two equal halves, one per robot.

Frames: ``K`` and image points follow OpenCV (x right, y down, z forward). ``camera_in_observer``
is the pose of that OpenCV camera frame in the observer's chest frame; ``observed_in_observer`` the
nominal (synchronised) pose of the observed robot's chest frame in the observer's chest frame.

The stages live in their own modules: ``baseline.sync.feedback_options`` (options and per-frame
result), ``baseline.sync.homography`` (the reference plane and the decomposition),
``baseline.sync.feedback_pose`` (the robust fits) and ``baseline.sync.reference_warp`` (the warped
reference); this module tracks the features and turns the estimate into the two half velocities.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from baseline.perception.errors import PerceptionInputError, PerceptionStateError
from baseline.perception.images import to_grey
from baseline.perception.transforms import (
    ChestVelocity,
    Pose2D,
    adjoint2d,
    check_transform,
    invert,
    log2d,
    pose2d_from_transform,
    saturate_velocity,
)
from baseline.sync._kernels import patch_contrast
from baseline.sync.feedback_options import VisualFeedbackOptions, VisualFeedbackResult
from baseline.sync.feedback_pose import PoseEstimate, PoseEstimation
from baseline.sync.homography import HomographyDecomposer, ReferencePlane, apply_homography
from baseline.sync.mask import ReferenceMask
from baseline.sync.reference_warp import ReferenceWarp, Warp

__all__ = [
    "HomographyDecomposer",
    "ReferencePlane",
    "VisualFeedback",
    "VisualFeedbackOptions",
    "VisualFeedbackResult",
]


class VisualFeedback(PoseEstimation, ReferenceWarp):
    """Visual feedback of one observer robot looking at the other robot.

    Args:
        reference: the cut-out reference image of the observed robot at the synchronised position.
        K: camera intrinsics (3 x 3) of the reference and later images [px].
        plane: plane of the reference points (Eq. 11); ``ReferencePlane.fronto_parallel(d)`` is
            the paper's choice.
        camera_in_observer: pose (4 x 4) of the OpenCV camera frame in the observer's chest frame
            at the reference (from the kinematics).
        observed_in_observer: nominal pose (4 x 4) of the observed robot's chest frame in the
            observer's chest frame (the synchronised position).
        options: options (defaults: :class:`VisualFeedbackOptions`).
        reference_depth: depth image (H, W) [m] (planar depth along the optical axis) taken with
            the reference image; required by the ``"pnp"`` estimator.

    Raises:
        PerceptionStateError: fewer than ``options.min_inliers`` features in the reference mask.
        PerceptionInputError: the ``"pnp"`` estimator without a usable reference depth.
    """

    def __init__(
        self,
        reference: ReferenceMask,
        K: np.ndarray,
        plane: ReferencePlane,
        camera_in_observer: np.ndarray,
        observed_in_observer: np.ndarray,
        options: VisualFeedbackOptions | None = None,
        reference_depth: np.ndarray | None = None,
    ) -> None:
        self.options = options if options is not None else VisualFeedbackOptions()
        opts = self.options
        K = np.asarray(K, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise PerceptionInputError(f"K must be a finite 3x3 matrix, got shape {K.shape}")
        self.K = K
        self._C = check_transform(camera_in_observer, "camera_in_observer")
        self._N = check_transform(observed_in_observer, "observed_in_observer")
        self._N_inv = invert(self._N)
        self._C_inv = invert(self._C)
        self._decomposer = HomographyDecomposer(K, opts.singular_tolerance)
        self._ref_image = np.ascontiguousarray(reference.image)
        self._shape = self._ref_image.shape
        self.reference_points = self._reference_features(reference.feature_mask)
        self.plane_points = self._lift_to_plane(self.reference_points, plane)
        if opts.estimator == "pnp":
            self.points_3d = self._lift_with_depth(self.reference_points, reference_depth, reference.mask)
            self._dense = self._dense_points(reference_depth, reference.mask)
            self._ref_pose = np.eye(4)
        else:
            self.points_3d = np.zeros((0, 3))
            self._dense = None
            self._ref_pose = plane.plane_in_camera
        self._plane_ref_inv = invert(self._ref_pose)
        outside = ~reference.mask
        self._background = int(np.median(self._ref_image[outside])) if outside.any() else 128
        if self._dense is not None:  # the reference grid around the robot, for the depth warp
            self._field_grid = self._reference_grid()
        self.reset()
        self._set_template(reference.mask)
        self._lk_criteria = (
            cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
            opts.lk_iterations,
            opts.lk_epsilon,
        )

    def _reference_features(self, feature_mask: np.ndarray) -> np.ndarray:
        """The GFTT features (N, 2) [px] of the reference image within ``feature_mask``."""
        opts = self.options
        corners = cv2.goodFeaturesToTrack(
            self._ref_image,
            maxCorners=opts.max_features,
            qualityLevel=opts.quality_level,
            minDistance=opts.min_distance_px,
            mask=feature_mask,
            blockSize=opts.block_size,
        )
        n = 0 if corners is None else len(corners)
        if n < opts.min_inliers:
            raise PerceptionStateError(
                f"only {n} GFTT features in the reference mask (need {opts.min_inliers}): the "
                "observed robot is too small, blurred or untextured in the reference image"
            )
        return corners.reshape(-1, 2).astype(np.float32)

    def _reference_grid(self) -> tuple[int, int, np.ndarray]:
        """The pixel grid around the robot in the reference image ``(x0, y0, grid (h, w, 2))``."""
        r0, c0 = self._dense[0][:, 1].min(), self._dense[0][:, 0].min()
        r1, c1 = self._dense[0][:, 1].max(), self._dense[0][:, 0].max()
        pad = 8
        ry0, rx0 = max(r0 - pad, 0), max(c0 - pad, 0)
        ry1, rx1 = min(r1 + pad + 1, self._shape[0]), min(c1 + pad + 1, self._shape[1])
        gu, gv = np.meshgrid(np.arange(rx0, rx1, dtype=np.float32), np.arange(ry0, ry1, dtype=np.float32))
        return (int(rx0), int(ry0), np.dstack([gu, gv]))

    def _set_template(self, mask: np.ndarray) -> None:
        """The cut-out's bounding box, template and template mask (for ``_reacquire``)."""
        rows, cols = np.nonzero(mask)
        self._bbox = (int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1)
        r0, r1, c0, c1 = self._bbox
        self._template = np.ascontiguousarray(self._ref_image[r0:r1, c0:c1])
        self._template_mask = np.ascontiguousarray(mask[r0:r1, c0:c1]).astype(np.uint8)

    @property
    def n_features(self) -> int:
        """Number of reference features (the paper had 41)."""
        return len(self.reference_points)

    def _lift_with_depth(self, pixels: np.ndarray, depth: np.ndarray | None, mask: np.ndarray) -> np.ndarray:
        """3-D points (N, 3) [m] of the reference pixels, each at its own depth (Eq. 11)."""
        if depth is None:
            raise PerceptionInputError("the 'pnp' estimator needs the reference depth image")
        depth = np.asarray(depth, dtype=float)
        if depth.shape != self._shape:
            raise PerceptionInputError(f"reference depth {depth.shape} and image {self._shape} sizes differ")
        h, w = self._shape
        d = np.empty(len(pixels))
        for k, (u, v) in enumerate(np.rint(pixels).astype(int)):
            u0, u1, v0, v1 = max(u - 1, 0), min(u + 2, w), max(v - 1, 0), min(v + 2, h)
            window = depth[v0:v1, u0:u1][mask[v0:v1, u0:u1]]
            window = window[np.isfinite(window) & (window > 0)]
            d[k] = np.median(window) if window.size else np.nan
        if not np.all(np.isfinite(d)):
            raise PerceptionInputError("no valid reference depth at some feature")
        rays = (np.linalg.inv(self.K) @ np.column_stack([pixels, np.ones(len(pixels))]).T).T
        return (rays * d[:, None]).astype(np.float64)

    def _dense_points(self, depth: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Pixels (N, 2) int and 3-D points (N, 3) [m] of the robot in the reference image."""
        if self.options.warp_model != "depth":
            return None
        depth = np.asarray(depth, dtype=float)
        good = mask & np.isfinite(depth) & (depth > 0)
        v, u = np.nonzero(good)
        rays = (np.linalg.inv(self.K) @ np.vstack([u, v, np.ones(len(u))])).T
        return np.column_stack([u, v]), rays * depth[v, u][:, None]

    def _lift_to_plane(self, pixels: np.ndarray, plane: ReferencePlane) -> np.ndarray:
        """Plane coordinates (N, 2) [m] of the reference pixels' rays (Eq. 11)."""
        T = check_transform(plane.plane_in_camera, "plane.plane_in_camera")
        rays = (np.linalg.inv(self.K) @ np.column_stack([pixels, np.ones(len(pixels))]).T).T
        normal, origin = T[:3, 2], T[:3, 3]
        denom = rays @ normal
        if np.any(np.abs(denom) < 1e-9):
            raise PerceptionInputError("a reference ray is parallel to the reference plane")
        depth = (origin @ normal) / denom
        if np.any(depth <= 0):
            raise PerceptionInputError("the reference plane is behind the camera for some pixels")
        pts_cam = rays * depth[:, None]
        pts_plane = (T[:3, :3].T @ (pts_cam - origin).T).T
        return pts_plane[:, :2].astype(np.float32)

    def calibrate(self, image: np.ndarray, frames: int = 3) -> VisualFeedbackResult:
        """Take the tracked pose in a live image at the synchronised position as the zero.

        The reference image has a grey background, the live one the real background, so features
        near the contour settle slightly off their reference position; measuring the reference
        pose on a live image at initialisation removes that constant bias.

        Args:
            image: a live image taken at the synchronised position (same size as the reference).
            frames: tracking iterations on it.

        Returns:
            The last result before calibration (its displacement is the removed bias).

        Raises:
            PerceptionStateError: the pose could not be measured on ``image``.
        """
        self._plane_ref_inv = invert(self._ref_pose)
        self.reset()
        result = self.update(image)
        for _ in range(frames - 1):
            result = self.update(image)
        if not result.valid:
            raise PerceptionStateError(f"calibration image not tracked: {result.reason}")
        self._plane_ref_inv = invert(result.camera_motion @ self._ref_pose)
        self.reset()
        return result

    def reset(self) -> None:
        """Forget the last detections: the next frame starts from the reference features."""
        self._last = self.reference_points.copy()
        self._velocity = np.zeros_like(self._last)
        self._tracked = np.zeros(len(self._last), dtype=bool)
        self._lost = False
        self._warp: Warp | None = None

    def _reacquire(self, grey: np.ndarray, anchors: np.ndarray) -> None:
        """Shift the features by where the cut-out matches best near its expected place."""
        m = self.options.reacquire_margin_px
        offset = np.rint((anchors - self.reference_points).mean(axis=0)).astype(int)
        r0, r1, c0, c1 = self._bbox
        r0, r1, c0, c1 = r0 + offset[1], r1 + offset[1], c0 + offset[0], c1 + offset[0]
        h, w = grey.shape
        y0, x0 = max(r0 - m, 0), max(c0 - m, 0)
        region = grey[y0 : max(min(r1 + m, h), 0), x0 : max(min(c1 + m, w), 0)]
        if region.shape[0] < r1 - r0 or region.shape[1] < c1 - c0:
            return
        score = cv2.matchTemplate(region, self._template, cv2.TM_SQDIFF, mask=self._template_mask)
        _, _, best, _ = cv2.minMaxLoc(score)
        shift = np.array([best[0] + x0 - c0, best[1] + y0 - r0], dtype=np.float32)
        self._last = anchors + shift

    def _rotated_reference(self, C_now: np.ndarray) -> np.ndarray:
        """Reference features moved by the camera's rotation since the reference (head joints)."""
        R = C_now[:3, :3].T @ self._C[:3, :3]  # reference camera axes in the current camera
        if np.allclose(R, np.eye(3), atol=1e-9):
            return self.reference_points
        H = self.K @ R @ np.linalg.inv(self.K)
        return apply_homography(H, self.reference_points)

    def update(self, image: np.ndarray, camera_in_observer: np.ndarray | None = None) -> VisualFeedbackResult:
        """Process one image of the observer's camera.

        Args:
            image: RGB (H, W, 3) or grey (H, W) uint8 image, same size as the reference.
            camera_in_observer: the camera's current pose (4 x 4) in the observer's chest frame,
                from the kinematics (head joints); None: as at the reference.

        Returns:
            The displacement, the two half velocities and the match counts.
        """
        t0 = time.perf_counter()
        opts = self.options
        grey = to_grey(image)
        if grey.shape != self._shape:
            raise PerceptionInputError(f"image size {grey.shape} differs from the reference {self._shape}")
        C_now = (
            self._C
            if camera_in_observer is None
            else check_transform(camera_in_observer, "camera_in_observer")
        )
        anchors = self._rotated_reference(C_now)
        if self._lost:
            self._last = anchors.copy()
            self._velocity[:] = 0.0
            if opts.reacquire_margin_px > 0:
                self._reacquire(grey, anchors)
        n = self.n_features
        guess = self._initial_guess()
        warp = self._warp if opts.warp_reference and not self._lost else None
        for _ in range(opts.warp_passes if opts.warp_reference else 1):
            tracked, ok = self._track(grey, warp, guess)
            est = self._estimate(tracked, ok)
            if not (opts.warp_reference and est.valid):
                break
            warp = self._prediction_warp(est)
            guess = est.predicted
        self._warp = self._prediction_warp(est) if est.valid else None
        if self._warp is not None and opts.warp_max_rms_px is not None:
            fit = est.inliers
            rms = float(np.sqrt(np.mean(np.sum((est.predicted[fit] - tracked[fit]) ** 2, axis=1))))
            if rms > opts.warp_max_rms_px:  # the rigid pose does not explain the image well
                self._warp = None
        n_matched = int(ok.sum())
        n_unmatched = n - n_matched
        n_rejected = n_matched - int(est.inliers.sum()) if est.attempted else 0
        self._update_last(tracked, est, anchors)
        self._lost = not est.valid
        displacement, v_observer, v_observed = self._velocities(est.motion, est.valid, C_now)
        return VisualFeedbackResult(
            valid=est.valid,
            displacement=displacement,
            camera_motion=est.motion,
            velocity_observer=v_observer,
            velocity_observed=v_observed,
            singular_values=est.singular,
            n_features=n,
            n_matched=n_matched,
            n_unmatched=n_unmatched,
            n_rejected=n_rejected,
            reason=est.reason,
            time_s=time.perf_counter() - t0,
        )

    def _track(self, grey: np.ndarray, warp: Warp | None, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lucas-Kanade from the (warped) reference into ``grey``: positions and which matched."""
        opts = self.options
        h, w = self._shape
        levels = opts.lk_levels
        if warp is None:
            prev_img, prev_pts = self._ref_image, self.reference_points
        else:
            if opts.lk_levels_warped is not None:
                levels = opts.lk_levels_warped
            prev_pts = self._warped_points(warp)
            prev_img = self._warped_reference(warp, prev_pts)
        win = (opts.lk_window_px, opts.lk_window_px)
        tracked, status, err = cv2.calcOpticalFlowPyrLK(
            prev_img,
            grey,
            prev_pts.reshape(-1, 1, 2),
            guess.reshape(-1, 1, 2).astype(np.float32),
            winSize=win,
            maxLevel=levels,
            criteria=self._lk_criteria,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        )
        tracked = tracked.reshape(-1, 2)
        ok = (
            (status.reshape(-1) == 1)
            & (err.reshape(-1) <= opts.lk_max_error)
            & (tracked[:, 0] >= 0)
            & (tracked[:, 0] <= w - 1)
            & (tracked[:, 1] >= 0)
            & (tracked[:, 1] <= h - 1)
        )
        idx = np.flatnonzero(ok)
        if opts.fb_max_px is not None and len(idx):
            # back from the points kept forward only: Lucas-Kanade tracks each point on its own
            back, status_b, _ = cv2.calcOpticalFlowPyrLK(
                grey,
                prev_img,
                np.ascontiguousarray(tracked[idx]).reshape(-1, 1, 2),
                None,
                winSize=win,
                maxLevel=levels,
                criteria=self._lk_criteria,
            )
            fb = np.linalg.norm(back.reshape(-1, 2) - prev_pts.reshape(-1, 2)[idx], axis=1)
            ok[idx] = (status_b.reshape(-1) == 1) & (fb <= opts.fb_max_px)
        ok &= self._textured(grey, tracked, ok)
        return tracked, ok

    def _update_last(self, tracked: np.ndarray, est: PoseEstimate, anchors: np.ndarray) -> None:
        """Keep inlier detections; reset lost ones (Sec. 4.3)."""
        if est.predicted is not None and self.options.reset_to_prediction:
            reset = est.predicted
        else:
            reset = anchors  # the reference features (moved by the head's rotation, if known)
        last = np.where(est.inliers[:, None], tracked, reset).astype(np.float32)
        # a velocity only for points that were inliers in both this frame and the last one
        moving = est.inliers & self._tracked
        self._velocity = np.where(moving[:, None], last - self._last, 0.0).astype(np.float32)
        self._tracked = est.inliers.copy()
        self._last = last

    def _textured(self, grey: np.ndarray, pts: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """Which points have enough contrast around them in the current image."""
        return patch_contrast(grey, np.ascontiguousarray(pts, dtype=np.float32), ok,
                              self.options.lk_window_px // 2, float(self.options.min_patch_std))  # fmt: skip

    def _initial_guess(self) -> np.ndarray:
        """Where Lucas-Kanade starts: last detection, plus its last motion if predicting."""
        if not self.options.predict_motion:
            return self._last.copy()
        return (self._last + self._velocity).astype(np.float32)

    def _velocities(
        self, motion: np.ndarray, valid: bool, C_now: np.ndarray
    ) -> tuple[Pose2D, ChestVelocity, ChestVelocity]:
        """Displacement of the observed robot and the two halves of the relative velocity."""
        if not valid:
            zero = ChestVelocity(0.0, 0.0, 0.0)
            return Pose2D(0.0, 0.0, 0.0), zero, zero
        # motion of the observed robot in the observer's chest frame (camera now and at the
        # reference), then in the observed robot's own nominal frame
        in_observer = C_now @ motion @ self._C_inv
        delta = pose2d_from_transform(self._N_inv @ in_observer @ self._N)
        opts = self.options
        xi = opts.gain * log2d(delta)  # twist that would carry the observed robot to delta
        half_observed = -0.5 * xi  # the observed robot goes back half-way
        half_observer = 0.5 * (adjoint2d(pose2d_from_transform(self._N)) @ xi)
        return (
            delta,
            saturate_velocity(half_observer, opts.max_linear_speed, opts.max_angular_speed),
            saturate_velocity(half_observed, opts.max_linear_speed, opts.max_angular_speed),
        )
