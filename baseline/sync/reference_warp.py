"""The reference image warped to the last estimate, for Lucas-Kanade to track from.

``ReferenceWarp`` is a mixin of ``baseline.sync.visual_feedback.VisualFeedback`` (the reference
image, its dense depth points and the options live on it). With ``warp_reference`` the features
are tracked from the reference as the robot would look at the last valid estimate: moved by one
homography, or (``warp_model="depth"``) each robot pixel by the estimated pose at its own depth.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from baseline.sync.feedback_pose import PoseEstimate
from baseline.sync.homography import apply_homography


class Warp(NamedTuple):
    """How the reference moves to an estimate.

    Attributes:
        H: the homography (least squares) from the reference features to their prediction.
        points_pose: the depth warp's pose (4 x 4) of the reference camera's points in the
            current camera (None: the homography warp).
    """

    H: np.ndarray
    points_pose: np.ndarray | None


class ReferenceWarp:
    """The reference warp of ``VisualFeedback`` (a mixin: the reference data live on it)."""

    def _prediction_warp(self, est: PoseEstimate) -> Warp | None:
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
        return Warp(H, pose)

    def _warped_reference(self, warp: Warp, points: np.ndarray) -> np.ndarray:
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

    def _warped_points(self, warp: Warp) -> np.ndarray:
        """Where the reference features lie in the warped reference."""
        if warp.points_pose is None or self._dense is None:
            return apply_homography(warp.H, self.reference_points)
        T = warp.points_pose
        q = (self.points_3d @ T[:3, :3].T + T[:3, 3]) @ self.K.T
        return (q[:, :2] / q[:, 2:3]).astype(np.float32)
