"""Turning both heads through a list of yaw angles while the pair stands (mapping beside it)."""

from __future__ import annotations

from typing import Any

from envs.robot import JOINT_NAMES

HEAD_YAW = JOINT_NAMES.index("HeadYaw")
"""The head yaw's index in the controllers' posture reference."""


class HeadScan:
    """Both robots look at each angle in turn, ``dwell`` seconds each, then back at the nominal.

    The controllers' posture references carry the heads' yaw; the mapper and the odometry take
    the camera from the encoders as always.

    Args:
        angles: head yaw angles from the nominal [rad].
        dwell: time at each angle and back at the nominal [s].
        nominal: per robot, the head yaw reference when not scanning [rad].
    """

    def __init__(self, angles: tuple[float, ...], dwell: float, nominal: dict[str, float]) -> None:
        self.angles = tuple(angles)
        self.dwell = dwell
        self.nominal = dict(nominal)
        self.start: float | None = None

    @property
    def active(self) -> bool:
        """Whether a scan is under way."""
        return self.start is not None

    def begin(self, now: float) -> float:
        """Starts a scan at ``now`` [s]; returns when it ends (back at the nominal) [s]."""
        self.start = now
        return now + self.dwell * (len(self.angles) + 1)

    def aim(self, now: float, walkers: dict[str, Any]) -> None:
        """Sets this tick's head yaw references in the controllers' postures (nothing idle)."""
        if self.start is None:
            return
        k = int((now - self.start) / self.dwell)
        yaw = float(self.angles[k]) if k < len(self.angles) else 0.0
        for a, walker in walkers.items():
            walker.posture[HEAD_YAW] = self.nominal[a] + yaw
        if k > len(self.angles):
            self.start = None
