"""Gait timeline of a footstep plan: support phases, swing-foot trajectories and the ZMP reference.

Every step of a :class:`~baseline.locomotion.footsteps.FootstepPlan` starts with a double-support
phase in which the ZMP moves linearly onto the new stance foot, then a single-support phase in which
the other foot swings to its footprint. The swing follows a quintic (zero velocity and acceleration
at both ends) in the plane and in yaw and a smooth bump ``16 h s^2 (1 - s)^2`` in height. Before the
first step and after the last one the ZMP rests at the midpoint of the soles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baseline.errors import OptionsError
from baseline.locomotion.footsteps import (
    LEFT,
    RIGHT,
    Footprint,
    FootstepPlan,
    other_side,
    side_sign,
)


@dataclass(frozen=True)
class GaitOptions:
    """Options of :class:`GaitTimeline`.

    Attributes:
        step_height: peak swing-foot clearance [m].
        zmp_inset: lateral shift of the single-support ZMP from the sole centre towards the other
        foot
            [m].
        zmp_forward: forward shift of the ZMP from the sole frame origin [m]; the Nao's sole frame
            sits under the ankle, 2 cm behind the centre of its FSR rectangle.
        settle_time: time after the last step over which the ZMP returns to the feet midpoint [s].
    """

    step_height: float = 0.015
    zmp_inset: float = 0.01
    zmp_forward: float = 0.02
    settle_time: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.step_height <= 0.08:
            raise OptionsError(f"GaitOptions.step_height must be in [0, 0.08] m, got {self.step_height}")
        if self.settle_time <= 0.0:
            raise OptionsError(f"GaitOptions.settle_time must be > 0 s, got {self.settle_time}")


@dataclass(frozen=True)
class GaitState:
    """The planned gait at one instant.

    Attributes:
        left: left sole ``(x, y, z, yaw)`` [m, rad].
        right: right sole ``(x, y, z, yaw)`` [m, rad].
        support: ``"double"``, ``"left"`` or ``"right"`` (the foot on the ground in single support).
        swing_phase: progress of the swing in [0, 1] (0 outside single support).
        zmp: reference ZMP (2,) [m].
        step: index into ``plan.steps`` of the step in progress (-1 before, len after).
    """

    left: np.ndarray
    right: np.ndarray
    support: str
    swing_phase: float
    zmp: np.ndarray
    step: int


def _quintic(s: float) -> float:
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def _zmp_on(fp: Footprint, options: GaitOptions) -> np.ndarray:
    c, s = np.cos(fp.yaw), np.sin(fp.yaw)
    inset = -side_sign(fp.side) * options.zmp_inset
    return np.array([fp.x + c * options.zmp_forward - s * inset, fp.y + s * options.zmp_forward + c * inset])


def _mid(a: Footprint, b: Footprint, options: GaitOptions) -> np.ndarray:
    return 0.5 * (_zmp_on(a, options) + _zmp_on(b, options))


def _sole(fp: Footprint, z: float = 0.0) -> np.ndarray:
    return np.array([fp.x, fp.y, z, fp.yaw])


class GaitTimeline:
    """Evaluates a footstep plan at any time.

    Args:
        plan: the footstep plan.
        options: timeline options; defaults to :class:`GaitOptions`.
    """

    def __init__(self, plan: FootstepPlan, options: GaitOptions | None = None) -> None:
        self.plan = plan
        self.options = options if options is not None else GaitOptions()

    @property
    def end_time(self) -> float:
        """Time at which the ZMP is back at the feet midpoint after the last step [s]."""
        return self.plan.end_time + self.options.settle_time

    def state(self, time: float) -> GaitState:
        """The planned feet, support and ZMP at ``time`` [s] (the ZMP from :meth:`zmp_at`)."""
        plan = self.plan
        fps = plan.footprints
        k = plan.step_index(time)
        n = len(plan.steps)
        zmp = self.zmp_at(time)
        if k < 0:
            return GaitState(_sole(fps[0]), _sole(fps[1]), "double", 0.0, zmp, -1)
        if k >= n:
            last_l, last_r = plan.last_of(LEFT, len(fps)), plan.last_of(RIGHT, len(fps))
            return GaitState(_sole(last_l), _sole(last_r), "double", 0.0, zmp, n)
        index = 2 + k
        target = fps[index]
        swing = target.side
        stance_side = other_side(swing)
        origin = plan.last_of(swing, index)
        tau = (time - plan.start_time - k * plan.step_time) / plan.step_time
        ds = plan.double_support_ratio
        feet = {stance_side: _sole(plan.last_of(stance_side, index))}
        if tau < ds:
            feet[swing] = _sole(origin)
            return GaitState(feet[LEFT], feet[RIGHT], "double", 0.0, zmp, k)
        s = (tau - ds) / (1.0 - ds)
        feet[swing] = self._swing(origin, target, s)
        return GaitState(feet[LEFT], feet[RIGHT], stance_side, s, zmp, k)

    def _swing(self, origin: Footprint, target: Footprint, s: float) -> np.ndarray:
        a = _quintic(s)
        dyaw = (target.yaw - origin.yaw + np.pi) % (2 * np.pi) - np.pi
        z = 16.0 * self.options.step_height * s * s * (1.0 - s) ** 2
        return np.array(
            [
                origin.x + a * (target.x - origin.x),
                origin.y + a * (target.y - origin.y),
                z,
                origin.yaw + a * dyaw,
            ]
        )

    def zmp_at(self, time: float) -> np.ndarray:
        """The reference ZMP at ``time`` [m] (what :meth:`state` reports, without the feet).

        The feet midpoint before the first step, shifting to the stance sole through each double
        support, on it through single support, and back to the midpoint over ``settle_time``
        after the last step.
        """
        plan, o = self.plan, self.options
        fps = plan.footprints
        k = plan.step_index(time)
        n = len(plan.steps)
        if k < 0:
            return _mid(fps[0], fps[1], o)
        if k >= n:
            last_l, last_r = plan.last_of(LEFT, len(fps)), plan.last_of(RIGHT, len(fps))
            if n == 0:
                return _mid(last_l, last_r, o)
            a = min(1.0, (time - plan.end_time) / o.settle_time)
            stance = plan.last_of(other_side(fps[-1].side), len(fps))
            return (1 - a) * _zmp_on(stance, o) + a * _mid(last_l, last_r, o)
        index = 2 + k
        swing = fps[index].side
        stance = plan.last_of(other_side(swing), index)
        tau = (time - plan.start_time - k * plan.step_time) / plan.step_time
        ds = plan.double_support_ratio
        zmp_stance = _zmp_on(stance, o)
        if tau < ds:
            origin = plan.last_of(swing, index)
            zmp_from = _mid(fps[0], fps[1], o) if k == 0 else _zmp_on(origin, o)
            a = tau / ds
            return (1 - a) * zmp_from + a * zmp_stance
        return zmp_stance

    def zmp_reference(self, t0: float, count: int, dt: float) -> np.ndarray:
        """ZMP reference sampled at ``t0 + i dt`` for ``i < count``, shape (count, 2) [m].

        :meth:`zmp_at` at every sample, evaluated on all of them at once with the same arithmetic
        (so the values are the same to the last bit).
        """
        plan, o = self.plan, self.options
        fps = plan.footprints
        n = len(plan.steps)
        times = t0 + np.arange(count) * dt
        k = np.floor((times - plan.start_time) / plan.step_time).astype(int)
        out = np.empty((count, 2))
        before = k < 0
        out[before] = _mid(fps[0], fps[1], o)
        after = k >= n
        if np.any(after):
            last_l, last_r = plan.last_of(LEFT, len(fps)), plan.last_of(RIGHT, len(fps))
            if n == 0:
                out[after] = _mid(last_l, last_r, o)
            else:
                a = np.minimum(1.0, (times[after] - plan.end_time) / o.settle_time)[:, None]
                stance = plan.last_of(other_side(fps[-1].side), len(fps))
                out[after] = (1 - a) * _zmp_on(stance, o) + a * _mid(last_l, last_r, o)
        ds = plan.double_support_ratio
        # The samples' times increase, so each step's samples are one run of rows.
        middle = np.unique(k[~before & ~after])
        starts = np.searchsorted(k, middle, side="left")
        ends = np.searchsorted(k, middle, side="right")
        for step, lo, hi in zip(middle.tolist(), starts.tolist(), ends.tolist(), strict=True):
            rows = slice(lo, hi)
            index = 2 + step
            swing = fps[index].side
            zmp_stance = _zmp_on(plan.last_of(other_side(swing), index), o)
            tau = (times[rows] - plan.start_time - step * plan.step_time) / plan.step_time
            origin = plan.last_of(swing, index)
            zmp_from = _mid(fps[0], fps[1], o) if step == 0 else _zmp_on(origin, o)
            a = (tau / ds)[:, None]
            out[rows] = np.where(tau[:, None] < ds, (1 - a) * zmp_from + a * zmp_stance, zmp_stance)
        return out
