"""Odometry fusion (Sec. 3.2, Eqs. 6-7).

While the visual odometry is valid, the robot's pose comes from it and the correction between the
visual and the encoder odometry, ``T_v^r = T_v^o (T_r^o)^-1``, is kept up to date (Eq. 6). When the
visual odometry is lost at ``t_lost``, the last correction is applied to the encoder odometry,
``T_v^o(t) = T_v^r(t_lost) T_r^o(t)`` (Eq. 7). When it comes back in a new segment (a frame
unrelated to the previous one), the new segment is anchored where the fused pose is at that
instant, so the fused pose stays continuous.

Poses are planar ``(x, y, yaw)`` of the robot's chest frame on the ground [m, m, rad]; the visual
odometry's 3-D camera pose is brought to the chest with the camera's pose in the chest frame (from
the joint encoders and the robot model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.transforms import (
    Pose2D,
    check_transform,
    compose2d,
    invert,
    invert2d,
    pose2d_from_transform,
    transform_from_pose2d,
)
from baseline.perception.visual_odometry import VisualOdometryResult


@dataclass(frozen=True)
class FusionOptions:
    """Options of the odometry fusion.

    Attributes:
        use_visual: use the visual odometry at all (False: encoder odometry, re-based at the
            initial pose; the "no vision" baseline).
        reanchor: when to anchor the visual odometry's frame again at the fused pose:
            ``"recovery"`` on every return after a loss (the fused pose never jumps), or
            ``"new_segment"`` only when the visual odometry restarted in a new frame (Eq. 7 read
            literally: after a loss within the same segment the pose jumps back to the visual
            estimate, undoing the encoder drift accumulated during the loss).
        max_innovation: ``(translation [m], yaw [rad])``: a valid visual frame whose pose differs
            from the encoder prediction since the last visual frame by more than this counts as a
            loss (an innovation gate; the next consistent frame re-anchors), or None (Eq. 7 as in
            the paper: every valid frame is taken).
    """

    use_visual: bool = True
    reanchor: Literal["recovery", "new_segment"] = "recovery"
    max_innovation: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.max_innovation is not None and (
            len(self.max_innovation) != 2 or not all(v > 0 for v in self.max_innovation)
        ):
            raise PerceptionConfigError(
                f"max_innovation must be None or (translation > 0, yaw > 0), got {self.max_innovation!r}"
            )
        if self.reanchor not in ("recovery", "new_segment"):
            raise PerceptionConfigError(
                f"reanchor must be 'recovery' or 'new_segment', got {self.reanchor!r}"
            )


@dataclass(frozen=True)
class FusedPose:
    """The fused pose of one robot.

    Attributes:
        pose: fused chest pose in the map frame [m, m, rad].
        visual: the pose came from the visual odometry this step (Eq. 7, first case).
        correction: ``T_v^r`` as a planar pose (visual minus encoder, Eq. 6).
        reanchored: a new visual odometry segment was anchored this step.
    """

    pose: Pose2D
    visual: bool
    correction: Pose2D
    reanchored: bool


class OdometryFusion:
    """Fuses one robot's visual and encoder odometries (Eq. 7).

    Args:
        initial_pose: the robot's chest pose in the map frame at the first update [m, m, rad].
        options: options (defaults: :class:`FusionOptions`).
    """

    def __init__(
        self, initial_pose: Pose2D | tuple | np.ndarray, options: FusionOptions | None = None
    ) -> None:
        self.options = options if options is not None else FusionOptions()
        self._initial = _pose2d(initial_pose, "initial_pose")
        self._correction: Pose2D | None = None  # T_v^r
        self._anchor: np.ndarray | None = None  # pose of the current VO segment in the map
        self._segment: int | None = None
        self._was_valid = False

    def update(
        self,
        encoder_pose: Pose2D | tuple | np.ndarray,
        visual: VisualOdometryResult | None,
        camera_in_chest: np.ndarray,
    ) -> FusedPose:
        """Fuse one step.

        Args:
            encoder_pose: the encoder (leg) odometry's chest pose ``T_r^o`` [m, m, rad].
            visual: this step's visual odometry (None: no image this step).
            camera_in_chest: pose (4 x 4) of the OpenCV camera frame in the chest frame.

        Returns:
            The fused pose.
        """
        enc = _pose2d(encoder_pose, "encoder_pose")
        C = check_transform(camera_in_chest, "camera_in_chest")
        if self._correction is None:  # map frame = initial pose
            self._correction = compose2d(self._initial, invert2d(enc))
        predicted = compose2d(self._correction, enc)  # Eq. 7, second case
        if not self.options.use_visual or visual is None or not visual.valid:
            # A tick without an image is no loss (the camera runs slower than the control loop):
            # only an invalid frame is, and only then is the next valid frame a recovery.
            if visual is not None:
                self._was_valid = False
            return FusedPose(predicted, False, self._correction, False)
        T_vo = check_transform(visual.pose, "visual.pose")
        reanchored = False
        recovered = not self._was_valid and self.options.reanchor == "recovery"
        self._was_valid = True
        if self._anchor is None or visual.segment != self._segment or recovered:
            # anchor the segment so that its pose now equals the prediction (continuity)
            self._anchor = transform_from_pose2d(predicted) @ C @ invert(T_vo)
            self._segment = visual.segment
            reanchored = True
        fused = pose2d_from_transform(self._anchor @ T_vo @ invert(C))  # Eq. 7, first case
        gate = self.options.max_innovation
        if gate is not None and not reanchored:
            dyaw = math.remainder(fused.yaw - predicted.yaw, math.tau)
            if math.hypot(fused.x - predicted.x, fused.y - predicted.y) > gate[0] or abs(dyaw) > gate[1]:
                self._was_valid = False
                return FusedPose(predicted, False, self._correction, False)
        self._correction = compose2d(fused, invert2d(enc))  # Eq. 6
        return FusedPose(fused, True, self._correction, reanchored)


def _pose2d(pose: Pose2D | tuple | np.ndarray, name: str) -> Pose2D:
    arr = np.asarray(pose, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PerceptionInputError(f"{name} must be a finite (x, y, yaw), got {pose!r}")
    return Pose2D(float(arr[0]), float(arr[1]), float(arr[2]))
