"""The pose of the observed robot from the tracked features: homography (the paper) or PnP.

``PoseEstimation`` is a mixin of ``baseline.sync.visual_feedback.VisualFeedback`` (the reference
points, intrinsics and options live on it): ``_estimate`` fits the robust pose of a frame's tracked
features and says why a frame is not valid.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from baseline.perception.transforms import make_transform
from baseline.sync.homography import apply_homography


class PoseEstimate(NamedTuple):
    """One frame's robust fit (``PoseEstimation._estimate``).

    Attributes:
        valid: the fit passed every check.
        attempted: enough features were tracked to try a fit.
        motion: the observed robot's displacement as a rigid motion (4 x 4) in the camera frame.
        inliers: per reference feature, an inlier of the fit.
        singular: singular values of R' (homography; ones for PnP; NaN without a fit).
        reason: why the frame is not valid ("" when valid).
        predicted: the fit's image of every reference feature [px] (None when not valid).
        points_pose: PnP only: the pose (4 x 4) of the reference camera's points in the camera.
    """

    valid: bool
    attempted: bool
    motion: np.ndarray
    inliers: np.ndarray
    singular: np.ndarray
    reason: str
    predicted: np.ndarray | None
    points_pose: np.ndarray | None = None


_Fit = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]
"""A successful fit: ``(motion, singular values, predicted pixels, points pose)``."""


class PoseEstimation:
    """Robust pose fits of ``VisualFeedback`` (a mixin: the reference data live on it)."""

    def _estimate(self, tracked: np.ndarray, ok: np.ndarray) -> PoseEstimate:
        """Robust pose of the observed robot from the tracked features."""
        opts = self.options
        n_ok = int(ok.sum())
        nan3 = np.full(3, np.nan)
        if n_ok < opts.min_inliers:
            return PoseEstimate(
                False,
                False,
                np.eye(4),
                np.zeros(len(ok), bool),
                nan3,
                f"only {n_ok} features tracked (need {opts.min_inliers})",
                None,
            )
        inliers = np.zeros(len(ok), dtype=bool)
        fit = self._homography_fit if opts.estimator == "homography" else self._pnp_fit
        found = fit(tracked, ok, inliers)
        if isinstance(found, PoseEstimate):
            return found
        motion, singular, predicted, points_pose = found
        if inliers.sum() < opts.min_inliers:
            return PoseEstimate(
                False,
                True,
                np.eye(4),
                inliers,
                singular,
                f"only {int(inliers.sum())} inliers",
                None,
            )
        return PoseEstimate(True, True, motion, inliers, singular, "", predicted, points_pose)

    def _homography_fit(
        self, tracked: np.ndarray, ok: np.ndarray, inliers: np.ndarray
    ) -> PoseEstimate | _Fit:
        """The paper's fit: a robust homography from the plane points, decomposed (Eqs. 12-15).

        Marks the inliers in ``inliers``; returns the fit, or the failed estimate.
        """
        opts = self.options
        idx = np.flatnonzero(ok)
        nan3 = np.full(3, np.nan)
        method = cv2.RANSAC if opts.method == "ransac" else cv2.LMEDS
        H, inl = cv2.findHomography(self.plane_points[ok], tracked[ok], method, opts.ransac_threshold_px)
        if H is None:
            return PoseEstimate(False, True, np.eye(4), inliers, nan3, "no homography found", None)
        inliers[idx] = inl.reshape(-1).astype(bool)
        T_cp, singular, passes = self._decomposer.decompose(H)
        motion = T_cp @ self._plane_ref_inv
        predicted = apply_homography(H, self.plane_points)
        if not passes:
            reason = f"singular values {np.round(singular, 3)} off 1 by more than 10 %"
            return PoseEstimate(False, True, np.eye(4), inliers, singular, reason, None)
        return motion, singular, predicted, None

    def _pnp_fit(self, tracked: np.ndarray, ok: np.ndarray, inliers: np.ndarray) -> PoseEstimate | _Fit:
        """PnP RANSAC on the reference points at their own depths, refined on the inliers.

        Marks the inliers in ``inliers``; returns the fit, or the failed estimate.
        """
        opts = self.options
        idx = np.flatnonzero(ok)
        nan3 = np.full(3, np.nan)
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
            return PoseEstimate(False, True, np.eye(4), inliers, nan3, "PnP failed", None)
        inliers[idx[inl.reshape(-1)]] = True
        rvec, tvec = cv2.solvePnPRefineLM(self.points_3d[inliers], tracked[inliers], self.K, None, rvec, tvec)
        T = make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
        motion = T @ self._plane_ref_inv
        proj, _ = cv2.projectPoints(self.points_3d, rvec, tvec, self.K, None)
        predicted = proj.reshape(-1, 2).astype(np.float32)
        return motion, singular, predicted, T
