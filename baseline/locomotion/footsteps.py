"""Footstep planning along a timed planar pelvis trajectory (Sec. 5, Fig. 9 of the paper).

Footprints alternate left and right, one per constant step time. Each footprint is placed where the
pelvis will be half a step after it lands, offset sideways by half the nominal foot spacing, then
clipped to the Nao's step limits relative to the stance foot. After the trajectory ends the planner
keeps stepping until both feet stand at their final footprints (the clipping may have left them
behind).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from baseline.errors import OptionsError, TrajectoryError
from envs.se2 import wrap_angles

LEFT = "left"
RIGHT = "right"


def side_sign(side: str) -> float:
    """+1 for the left foot, -1 for the right foot."""
    return 1.0 if side == LEFT else -1.0


def other_side(side: str) -> str:
    """The opposite foot."""
    return RIGHT if side == LEFT else LEFT


@dataclass(frozen=True)
class Footprint:
    """One planned foot placement on the floor.

    Attributes:
        side: ``"left"`` or ``"right"``.
        x: sole position [m].
        y: sole position [m].
        yaw: sole heading [rad].
        time: time at which the foot is down at this footprint (end of its step) [s].
    """

    side: str
    x: float
    y: float
    yaw: float
    time: float

    @property
    def pose(self) -> np.ndarray:
        """``(x, y, yaw)`` [m, m, rad]."""
        return np.array([self.x, self.y, self.yaw])


@dataclass(frozen=True)
class FootstepOptions:
    """Options of :class:`FootstepPlanner` (Nao H25 values, conservative for soft servos).

    Attributes:
        step_time: constant duration of one step, double support included [s].
        double_support_ratio: fraction of each step spent in double support.
        foot_spacing: nominal lateral distance between the two sole centres [m].
        min_spacing: smallest lateral distance between the soles (self-collision) [m].
        max_forward: longest step forward of the stance foot [m].
        max_backward: longest step backward [m].
        max_lateral: largest lateral step beyond ``foot_spacing`` [m].
        max_turn: largest outward turn of the swing foot relative to the stance foot [rad].
        max_turn_inward: largest inward turn (feet converging at the toes) [rad].
        initial_wait: double support before the first step [s]: the preview controller needs about
            its horizon to shift the CoM smoothly over the first stance foot.
        keep_steps: footprints kept unchanged on re-planning (the paper keeps 2).
        max_steps: safety bound on the number of footprints of one plan.
        tolerance: distance under which a foot counts as at its final footprint [m, rad].
    """

    step_time: float = 0.5
    double_support_ratio: float = 0.2
    foot_spacing: float = 0.10
    min_spacing: float = 0.085
    max_forward: float = 0.05
    max_backward: float = 0.035
    max_lateral: float = 0.035
    max_turn: float = 0.25
    max_turn_inward: float = 0.1
    initial_wait: float = 1.0
    keep_steps: int = 2
    max_steps: int = 2000
    tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if not 0.2 <= self.step_time <= 2.0:
            raise OptionsError(f"FootstepOptions.step_time must be in [0.2, 2] s, got {self.step_time}")
        if not 0.0 < self.double_support_ratio < 1.0:
            raise OptionsError(
                f"FootstepOptions.double_support_ratio must be in (0, 1), got {self.double_support_ratio}"
            )
        if not 0.0 < self.min_spacing <= self.foot_spacing:
            raise OptionsError(
                f"FootstepOptions needs 0 < min_spacing <= foot_spacing, got {self.min_spacing}, "
                f"{self.foot_spacing}"
            )
        for name in ("max_forward", "max_backward", "max_lateral", "max_turn", "max_turn_inward"):
            if getattr(self, name) <= 0.0:
                raise OptionsError(f"FootstepOptions.{name} must be > 0, got {getattr(self, name)}")
        if self.initial_wait < 0.0:
            raise OptionsError(f"FootstepOptions.initial_wait must be >= 0, got {self.initial_wait}")
        if self.keep_steps < 0 or self.max_steps < 1:
            raise OptionsError("FootstepOptions.keep_steps must be >= 0 and max_steps >= 1")


@dataclass(frozen=True)
class FootstepPlan:
    """Alternating footprints; the first two are the initial stance (left, right) at ``start_time``.

    Attributes:
        footprints: initial left, initial right, then one footprint per step in order.
        start_time: time at which the first step starts [s].
        step_time: duration of one step [s].
        double_support_ratio: fraction of a step spent in double support.
    """

    footprints: tuple[Footprint, ...]
    start_time: float
    step_time: float
    double_support_ratio: float

    @property
    def steps(self) -> tuple[Footprint, ...]:
        """The footprints that are stepped to (all but the initial stance)."""
        return self.footprints[2:]

    @property
    def end_time(self) -> float:
        """Time at which the last step is finished [s]."""
        return self.start_time + len(self.steps) * self.step_time

    def step_index(self, time: float) -> int:
        """Index into :attr:`steps` of the step in progress at ``time`` (may be out of range)."""
        return int(np.floor((time - self.start_time) / self.step_time))

    def last_of(self, side: str, before: int) -> Footprint:
        """Most recent footprint of ``side`` among ``footprints[:before]``."""
        fps = self.footprints
        for i in reversed(range(len(fps))[:before]):  # the slice's indices, not a copy of it
            if fps[i].side == side:
                return fps[i]
        raise TrajectoryError(f"no {side} footprint before index {before}")


def _interp_pose(times: np.ndarray, poses: np.ndarray, t: float, yaw: np.ndarray | None = None) -> np.ndarray:
    """The pose at ``t`` (clamped to the samples), yaw interpolated unwrapped (``yaw``: precomputed)."""
    t = min(max(float(t), float(times[0])), float(times[-1]))
    if yaw is None:
        yaw = np.unwrap(poses[:, 2])
    return np.array(
        [
            np.interp(t, times, poses[:, 0]),
            np.interp(t, times, poses[:, 1]),
            np.interp(t, times, yaw),
        ]
    )


def _check_trajectory(times: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(times, dtype=float)
    poses = np.asarray(poses, dtype=float)
    if times.ndim != 1 or poses.shape != (times.shape[0], 3) or times.shape[0] < 1:
        raise TrajectoryError(f"need times (N,) and poses (N, 3), got {times.shape} and {poses.shape}")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(poses))):
        raise TrajectoryError("the pelvis trajectory holds NaN or infinite values")
    if np.any(np.diff(times) <= 0.0):
        raise TrajectoryError("the trajectory times must be strictly increasing")
    return times, poses


def _moving_until(times: np.ndarray, poses: np.ndarray, tolerance: float) -> float:
    """Time of the last sample that differs from the final pose (``times[0]`` for a hold) [s]."""
    err = np.abs(poses - poses[-1])
    err[:, 2] = np.abs(wrap_angles(poses[:, 2] - poses[-1, 2]))
    moving = np.flatnonzero(np.max(err, axis=1) > tolerance)
    return float(times[min(moving[-1] + 1, len(times) - 1)]) if moving.size else float(times[0])


class FootstepPlanner:
    """Turns a timed pelvis trajectory into alternating footprints within the step limits.

    Args:
        options: planner options; defaults to :class:`FootstepOptions`.
    """

    def __init__(self, options: FootstepOptions | None = None) -> None:
        self.options = options if options is not None else FootstepOptions()

    def foot_under_pelvis(self, pelvis: np.ndarray, side: str) -> np.ndarray:
        """Nominal footprint ``(x, y, yaw)`` of ``side`` for a pelvis pose ``(x, y, yaw)``."""
        half = 0.5 * self.options.foot_spacing * side_sign(side)
        c, s = np.cos(pelvis[2]), np.sin(pelvis[2])
        return np.array([pelvis[0] - s * half, pelvis[1] + c * half, pelvis[2]])

    def clip(self, stance: Footprint, target: np.ndarray, side: str) -> np.ndarray:
        """Clip a swing-foot target ``(x, y, yaw)`` to the step limits around the stance foot."""
        o = self.options
        sign = side_sign(side)
        dyaw = float(wrap_angles(target[2] - stance.yaw))
        # Outward turns (left foot to the left) are the easy ones for the Nao's hip yaw-pitch.
        dyaw = min(max(float(dyaw * sign), -o.max_turn_inward), o.max_turn) * sign
        c, s = np.cos(stance.yaw), np.sin(stance.yaw)
        dx, dy = target[0] - stance.x, target[1] - stance.y
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        fwd = min(max(float(fwd), -o.max_backward), o.max_forward)
        lat = sign * min(max(float(sign * lat), o.min_spacing), o.foot_spacing + o.max_lateral)
        return np.array([stance.x + c * fwd - s * lat, stance.y + s * fwd + c * lat, stance.yaw + dyaw])

    def plan(
        self,
        times: np.ndarray,
        poses: np.ndarray,
        initial: tuple[np.ndarray, np.ndarray] | None = None,
        lead: str | None = None,
    ) -> FootstepPlan:
        """Plan the footprints of a whole trajectory.

        Args:
            times: sample times of the pelvis trajectory (N,) [s], strictly increasing.
            poses: pelvis ``(x, y, yaw)`` samples (N, 3) [m, m, rad].
            initial: current left and right footprints ``(x, y, yaw)``; by default the nominal
                stance under the first pelvis pose.
            lead: the foot that steps first (``"left"`` or ``"right"``); by default the one on
                the side the pelvis first moves or turns to.

        Returns:
            The plan; its first step starts ``options.initial_wait`` after ``times[0]``.

        Raises:
            TrajectoryError: on a malformed trajectory or when the feet cannot reach the end.
        """
        times, poses = _check_trajectory(times, poses)
        if lead not in (None, LEFT, RIGHT):
            raise TrajectoryError(f"lead must be None, {LEFT!r} or {RIGHT!r}, got {lead!r}")
        if initial is None:
            initial = (
                self.foot_under_pelvis(poses[0], LEFT),
                self.foot_under_pelvis(poses[0], RIGHT),
            )
        t0 = float(times[0]) + self.options.initial_wait
        start = (
            Footprint(LEFT, *map(float, initial[0]), time=t0),
            Footprint(RIGHT, *map(float, initial[1]), time=t0),
        )
        return self._extend(list(start), times, poses, t0, lead)

    def stand(self, left: np.ndarray, right: np.ndarray, time: float) -> FootstepPlan:
        """A plan without steps: both feet stay at ``left`` and ``right`` ``(x, y, yaw)``."""
        fps = (Footprint(LEFT, *map(float, left), time=time), Footprint(RIGHT, *map(float, right), time=time))
        o = self.options
        return FootstepPlan(fps, time, o.step_time, o.double_support_ratio)

    def replan(self, plan: FootstepPlan, times: np.ndarray, poses: np.ndarray, now: float) -> FootstepPlan:
        """Re-plan on a deformed trajectory, keeping the step in progress and the next ones.

        The footprints already stepped to, the one being stepped to at ``now`` and
        ``options.keep_steps`` more are kept unchanged (Sec. 5.2: the preview horizon is two steps).

        Args:
            plan: the plan being executed.
            times: sample times of the deformed pelvis trajectory (N,) [s].
            poses: deformed pelvis ``(x, y, yaw)`` samples (N, 3).
            now: current time [s].

        Returns:
            A plan with the same start time whose first footprints equal the kept ones.
        """
        times, poses = _check_trajectory(times, poses)
        current = max(plan.step_index(now), -1)
        keep = min(len(plan.footprints), 2 + current + 1 + self.options.keep_steps)
        return self._extend(list(plan.footprints[:keep]), times, poses, plan.start_time)

    def _extend(
        self,
        footprints: list[Footprint],
        times: np.ndarray,
        poses: np.ndarray,
        t0: float,
        lead: str | None = None,
    ) -> FootstepPlan:
        o = self.options
        yaw = np.unwrap(poses[:, 2])
        final = {
            side: self.foot_under_pelvis(_interp_pose(times, poses, times[-1], yaw), side)
            for side in (LEFT, RIGHT)
        }
        t_end = _moving_until(times, poses, o.tolerance)
        if len(footprints) == 2:
            side = lead if lead is not None else self._first_side(footprints, times, poses)
        else:
            side = other_side(footprints[-1].side)
        while True:
            k = len(footprints) - 2
            if self._done(footprints, final, t_end, t0):
                break
            if k >= o.max_steps:
                raise TrajectoryError(
                    f"the feet did not reach the end of the trajectory within {o.max_steps} steps"
                )
            t_land = t0 + (k + 1) * o.step_time
            pelvis = _interp_pose(times, poses, t_land + 0.5 * o.step_time, yaw)
            stance = next(fp for fp in reversed(footprints) if fp.side != side)
            target = self.clip(stance, self.foot_under_pelvis(pelvis, side), side)
            footprints.append(Footprint(side, *map(float, target), time=t_land))
            side = other_side(side)
        return FootstepPlan(tuple(footprints), t0, o.step_time, o.double_support_ratio)

    def _first_side(self, footprints: list[Footprint], times: np.ndarray, poses: np.ndarray) -> str:
        """Lead with the foot on the side the pelvis first moves or turns to (right by default)."""
        # Two steps into the walk (a trajectory may hold still until the first step).
        p0 = poses[0]
        p1 = _interp_pose(times, poses, times[0] + self.options.initial_wait + 2.0 * self.options.step_time)
        c, s = np.cos(p0[2]), np.sin(p0[2])
        lateral = -s * (p1[0] - p0[0]) + c * (p1[1] - p0[1])
        turn = float(wrap_angles(p1[2] - p0[2]))
        if abs(turn) > 1e-3:
            return LEFT if turn > 0 else RIGHT
        if abs(lateral) > 1e-4:
            return LEFT if lateral > 0 else RIGHT
        return RIGHT

    def _done(
        self, footprints: list[Footprint], final: dict[str, np.ndarray], t_end: float, t0: float
    ) -> bool:
        # Step as long as the trajectory still moves (it may come back to where it started).
        if t0 + (len(footprints) - 2) * self.options.step_time < t_end:
            return False
        for side, target in final.items():
            last = next(fp for fp in reversed(footprints) if fp.side == side)
            err = last.pose - target
            err[2] = float(wrap_angles(err[2]))
            if np.max(np.abs(err)) > self.options.tolerance:
                return False
        return True


def shift_plan(plan: FootstepPlan, start_time: float) -> FootstepPlan:
    """The same footprints with the timeline moved to start at ``start_time`` [s]."""
    dt = start_time - plan.start_time
    fps = tuple(replace(fp, time=fp.time + dt) for fp in plan.footprints)
    return replace(plan, footprints=fps, start_time=start_time)
