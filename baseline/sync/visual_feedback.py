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
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal, NamedTuple

import cv2
import numpy as np

from baseline.perception.errors import (
    PerceptionConfigError,
    PerceptionInputError,
    PerceptionStateError,
)
from baseline.perception.images import to_grey
from baseline.perception.transforms import (
    ChestVelocity,
    Pose2D,
    adjoint2d,
    check_transform,
    invert,
    log2d,
    make_transform,
    pose2d_from_transform,
    saturate_velocity,
)
from baseline.sync.mask import ReferenceMask


@dataclass(frozen=True)
class VisualFeedbackOptions:
    """Options of the visual feedback.

    Attributes:
        quality_level: GFTT quality level (the paper: 0.07).
        min_distance_px: GFTT minimum distance between features [px] (the paper: 5).
        max_features: GFTT maximum number of features.
        block_size: GFTT neighbourhood for the corner measure [px].
        lk_window_px: Lucas-Kanade window side [px].
        lk_levels: Lucas-Kanade pyramid levels above the base image.
        lk_iterations: Lucas-Kanade iterations per pyramid level.
        lk_epsilon: Lucas-Kanade convergence threshold [px].
        lk_max_error: largest Lucas-Kanade residual (mean absolute grey difference) of a match.
        min_patch_std: a match needs this much contrast (grey-level standard deviation) in its
            window of the current image; catches points "tracked" onto a flat or empty image.
        fb_max_px: largest forward-backward tracking error of a match [px] (a point tracked
            into the current image and back must land this close to where it started); catches
            points "tracked" onto an empty or flat image (None: no check; it rejects points near
            the cut-out contour, whose backward window sees the grey background).
        estimator: ``"pnp"`` (default: each reference point at its own depth from the reference
            depth image, then PnP RANSAC; same tracking, no planar assumption) or
            ``"homography"`` (the paper: reference points on a plane, Eqs. 11-15). The default
            is the one with the smaller errors in ``benchmarks.visual_feedback``.
        method: robust homography estimator, ``"ransac"`` or ``"lmeds"``.
        ransac_threshold_px: RANSAC reprojection threshold [px].
        singular_tolerance: largest relative deviation of a singular value of R' from 1 (10 %).
        min_inliers: fewest homography inliers for a valid estimate.
        reset_to_prediction: reset lost points to the homography's prediction of their reference
            feature when the last estimate was valid (otherwise to the reference feature itself,
            as in the paper).
        reacquire_margin_px: after a frame without a valid estimate, find the robot again by
            masked template matching of the reference cut-out within this margin [px] and restart
            the tracking from there (0: never; the paper only resets to the reference features,
            which cannot recover from a shift larger than the Lucas-Kanade pyramid's reach).
        predict_motion: start Lucas-Kanade from the last detection plus the last frame-to-frame
            motion of the same point (constant velocity) instead of the last detection alone.
        warp_reference: track from the reference image warped by the homography that takes the
            reference features to the last valid estimate's prediction of them, instead of from
            the reference image itself (the paper), so that the Lucas-Kanade windows compare
            patches at nearly the same scale and perspective; lost and reset frames use the
            reference image itself.
        lk_levels_warped: pyramid levels when tracking from the warped reference (its features
            start within a pixel or two of their match, and the coarse levels' windows reach far
            into the background around thin parts of the robot); None: ``lk_levels``.
        warp_model: how the reference is warped: ``"depth"`` (each pixel of the robot in the
            reference image moved by the last estimated pose with its own reference depth, so
            that parts at different depths, such as the head, arms and torso, each move by their
            own parallax; needs the ``"pnp"`` estimator, the homography estimator falls back to
            ``"homography"``) or ``"homography"`` (one least-squares homography for the whole
            robot; a Lucas-Kanade window that straddles parts at different depths then averages
            their motions, which biases the yaw towards zero).
        warp_max_rms_px: warp only after a frame whose inliers the estimated rigid pose
            reprojects this well (root mean square [px]); otherwise the next frame tracks from the
            reference itself. While the observed robot walks its arms move on its chest and a
            warp by the chest's pose misplaces them (None: always warp after a valid frame).
        warp_passes: tracking passes per frame with ``warp_reference``; each pass after the first
            warps the reference by the pass before's estimate (1: only the last frame's).
        gain: proportional gain from the pose error to the relative chest velocity [1/s].
        max_linear_speed: saturation of each half velocity [m/s].
        max_angular_speed: saturation of each half yaw rate [rad/s].
    """

    quality_level: float = 0.07
    min_distance_px: float = 5.0
    max_features: int = 200
    block_size: int = 7
    lk_window_px: int = 15
    lk_levels: int = 3
    lk_iterations: int = 30
    lk_epsilon: float = 0.01
    lk_max_error: float = 60.0
    min_patch_std: float = 6.0
    fb_max_px: float | None = None
    estimator: Literal["homography", "pnp"] = "pnp"
    method: Literal["ransac", "lmeds"] = "ransac"
    ransac_threshold_px: float = 1.0
    singular_tolerance: float = 0.10
    min_inliers: int = 6
    reset_to_prediction: bool = True
    reacquire_margin_px: int = 60
    predict_motion: bool = True
    warp_reference: bool = True
    lk_levels_warped: int | None = 1
    warp_model: Literal["depth", "homography"] = "depth"
    warp_passes: int = 1
    warp_max_rms_px: float | None = 0.25
    gain: float = 1.0
    max_linear_speed: float = 0.05
    max_angular_speed: float = 0.2

    def __post_init__(self) -> None:
        if not 0.0 < self.quality_level < 1.0:
            raise PerceptionConfigError(f"quality_level must be in (0, 1), got {self.quality_level}")
        if self.min_distance_px < 0 or self.max_features < 4:
            raise PerceptionConfigError(
                "min_distance_px must be >= 0 and max_features >= 4, got "
                f"{self.min_distance_px}, {self.max_features}"
            )
        if self.lk_window_px < 3 or self.lk_levels < 0:
            raise PerceptionConfigError(
                f"lk_window_px must be >= 3 and lk_levels >= 0, got {self.lk_window_px}, {self.lk_levels}"
            )
        if self.estimator not in ("homography", "pnp"):
            raise PerceptionConfigError(f"estimator must be 'homography' or 'pnp', got {self.estimator!r}")
        if self.method not in ("ransac", "lmeds"):
            raise PerceptionConfigError(f"method must be 'ransac' or 'lmeds', got {self.method!r}")
        if not 0.0 < self.singular_tolerance < 1.0:
            raise PerceptionConfigError(
                f"singular_tolerance must be in (0, 1), got {self.singular_tolerance}"
            )
        if self.min_patch_std < 0:
            raise PerceptionConfigError(f"min_patch_std must be >= 0, got {self.min_patch_std}")
        if (self.fb_max_px is not None and self.fb_max_px <= 0) or self.lk_max_error <= 0:
            raise PerceptionConfigError(
                f"fb_max_px and lk_max_error must be > 0, got {self.fb_max_px}, {self.lk_max_error}"
            )
        if self.lk_levels_warped is not None and self.lk_levels_warped < 0:
            raise PerceptionConfigError(f"lk_levels_warped must be >= 0, got {self.lk_levels_warped}")
        if self.warp_model not in ("depth", "homography"):
            raise PerceptionConfigError(
                f"warp_model must be 'depth' or 'homography', got {self.warp_model!r}"
            )
        if self.warp_max_rms_px is not None and self.warp_max_rms_px <= 0:
            raise PerceptionConfigError(f"warp_max_rms_px must be > 0, got {self.warp_max_rms_px}")
        if self.warp_passes < 1:
            raise PerceptionConfigError(f"warp_passes must be >= 1, got {self.warp_passes}")
        if self.reacquire_margin_px < 0:
            raise PerceptionConfigError(f"reacquire_margin_px must be >= 0, got {self.reacquire_margin_px}")
        if self.min_inliers < 4:
            raise PerceptionConfigError(f"min_inliers must be >= 4, got {self.min_inliers}")
        if self.gain < 0 or self.max_linear_speed <= 0 or self.max_angular_speed <= 0:
            raise PerceptionConfigError(
                "gain must be >= 0 and speed limits > 0, got "
                f"{self.gain}, {self.max_linear_speed}, {self.max_angular_speed}"
            )


@dataclass(frozen=True)
class ReferencePlane:
    """The plane on which the reference points are supposed to lie (Eq. 11).

    Attributes:
        plane_in_camera: pose (4 x 4) of the plane frame in the reference camera frame; the plane
            is its z = 0 plane.
    """

    plane_in_camera: np.ndarray

    @staticmethod
    def fronto_parallel(distance: float) -> ReferencePlane:
        """The paper's plane: parallel to the image at ``distance`` [m] (Eq. 11's d)."""
        if not distance > 0:
            raise PerceptionConfigError(f"plane distance must be > 0 m, got {distance}")
        return ReferencePlane(make_transform(np.eye(3), np.array([0.0, 0.0, float(distance)])))

    @staticmethod
    def fitted(points_camera: np.ndarray) -> ReferencePlane:
        """A plane fitted (least squares) to 3-D points (N, 3) of the robot in the camera frame.

        The plane's x axis is the camera x axis projected on it, its normal points to the camera.
        """
        pts = np.asarray(points_camera, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
            raise PerceptionInputError(f"need (N >= 3, 3) points to fit a plane, got {pts.shape}")
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        normal = vt[2]
        if normal @ centre > 0:  # plane z axis towards the camera, like the fronto-parallel plane
            normal = -normal
        # fronto-parallel convention: plane z along +camera z (away from the camera)
        z = -normal
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return ReferencePlane(make_transform(np.column_stack([x, y, z]), centre))


@dataclass(frozen=True)
class VisualFeedbackResult:
    """One frame of visual feedback.

    Attributes:
        valid: the homography was found, had enough inliers and passed the 10 % check.
        displacement: the observed robot's displacement from the synchronised position, in its
            own nominal chest frame [m, m, rad] (zeros when not valid).
        camera_motion: the same displacement as a rigid motion (4 x 4) in the camera frame.
        velocity_observer: the observer's half of the relative chest velocity (its chest frame).
        velocity_observed: the observed robot's half (its chest frame).
        singular_values: singular values of R' (Eq. 14) (NaN when no homography was found).
        n_features: number of reference features.
        n_matched: features tracked by Lucas-Kanade this frame.
        n_unmatched: features Lucas-Kanade lost.
        n_rejected: tracked features the homography rejected as outliers.
        reason: why the frame is not valid ("" when valid).
        time_s: processing time of the frame [s].
    """

    valid: bool
    displacement: Pose2D
    camera_motion: np.ndarray
    velocity_observer: ChestVelocity
    velocity_observed: ChestVelocity
    singular_values: np.ndarray
    n_features: int
    n_matched: int
    n_unmatched: int
    n_rejected: int
    reason: str
    time_s: float

    @property
    def unmatched_ratio(self) -> float:
        """Unmatched features over all features."""
        return self.n_unmatched / self.n_features

    @property
    def rejected_ratio(self) -> float:
        """Rejected points over tracked points (0 when none was tracked)."""
        return self.n_rejected / self.n_matched if self.n_matched else 0.0


class HomographyDecomposer:
    """Camera pose of a plane from a homography (Eqs. 12-15).

    Args:
        K: camera intrinsics (3 x 3).
        singular_tolerance: largest relative deviation of a singular value of R' from 1.
    """

    def __init__(self, K: np.ndarray, singular_tolerance: float = 0.10) -> None:
        self.K = np.asarray(K, dtype=float)
        self.K_inv = np.linalg.inv(self.K)
        self.singular_tolerance = singular_tolerance

    def decompose(self, H: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Decompose ``H ~ K [R1 R2 t]`` (H maps plane (x, y, 1) [m] to pixels).

        Returns:
            ``(T_camera_plane (4 x 4), singular values of R', passes the tolerance check)``.
        """
        A = self.K_inv @ H
        scale = 0.5 * (np.linalg.norm(A[:, 0]) + np.linalg.norm(A[:, 1]))
        A = A / scale
        if A[2, 2] < 0:  # the plane lies in front of the camera: t_z > 0
            A = -A
        r1, r2, t = A[:, 0], A[:, 1], A[:, 2]
        R_prime = np.column_stack([r1, r2, np.cross(r1, r2)])
        U, S, Vt = np.linalg.svd(R_prime)
        R = U @ Vt
        if np.linalg.det(R) < 0:
            R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
        ok = bool(np.all(np.abs(S - 1.0) <= self.singular_tolerance))
        return make_transform(R, t), S, ok


class VisualFeedback:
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
        corners = cv2.goodFeaturesToTrack(
            self._ref_image,
            maxCorners=opts.max_features,
            qualityLevel=opts.quality_level,
            minDistance=opts.min_distance_px,
            mask=reference.feature_mask,
            blockSize=opts.block_size,
        )
        n = 0 if corners is None else len(corners)
        if n < opts.min_inliers:
            raise PerceptionStateError(
                f"only {n} GFTT features in the reference mask (need {opts.min_inliers}): the "
                "observed robot is too small, blurred or untextured in the reference image"
            )
        self.reference_points = corners.reshape(-1, 2).astype(np.float32)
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
            r0, c0 = self._dense[0][:, 1].min(), self._dense[0][:, 0].min()
            r1, c1 = self._dense[0][:, 1].max(), self._dense[0][:, 0].max()
            pad = 8
            ry0, rx0 = max(r0 - pad, 0), max(c0 - pad, 0)
            ry1, rx1 = min(r1 + pad + 1, self._shape[0]), min(c1 + pad + 1, self._shape[1])
            gu, gv = np.meshgrid(np.arange(rx0, rx1, dtype=np.float32), np.arange(ry0, ry1, dtype=np.float32))
            self._field_grid = (int(rx0), int(ry0), np.dstack([gu, gv]))
        self.reset()
        rows, cols = np.nonzero(reference.mask)
        self._bbox = (int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1)
        r0, r1, c0, c1 = self._bbox
        self._template = np.ascontiguousarray(self._ref_image[r0:r1, c0:c1])
        self._template_mask = np.ascontiguousarray(reference.mask[r0:r1, c0:c1]).astype(np.uint8)
        self._lk_criteria = (
            cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT,
            opts.lk_iterations,
            opts.lk_epsilon,
        )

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
        self._warp: _Warp | None = None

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
        return _apply_homography(H, self.reference_points)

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

    def _prediction_warp(self, est: _Estimate) -> _Warp | None:
        """How the reference moves to the estimate.

        A homography (least squares, from the features to their predicted pixels) and, for the
        depth warp, the pose of the reference camera's points in the current camera.
        """
        if est.predicted is None:
            return None
        H, _ = cv2.findHomography(self.reference_points, est.predicted, 0)
        if H is None:
            return None
        pose = est.points_pose if self._dense is not None else None
        return _Warp(H, pose)

    def _warped_reference(self, warp: _Warp, points: np.ndarray) -> np.ndarray:
        """The reference image as the robot would look at the warp's estimate.

        With the depth warp only the area Lucas-Kanade reads (around ``points``, the features in
        the warped image) is computed; the rest is the reference's background grey.
        """
        h, w = self._shape
        if warp.points_pose is None or self._dense is None:
            return cv2.warpPerspective(
                self._ref_image, warp.H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
        levels = (
            self.options.lk_levels if self.options.lk_levels_warped is None else self.options.lk_levels_warped
        )
        margin = (self.options.lk_window_px // 2 + 2) * 2**levels + 2
        x0, y0 = np.maximum(np.floor(points.min(axis=0)).astype(int) - margin, 0)
        x1, y1 = np.minimum(np.ceil(points.max(axis=0)).astype(int) + margin + 1, (w, h))
        out = np.full((h, w), self._background, dtype=np.uint8)
        if x1 <= x0 or y1 <= y0:
            return out
        # displacement field over the reference's robot area: each robot pixel's own (its 3-D
        # point moved by the pose and projected), the homography's around it
        rx0, ry0, rgrid = self._field_grid
        field = cv2.perspectiveTransform(rgrid.reshape(1, -1, 2), warp.H).reshape(rgrid.shape) - rgrid
        pix, pts = self._dense
        T = warp.points_pose
        q = (pts @ T[:3, :3].T + T[:3, 3]) @ self.K.T
        field[pix[:, 1] - ry0, pix[:, 0] - rx0] = (q[:, :2] / q[:, 2:3] - pix).astype(np.float32)
        # invert it on the area read: the reference pixel that lands on each pixel there, by a
        # fixed point from the homography's inverse
        gu, gv = np.meshgrid(np.arange(x0, x1, dtype=np.float32), np.arange(y0, y1, dtype=np.float32))
        grid = np.dstack([gu, gv])
        src = cv2.perspectiveTransform(grid.reshape(1, -1, 2), np.linalg.inv(warp.H)).reshape(grid.shape)
        offset = np.array([rx0, ry0], dtype=np.float32)
        for _ in range(2):
            local = src - offset
            moved = cv2.remap(
                field, local[..., 0], local[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
            src = grid - moved
        out[y0:y1, x0:x1] = cv2.remap(
            self._ref_image, src[..., 0], src[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return out

    def _warped_points(self, warp: _Warp) -> np.ndarray:
        """Where the reference features lie in the warped reference."""
        if warp.points_pose is None or self._dense is None:
            return _apply_homography(warp.H, self.reference_points)
        T = warp.points_pose
        q = (self.points_3d @ T[:3, :3].T + T[:3, 3]) @ self.K.T
        return (q[:, :2] / q[:, 2:3]).astype(np.float32)

    def _track(
        self, grey: np.ndarray, warp: _Warp | None, guess: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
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
        ok_fb = np.ones(len(prev_pts), dtype=bool)
        if opts.fb_max_px is not None:
            back, status_b, _ = cv2.calcOpticalFlowPyrLK(
                grey,
                prev_img,
                tracked,
                None,
                winSize=win,
                maxLevel=levels,
                criteria=self._lk_criteria,
            )
            fb = np.linalg.norm(back.reshape(-1, 2) - prev_pts, axis=1)
            ok_fb = (status_b.reshape(-1) == 1) & (fb <= opts.fb_max_px)
        tracked = tracked.reshape(-1, 2)
        ok = (
            (status.reshape(-1) == 1)
            & ok_fb
            & (err.reshape(-1) <= opts.lk_max_error)
            & (tracked[:, 0] >= 0)
            & (tracked[:, 0] <= w - 1)
            & (tracked[:, 1] >= 0)
            & (tracked[:, 1] <= h - 1)
        )
        ok &= self._textured(grey, tracked, ok)
        return tracked, ok

    def _estimate(self, tracked: np.ndarray, ok: np.ndarray) -> _Estimate:
        """Robust pose of the observed robot from the tracked features."""
        opts = self.options
        n_ok = int(ok.sum())
        nan3 = np.full(3, np.nan)
        if n_ok < opts.min_inliers:
            return _Estimate(
                False,
                False,
                np.eye(4),
                np.zeros(len(ok), bool),
                nan3,
                f"only {n_ok} features tracked (need {opts.min_inliers})",
                None,
            )
        idx = np.flatnonzero(ok)
        inliers = np.zeros(len(ok), dtype=bool)
        if opts.estimator == "homography":
            method = cv2.RANSAC if opts.method == "ransac" else cv2.LMEDS
            H, inl = cv2.findHomography(self.plane_points[ok], tracked[ok], method, opts.ransac_threshold_px)
            if H is None:
                return _Estimate(False, True, np.eye(4), inliers, nan3, "no homography found", None)
            inliers[idx] = inl.reshape(-1).astype(bool)
            T_cp, singular, passes = self._decomposer.decompose(H)
            motion = T_cp @ self._plane_ref_inv
            predicted = _apply_homography(H, self.plane_points)
            points_pose = None
            if not passes:
                reason = f"singular values {np.round(singular, 3)} off 1 by more than 10 %"
                return _Estimate(False, True, np.eye(4), inliers, singular, reason, None)
        else:
            found, rvec, tvec, inl = cv2.solvePnPRansac(
                self.points_3d[ok],
                tracked[ok],
                self.K,
                None,
                reprojectionError=opts.ransac_threshold_px,
                iterationsCount=100,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )
            singular = np.ones(3)
            if not found or inl is None:
                return _Estimate(False, True, np.eye(4), inliers, nan3, "PnP failed", None)
            inliers[idx[inl.reshape(-1)]] = True
            rvec, tvec = cv2.solvePnPRefineLM(
                self.points_3d[inliers], tracked[inliers], self.K, None, rvec, tvec
            )
            T = make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
            points_pose = T
            motion = T @ self._plane_ref_inv
            proj, _ = cv2.projectPoints(self.points_3d, rvec, tvec, self.K, None)
            predicted = proj.reshape(-1, 2).astype(np.float32)
        if inliers.sum() < opts.min_inliers:
            return _Estimate(
                False,
                True,
                np.eye(4),
                inliers,
                singular,
                f"only {int(inliers.sum())} inliers",
                None,
            )
        return _Estimate(True, True, motion, inliers, singular, "", predicted, points_pose)

    def _update_last(self, tracked: np.ndarray, est: _Estimate, anchors: np.ndarray) -> None:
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
        half = self.options.lk_window_px // 2
        h, w = grey.shape
        out = np.zeros(len(pts), dtype=bool)
        for k in np.flatnonzero(ok):
            u, v = int(round(float(pts[k, 0]))), int(round(float(pts[k, 1])))
            patch = grey[max(v - half, 0) : v + half + 1, max(u - half, 0) : u + half + 1]
            out[k] = patch.size > 0 and float(patch.std()) >= self.options.min_patch_std
        return out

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


class _Estimate(NamedTuple):
    valid: bool
    attempted: bool
    motion: np.ndarray
    inliers: np.ndarray
    singular: np.ndarray
    reason: str
    predicted: np.ndarray | None
    points_pose: np.ndarray | None = None


class _Warp(NamedTuple):
    H: np.ndarray
    points_pose: np.ndarray | None


def _apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Image of plane points (N, 2) under ``H`` [px]."""
    q = np.column_stack([pts, np.ones(len(pts))]) @ H.T
    return (q[:, :2] / q[:, 2:3]).astype(np.float32)
