"""Timed trajectory of a lattice path, for the walking stage."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from baseline.planning.errors import InvalidOptions
from baseline.planning.footprint import (
    FootprintOptions,
    config_from_pair_pose,
    config_to_state5,
    system_poses,
)
from baseline.planning.lattice import PrimitiveTable
from envs.se2 import wrap_angles


class DiscreteState(NamedTuple):
    """A lattice state: robot 1's cell, its heading index and the relative-angle indices.

    Attributes:
        col: cell column (x index) of robot 1's pelvis.
        row: cell row (y index) of robot 1's pelvis.
        heading: heading index ``k`` of robot 1 (``theta_r1 = k * 2 pi / K``).
        rel_ob: ``a``, table yaw relative to robot 1 [heading steps].
        rel_r2: ``b``, robot 2 relative to the table [heading steps].
    """

    col: int
    row: int
    heading: int
    rel_ob: int
    rel_r2: int


@dataclass(frozen=True)
class TrajectoryOptions:
    """Speed limits used to time a path.

    Attributes:
        v1_max: robot 1's largest pelvis speed [m/s].
        v2_max: robot 2's largest pelvis speed [m/s].
        omega_max: largest yaw rate of either robot [rad/s].
        lateral_max: largest sideways speed of either robot in its own frame [m/s]: a biped's
            sideways stride is short (the Nao's walking stage: 3.5 cm per two 0.5 s steps, so
            0.035 m/s at most); sideways translations, rotations about the table centre and pivots
            move the robots sideways.
        dt: largest sample interval [s].
    """

    v1_max: float = 0.05
    v2_max: float = 0.05
    omega_max: float = 0.2
    lateral_max: float = 0.025
    dt: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v1_max", "v2_max", "omega_max", "lateral_max", "dt"):
            if not getattr(self, name) > 0.0:
                raise InvalidOptions(f"TrajectoryOptions.{name} must be > 0")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed trajectory of the system.

    Attributes:
        times: sample times from the start ``(N,)`` [s].
        states: 5-D states of Eq. 2 ``(N, 5)``: x_r1, y_r1 [m], theta_r1, theta_ob, theta_r2 [rad].
        configs: the same as configurations ``(N, 5)`` (relative angles, see ``footprint``).
        robot1: robot 1's pelvis pose ``(N, 3)`` (x [m], y [m], yaw [rad]).
        robot2: robot 2's pelvis pose ``(N, 3)``.
        table: table-centre pose ``(N, 3)``.
        labels: label of the primitive executed from each sample on (the last repeats).
        waypoint_indices: sample index of each lattice state of the path ``(M,)``.
        lattice_states: the lattice states of the path (``M``).
        primitives: primitive labels between consecutive lattice states (``M - 1``).
    """

    times: np.ndarray
    states: np.ndarray
    configs: np.ndarray
    robot1: np.ndarray
    robot2: np.ndarray
    table: np.ndarray
    labels: tuple[str, ...]
    waypoint_indices: np.ndarray
    lattice_states: tuple[DiscreteState, ...]
    primitives: tuple[str, ...]

    @property
    def duration(self) -> float:
        """Execution time [s]."""
        return float(self.times[-1]) if self.times.size else 0.0

    @property
    def table_path_length(self) -> float:
        """Length of the table centre's path [m]."""
        return float(np.sum(np.hypot(*np.diff(self.table[:, :2], axis=0).T)))

    @property
    def robot1_path_length(self) -> float:
        """Length of robot 1's pelvis path [m]."""
        return float(np.sum(np.hypot(*np.diff(self.robot1[:, :2], axis=0).T)))

    def __len__(self) -> int:
        return int(self.times.size)


def state_config(state: DiscreteState, table: PrimitiveTable, origin: tuple[float, float]) -> np.ndarray:
    """Continuous configuration ``(5,)`` of a lattice state (robot 1 at its cell centre)."""
    res = table.options.resolution
    dth = table.options.heading_step
    return np.array(
        [
            origin[0] + (state.col + 0.5) * res,
            origin[1] + (state.row + 0.5) * res,
            state.heading * dth,
            state.rel_ob * dth,
            state.rel_r2 * dth,
        ]
    )


def _duration(cfg: np.ndarray, footprint: FootprintOptions, options: TrajectoryOptions) -> float:
    poses = system_poses(cfg, footprint)
    d1 = float(np.sum(np.hypot(*np.diff(poses.robot1[:, :2], axis=0).T)))
    d2 = float(np.sum(np.hypot(*np.diff(poses.robot2[:, :2], axis=0).T)))
    yaw1 = np.unwrap(poses.robot1[:, 2])
    yaw2 = np.unwrap(poses.robot2[:, 2])
    turn = max(float(np.sum(np.abs(np.diff(yaw1)))), float(np.sum(np.abs(np.diff(yaw2)))))
    side = max(_sideways(poses.robot1), _sideways(poses.robot2))
    return max(
        d1 / options.v1_max, d2 / options.v2_max, turn / options.omega_max, side / options.lateral_max, 1e-3
    )


def _sideways(poses: np.ndarray) -> float:
    """Distance travelled along the robot's own lateral axis over a sampled path [m]."""
    step = np.diff(poses[:, :2], axis=0)
    unwrapped = np.unwrap(poses[:, 2])
    yaw = 0.5 * (unwrapped[1:] + unwrapped[:-1])
    return float(np.sum(np.abs(-np.sin(yaw) * step[:, 0] + np.cos(yaw) * step[:, 1])))


def time_path(
    states: list[DiscreteState],
    primitives: list[int],
    table: PrimitiveTable,
    origin: tuple[float, float],
    options: TrajectoryOptions | None = None,
    t0: float = 0.0,
) -> Trajectory:
    """Sample a lattice path in time at the speed limits.

    Args:
        states: lattice states of the path (``M >= 1``).
        primitives: primitive index between consecutive states (``M - 1``).
        table: primitive table of the lattice.
        origin: costmap origin [m].
        options: speed limits and sample interval.
        t0: time of the first sample [s].

    Returns:
        The timed trajectory; each primitive takes the time of its slowest part.
    """
    options = options if options is not None else TrajectoryOptions()
    cfgs = [state_config(states[0], table, origin)[None, :]]
    times = [np.array([t0])]
    labels: list[str] = []
    waypoints = [0]
    t = t0
    count = 1
    for m, p in enumerate(primitives):
        start = state_config(states[m], table, origin)
        fine = table.motion(p, start, np.linspace(0.0, 1.0, 41))
        duration = _duration(fine, table.footprint, options)
        n = max(1, int(math.ceil(duration / options.dt)))
        phase = np.arange(1, n + 1) / n
        cfgs.append(table.motion(p, start, phase))
        times.append(t + phase * duration)
        labels += [table.labels[table.label[p]]] * n
        t += duration
        count += n
        waypoints.append(count - 1)
    labels.append(labels[-1] if labels else "hold")
    configs = np.concatenate(cfgs)
    poses = system_poses(configs, table.footprint)
    return Trajectory(
        times=np.concatenate(times),
        states=config_to_state5(configs, table.footprint),
        configs=configs,
        robot1=poses.robot1,
        robot2=poses.robot2,
        table=poses.table,
        labels=tuple(labels),
        waypoint_indices=np.asarray(waypoints, dtype=np.int64),
        lattice_states=tuple(states),
        primitives=tuple(table.labels[table.label[p]] for p in primitives),
    )


def direct_trajectory(
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    footprint: FootprintOptions,
    options: TrajectoryOptions | None = None,
) -> Trajectory:
    """The table pose interpolated straight from ``start`` to ``goal``, nominal grasp, timed.

    Off the lattice: for the last few centimetres that the lattice's cells and headings cannot
    express (the pair stopped short of the goal). The caller checks it against the costmap.

    Args:
        start: table-centre pose ``(x [m], y [m], yaw [rad])``.
        goal: table-centre pose to reach.
        footprint: system dimensions.
        options: speed limits and sample interval.

    Returns:
        The trajectory (no lattice states; one primitive labelled ``"direct"``).
    """
    options = options if options is not None else TrajectoryOptions()
    a = np.asarray(start, dtype=float)
    b = np.asarray(goal, dtype=float).copy()
    b[2] = a[2] + float(wrap_angles(b[2] - a[2]))

    def configs_at(phase: np.ndarray) -> np.ndarray:
        tables = a + phase[:, None] * (b - a)
        return np.array([config_from_pair_pose(t, footprint) for t in tables])

    duration = _duration(configs_at(np.linspace(0.0, 1.0, 41)), footprint, options)
    n = max(1, int(math.ceil(duration / options.dt)))
    phase = np.arange(n + 1) / n
    configs = configs_at(phase)
    poses = system_poses(configs, footprint)
    return Trajectory(
        times=phase * duration,
        states=config_to_state5(configs, footprint),
        configs=configs,
        robot1=poses.robot1,
        robot2=poses.robot2,
        table=poses.table,
        labels=("direct",) * (n + 1),
        waypoint_indices=np.array([0, n], dtype=np.int64),
        lattice_states=(),
        primitives=("direct",),
    )


def concatenate(prefix: Trajectory, until: int, suffix: Trajectory) -> Trajectory:
    """Keep ``prefix`` up to sample ``until`` (a waypoint) and append ``suffix`` after it.

    Args:
        prefix: the trajectory being executed.
        until: index of a waypoint of ``prefix``; the suffix must start at its state.
        suffix: the new trajectory, timed from ``prefix.times[until]``.

    Returns:
        The spliced trajectory.
    """
    m = int(np.searchsorted(prefix.waypoint_indices, until))
    if m >= prefix.waypoint_indices.size or prefix.waypoint_indices[m] != until:
        raise InvalidOptions(f"sample {until} is not a waypoint of the trajectory")
    sl = slice(0, until)

    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a[sl], b])

    return Trajectory(
        times=cat(prefix.times, suffix.times),
        states=cat(prefix.states, suffix.states),
        configs=cat(prefix.configs, suffix.configs),
        robot1=cat(prefix.robot1, suffix.robot1),
        robot2=cat(prefix.robot2, suffix.robot2),
        table=cat(prefix.table, suffix.table),
        labels=prefix.labels[:until] + suffix.labels,
        waypoint_indices=np.concatenate([prefix.waypoint_indices[:m], suffix.waypoint_indices + until]),
        lattice_states=prefix.lattice_states[:m] + suffix.lattice_states,
        primitives=prefix.primitives[:m] + suffix.primitives,
    )
