"""RGB-D visual odometry with OpenCV (the role RTAB-Map's odometry plays in Sec. 3).

Frame-to-keyframe: GFTT corners with a valid depth are lifted to 3-D in a keyframe; Lucas-Kanade
tracks them frame to frame; PnP RANSAC between the keyframe's 3-D points and their tracked pixels
gives the camera pose. A new keyframe is taken when too few points remain. The odometry reports
itself lost, honestly, when there are too few features with depth (a plain floor), too few PnP
inliers, or an implausibly large motion between two frames (fast motion, a wrong solution); the
next frame then starts a new *segment* whose frame is unrelated to the previous one (like an
RTAB-Map odometry reset), and :class:`~baseline.perception.fusion.OdometryFusion` re-anchors it.

Camera frames follow OpenCV (x right, y down, z forward); depth is planar depth along z [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from baseline.perception._odometry_kernels import refine_pose_with_depth
from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.images import to_grey
from baseline.perception.transforms import invert, make_transform


@dataclass(frozen=True)
class VisualOdometryOptions:
    """Options of the RGB-D visual odometry.

    Attributes:
        max_features: GFTT corners detected per keyframe.
        quality_level: GFTT quality level.
        min_distance_px: GFTT minimum distance between corners [px].
        min_depth: nearest usable depth [m].
        max_depth: farthest usable depth [m] (the Xtion's range ends at about 3.5 m).
        lk_window_px: Lucas-Kanade window side [px].
        lk_levels: Lucas-Kanade pyramid levels.
        lk_max_error: largest Lucas-Kanade residual of a kept track.
        ransac_threshold_px: PnP RANSAC reprojection threshold [px].
        min_inliers: fewest PnP inliers (and keyframe corners) for a valid pose.
        keyframe_inliers: take a new keyframe when the inliers drop below this.
        max_step_translation: largest camera translation between two frames [m].
        max_step_rotation: largest camera rotation between two frames [rad].
        keep_landmarks: a new keyframe keeps the PnP inliers still tracked with the 3-D points
            they were first lifted to (frame-to-map, as RTAB-Map's default odometry), and detects
            new corners only away from them; off: every keyframe lifts all its points again from
            its own depth and estimated pose, so each keyframe's pose error is frozen into the
            next (frame-to-keyframe).
        lk_backward_px: track each point back from the new frame to the previous one and drop
            it when it comes back more than this far from where it started [px] (the
            forward-backward check against Lucas-Kanade drift, which adds up over a long-lived
            track); None: no check.
        depth_weight: refine each pose on the PnP inliers against the current frame's depth as
            well as their pixels (Gauss-Newton; a point's depth residual counts
            ``depth_weight * f * (z - z_measured) / z_measured``, the pixels it would move by were
            the depth as precise as the image; Huber beyond 1 px): narrow-field PnP confuses a
            yaw with a sideways step (both slide the image) and drifts at the frames with few
            inliers, where keyframes are taken; the depth tells them apart. None: PnP's own
            reprojection refinement only.
    """

    max_features: int = 500
    quality_level: float = 0.005
    min_distance_px: float = 8.0
    min_depth: float = 0.25
    max_depth: float = 3.5
    lk_window_px: int = 21
    lk_levels: int = 3
    lk_max_error: float = 30.0
    ransac_threshold_px: float = 2.0
    min_inliers: int = 25
    keyframe_inliers: int = 50
    max_step_translation: float = 0.08
    max_step_rotation: float = 0.25
    keep_landmarks: bool = False
    lk_backward_px: float | None = None
    depth_weight: float | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.min_depth < self.max_depth:
            raise PerceptionConfigError(
                f"need 0 < min_depth < max_depth, got {self.min_depth}, {self.max_depth}"
            )
        if self.min_inliers < 6 or self.keyframe_inliers < self.min_inliers:
            raise PerceptionConfigError(
                "need min_inliers >= 6 and keyframe_inliers >= min_inliers, got "
                f"{self.min_inliers}, {self.keyframe_inliers}"
            )
        if self.lk_backward_px is not None and not self.lk_backward_px > 0:
            raise PerceptionConfigError(f"lk_backward_px must be None or > 0 px, got {self.lk_backward_px}")
        if self.depth_weight is not None and not self.depth_weight > 0:
            raise PerceptionConfigError(f"depth_weight must be None or > 0, got {self.depth_weight}")
        if self.max_step_translation <= 0 or self.max_step_rotation <= 0:
            raise PerceptionConfigError("max_step_translation and max_step_rotation must be > 0")
        if not 0.0 < self.quality_level < 1.0 or self.max_features < self.min_inliers:
            raise PerceptionConfigError(
                f"quality_level must be in (0, 1) and max_features >= min_inliers, got "
                f"{self.quality_level}, {self.max_features}"
            )


@dataclass(frozen=True)
class VisualOdometryResult:
    """One frame of visual odometry.

    Attributes:
        valid: the pose is trustworthy.
        pose: camera pose in the current segment's frame (4 x 4) (the last valid one if lost).
        segment: index of the segment (starts at 0, +1 after each loss).
        n_tracked: points tracked into this frame.
        n_inliers: PnP inliers (keyframe corners on a keyframe frame).
        keyframe: this frame started a new keyframe.
        reason: why the frame is not valid ("" when valid).
    """

    valid: bool
    pose: np.ndarray
    segment: int
    n_tracked: int
    n_inliers: int
    keyframe: bool
    reason: str


class VisualOdometry:
    """RGB-D visual odometry of one head camera.

    Args:
        K: camera intrinsics (3 x 3) [px].
        options: options (defaults: :class:`VisualOdometryOptions`).
    """

    def __init__(self, K: np.ndarray, options: VisualOdometryOptions | None = None) -> None:
        self.options = options if options is not None else VisualOdometryOptions()
        K = np.asarray(K, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise PerceptionInputError(f"K must be a finite 3x3 matrix, got shape {K.shape}")
        self.K = K
        self._K_inv = np.linalg.inv(K)
        self._segment = -1
        self._lost = True
        self._pose = np.eye(4)
        self._kf_pose = np.eye(4)
        self._kf_points = np.zeros((0, 3))
        self._pts = np.zeros((0, 2), np.float32)
        self._prev: np.ndarray | None = None
        self.last_result: VisualOdometryResult | None = None
        """The result of the last :meth:`update` (None before the first)."""

    def update(
        self, image: np.ndarray, depth: np.ndarray, mask: np.ndarray | None = None
    ) -> VisualOdometryResult:
        """Process one RGB-D frame.

        Args:
            image: RGB (H, W, 3) or grey (H, W) uint8 image.
            depth: planar depth (H, W) [m], aligned with ``image``.
            mask: optional (H, W) bool, True where features may be taken (e.g. the other robot
                and the table masked out).

        Returns:
            The camera pose and whether it is valid.
        """
        grey = to_grey(image)
        depth = np.asarray(depth, dtype=np.float32)
        if depth.shape != grey.shape:
            raise PerceptionInputError(f"depth {depth.shape} and image {grey.shape} sizes differ")
        if self._lost:
            self.last_result = self._start_segment(grey, depth, mask)
        else:
            self.last_result = self._track(grey, depth, mask)
        return self.last_result

    def _start_segment(
        self, grey: np.ndarray, depth: np.ndarray, mask: np.ndarray | None
    ) -> VisualOdometryResult:
        n = self._new_keyframe(grey, depth, mask, np.eye(4))
        if n < self.options.min_inliers:
            self._prev = None
            return self._result(False, 0, n, False, f"only {n} features with depth (plain view?)")
        self._segment += 1
        self._lost = False
        self._pose = np.eye(4)
        return self._result(True, n, n, True, "")

    def _new_keyframe(
        self,
        grey: np.ndarray,
        depth: np.ndarray,
        mask: np.ndarray | None,
        pose: np.ndarray,
        kept: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> int:
        """Detect corners with valid depth; make them the keyframe. Returns their number.

        ``kept`` = (pixels (N, 2), points (N, 3) in the new keyframe's frame [m]): landmarks
        carried over; new corners are detected only ``min_distance_px`` away from them.
        """
        opts = self.options
        valid = (depth > opts.min_depth) & (depth < opts.max_depth) & np.isfinite(depth)
        if mask is not None:
            valid &= np.asarray(mask, dtype=bool)
        detect = valid.astype(np.uint8) * 255
        kept_pts, kept_xyz = kept if kept is not None else (np.zeros((0, 2)), np.zeros((0, 3)))
        radius = max(int(round(opts.min_distance_px)), 1)
        for u, v in np.round(kept_pts).astype(int):
            cv2.circle(detect, (int(u), int(v)), radius, 0, -1)
        wanted = opts.max_features - len(kept_pts)
        corners = None
        if wanted > 0:
            corners = cv2.goodFeaturesToTrack(
                grey,
                maxCorners=wanted,
                qualityLevel=opts.quality_level,
                minDistance=opts.min_distance_px,
                mask=detect,
            )
        pts = np.zeros((0, 2)) if corners is None else corners.reshape(-1, 2)
        z = _sample_depth(depth, pts)
        good = self._usable_depth(z)
        pts, z = pts[good], z[good]
        rays = np.column_stack([pts, np.ones(len(pts))]) @ self._K_inv.T
        self._kf_points = np.concatenate([kept_xyz, rays * z[:, None]])
        self._pts = np.concatenate([kept_pts, pts]).astype(np.float32)
        self._kf_pose = pose.copy()
        self._prev = grey
        return len(self._pts)

    def _track(  # long: one frame: track, check, solve, keyframe
        self,
        grey: np.ndarray,
        depth: np.ndarray,
        mask: np.ndarray | None,
    ) -> VisualOdometryResult:
        opts = self.options
        win = (opts.lk_window_px, opts.lk_window_px)
        nxt, status, err = cv2.calcOpticalFlowPyrLK(
            self._prev, grey, self._pts.reshape(-1, 1, 2), None, winSize=win,
            maxLevel=opts.lk_levels,
        )  # fmt: skip
        nxt = nxt.reshape(-1, 2)
        h, w = grey.shape
        ok = (
            (status.reshape(-1) == 1)
            & (err.reshape(-1) <= opts.lk_max_error)
            & (nxt[:, 0] >= 0) & (nxt[:, 0] <= w - 1) & (nxt[:, 1] >= 0) & (nxt[:, 1] <= h - 1)
        )  # fmt: skip
        if opts.lk_backward_px is not None:
            ok &= self._tracks_back(grey, nxt, ok)
        n_tracked = int(ok.sum())
        if n_tracked < opts.min_inliers:
            return self._lose(n_tracked, 0, f"only {n_tracked} points tracked")
        T_kf_inv = invert(self._pose) @ self._kf_pose  # keyframe in the previous camera frame
        rvec0, _ = cv2.Rodrigues(T_kf_inv[:3, :3])
        found, rvec, tvec, inl = cv2.solvePnPRansac(
            self._kf_points[ok], nxt[ok].astype(np.float64), self.K, None,
            rvec=rvec0.copy(), tvec=T_kf_inv[:3, 3].reshape(3, 1).copy(), useExtrinsicGuess=True,
            reprojectionError=opts.ransac_threshold_px, iterationsCount=100,
        )  # fmt: skip
        n_inl = 0 if (not found or inl is None) else len(inl)
        if n_inl < opts.min_inliers:
            return self._lose(n_tracked, n_inl, f"only {n_inl} PnP inliers")
        idx = np.flatnonzero(ok)[inl.reshape(-1)]
        rvec, tvec = cv2.solvePnPRefineLM(
            self._kf_points[idx], nxt[idx].astype(np.float64), self.K, None, rvec, tvec
        )
        T_cam_kf = make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
        if opts.depth_weight is not None:
            T_cam_kf = self._refine_with_depth(T_cam_kf, self._kf_points[idx], nxt[idx], depth)
        pose = self._kf_pose @ invert(T_cam_kf)
        step = invert(self._pose) @ pose
        angle = float(np.arccos(np.clip(0.5 * (np.trace(step[:3, :3]) - 1.0), -1.0, 1.0)))
        moved = float(np.linalg.norm(step[:3, 3]))
        if moved > opts.max_step_translation or angle > opts.max_step_rotation:
            return self._lose(n_tracked, n_inl, "implausibly fast motion between two frames")
        self._pose = pose
        keep = np.zeros(len(ok), dtype=bool)
        keep[idx] = True
        if n_inl < opts.keyframe_inliers:
            kept = None
            if opts.keep_landmarks:  # the inliers' 3-D points, moved into the new keyframe
                to_new = invert(pose) @ self._kf_pose
                xyz = self._kf_points[keep] @ to_new[:3, :3].T + to_new[:3, 3]
                kept = (nxt[keep].astype(float), xyz)
            n = self._new_keyframe(grey, depth, mask, pose, kept)
            if n < opts.min_inliers:
                return self._lose(n_tracked, n_inl, f"only {n} features with depth")
            return self._result(True, n_tracked, n_inl, True, "")
        self._kf_points, self._pts = self._kf_points[keep], nxt[keep].astype(np.float32)
        self._prev = grey
        return self._result(True, n_tracked, n_inl, False, "")

    def _tracks_back(self, grey: np.ndarray, nxt: np.ndarray, found: np.ndarray) -> np.ndarray:
        """The forward-backward check: which points come back within ``lk_backward_px`` [px].

        Only the points kept forward (``found``) are tracked back: Lucas-Kanade tracks each point
        on its own, so the others change nothing.
        """
        opts = self.options
        out = np.zeros(len(nxt), dtype=bool)
        idx = np.flatnonzero(found)
        if len(idx) == 0:
            return out
        win = (opts.lk_window_px, opts.lk_window_px)
        back, status_b, _ = cv2.calcOpticalFlowPyrLK(
            grey, self._prev, np.ascontiguousarray(nxt[idx]).reshape(-1, 1, 2), None, winSize=win,
            maxLevel=opts.lk_levels,
        )  # fmt: skip
        drift = np.linalg.norm(back.reshape(-1, 2) - self._pts[idx], axis=1)
        out[idx] = (status_b.reshape(-1) == 1) & (drift <= opts.lk_backward_px)
        return out

    def _refine_with_depth(
        self, T: np.ndarray, points: np.ndarray, pixels: np.ndarray, depth: np.ndarray
    ) -> np.ndarray:
        """Gauss-Newton on pixels and measured depths (``depth_weight``); returns ``T_cam_kf``.

        Args:
            T: the keyframe in the current camera frame from PnP (4 x 4).
            points: (N, 3) keyframe points [m].
            pixels: (N, 2) their tracked pixels in the current frame [px].
            depth: the current frame's planar depth (H, W) [m].
        """
        opts = self.options
        z_meas = _sample_depth(depth, pixels)
        has_z = self._usable_depth(z_meas)
        if has_z.sum() < opts.min_inliers:
            return T
        z_meas = np.where(has_z, z_meas, 1.0)
        gain = opts.depth_weight * self.K[0, 0] * has_z / z_meas  # depth residual per metre, in pixels
        intrinsics = np.array([self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]])
        R, t = refine_pose_with_depth(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]),
                                      np.ascontiguousarray(points, dtype=float),
                                      np.ascontiguousarray(pixels, dtype=float), z_meas, gain, intrinsics,
                                      6)  # fmt: skip
        return make_transform(R, t)

    def _usable_depth(self, z: np.ndarray) -> np.ndarray:
        """Where sampled depths [m] are finite and within ``min_depth`` .. ``max_depth``."""
        return np.isfinite(z) & (z > self.options.min_depth) & (z < self.options.max_depth)

    def _lose(self, n_tracked: int, n_inliers: int, reason: str) -> VisualOdometryResult:
        self._lost = True
        self._prev = None
        return self._result(False, n_tracked, n_inliers, False, reason)

    def _result(
        self, valid: bool, n_tracked: int, n_inliers: int, keyframe: bool, reason: str
    ) -> VisualOdometryResult:
        return VisualOdometryResult(
            valid=valid,
            pose=self._pose.copy(),
            segment=max(self._segment, 0),
            n_tracked=n_tracked,
            n_inliers=n_inliers,
            keyframe=keyframe,
            reason=reason,
        )


def _sample_depth(depth: np.ndarray, pts: np.ndarray, max_step: float = 0.05) -> np.ndarray:
    """Bilinear depth at sub-pixel points [m]; NaN across a depth edge (neighbours > max_step)."""
    h, w = depth.shape
    x = np.clip(pts[:, 0], 0, w - 1.001)
    y = np.clip(pts[:, 1], 0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    d00, d01 = depth[y0, x0], depth[y0, x0 + 1]
    d10, d11 = depth[y0 + 1, x0], depth[y0 + 1, x0 + 1]
    quad = np.stack([d00, d01, d10, d11]).astype(float)
    with np.errstate(invalid="ignore"):
        z = (d00 * (1 - fx) + d01 * fx) * (1 - fy) + (d10 * (1 - fx) + d11 * fx) * fy
        edge = (quad.max(axis=0) - quad.min(axis=0)) > max_step
    z = z.astype(float)
    z[edge | ~np.all(np.isfinite(quad), axis=0)] = np.nan
    return z
