"""The visual feedback's options and its per-frame result (``baseline.sync.visual_feedback``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from baseline.perception.errors import PerceptionConfigError
from baseline.perception.transforms import ChestVelocity, Pose2D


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
