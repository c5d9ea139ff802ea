"""Hand stabilisation (Sec. 4.1): hands held at a pose fixed relative to the planned trajectory.

The reference frame is the *planned* walking frame, the midpoint of the two planned soles with their
mean heading. It moves along the path but carries none of the lateral sway of the CoM, so hands
that keep their initial pose in it cancel the sway transmitted by the torso.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def planar_frame(x: float, y: float, yaw: float) -> pin.SE3:
    """SE3 of a floor-level frame at ``(x, y)`` with heading ``yaw``."""
    return pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, yaw), np.array([x, y, 0.0]))


def mid_feet_frame(left: np.ndarray, right: np.ndarray) -> pin.SE3:
    """Planned walking frame from the soles ``(x, y, z, yaw)``: their midpoint and mean heading."""
    yaw = float(np.arctan2(np.sin(left[3]) + np.sin(right[3]), np.cos(left[3]) + np.cos(right[3])))
    return planar_frame(0.5 * (left[0] + right[0]), 0.5 * (left[1] + right[1]), yaw)


class HandStabilizer:
    """Keeps both hands at their initial pose relative to the planned walking frame.

    Args:
        frame0: the planned walking frame at the start.
        left_hand: left hand pose at the start.
        right_hand: right hand pose at the start.
    """

    def __init__(self, frame0: pin.SE3, left_hand: pin.SE3, right_hand: pin.SE3) -> None:
        self.left_rel = frame0.actInv(left_hand)
        self.right_rel = frame0.actInv(right_hand)
        self.pivot = 0.5 * (self.left_rel.translation + self.right_rel.translation)[:2]
        """Midpoint of the hands in the walking frame ``(x, y)`` [m]: the table turns about it."""

    def targets(self, frame: pin.SE3) -> tuple[pin.SE3, pin.SE3]:
        """Hand targets (left, right) for the planned frame ``frame`` of this tick."""
        return frame.act(self.left_rel), frame.act(self.right_rel)

    @staticmethod
    def twist(frame: pin.SE3, frame_next: pin.SE3, point: np.ndarray, dt: float) -> np.ndarray:
        """World-aligned velocity (6,) of a point rigidly attached to the moving planned frame."""
        v = np.empty(6)
        omega = pin.log3(frame_next.rotation @ frame.rotation.T) / dt
        lin = (frame_next.translation - frame.translation) / dt
        r = np.asarray(point) - frame.translation
        v[0] = lin[0] + (omega[1] * r[2] - omega[2] * r[1])  # lin + omega x r
        v[1] = lin[1] + (omega[2] * r[0] - omega[0] * r[2])
        v[2] = lin[2] + (omega[0] * r[1] - omega[1] * r[0])
        v[3:] = omega
        return v
