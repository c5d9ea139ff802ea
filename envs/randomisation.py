"""Per-episode randomisation of ``cotransport_v1``, drawn from the reset seed's generator.

Everything an episode draws at reset (fault ranges, the start offset, the posture offset) is drawn
here, in a fixed order, from the one generator ``reset(seed=...)`` seeds: the same seed gives the
same episode, and another seed another draw.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from envs.config import FaultOptions, bounds, is_range

_ENTRY_FIELDS = ("camera_blackouts", "foot_slip", "moved_obstacles", "pushes")


def draw_faults(faults: FaultOptions, rng: np.random.Generator) -> FaultOptions:
    """The faults of one episode: every ``(low, high)`` range replaced by a uniform draw from it.

    Args:
        faults: fault options, possibly with ranges.
        rng: the episode's generator.

    Returns:
        Fault options without ranges (``faults`` itself when it has none; no draw is then made).
    """
    if not faults.randomised:
        return faults

    def pick(value: Any) -> Any:
        return float(rng.uniform(*bounds(value))) if is_range(value) else value

    values = {}
    for f in dataclasses.fields(FaultOptions):
        value = getattr(faults, f.name)
        if f.name in _ENTRY_FIELDS:
            values[f.name] = tuple(tuple(pick(v) for v in entry) for entry in value)
        else:
            values[f.name] = pick(value)
    return FaultOptions(**values)


def draw_start_offset(jitter: tuple[float, float, float] | None, rng: np.random.Generator) -> np.ndarray:
    """A uniform offset ``(dx, dy, dtheta)`` within ``+-jitter`` of the start pose [m, m, rad].

    Args:
        jitter: the bounds, or None (no offset, no draw).
        rng: the episode's generator.
    """
    if jitter is None:
        return np.zeros(3)
    return rng.uniform(-1.0, 1.0, 3) * np.asarray(jitter, dtype=float)


def draw_posture_offset(robots: int, joints: int, bound: float, rng: np.random.Generator) -> np.ndarray:
    """A uniform offset within ``+-bound`` of each robot's actuated joint angles [rad].

    Args:
        robots: number of robots.
        joints: actuated joints per robot.
        bound: the bound [rad]; 0 draws nothing.
        rng: the episode's generator.

    Returns:
        (robots, joints) offsets.
    """
    if bound <= 0.0:
        return np.zeros((robots, joints))
    return rng.uniform(-bound, bound, (robots, joints))


def draw_pushes(
    pushes: tuple[tuple[float, float, float], ...], robots: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The pushes of one episode: their time windows and each robot's horizontal force.

    Drawn after every other draw of the reset, and only when there are pushes, so that an
    episode without pushes draws exactly what it drew before pushes existed.

    Args:
        pushes: drawn ``(t_start, duration, force)`` entries [s, s, N] (no ranges left).
        robots: number of robots.
        rng: the episode's generator.

    Returns:
        ``(windows (k, 2) [s], forces (k, robots, 2) [N])``: push ``j`` acts on robot ``i``'s
        torso with ``forces[j, i]`` (world x, y) for ``windows[j, 0] <= t < windows[j, 1]``.
    """
    if not pushes:
        return np.zeros((0, 2)), np.zeros((0, robots, 2))
    entries = np.asarray(pushes, dtype=float).reshape(-1, 3)
    angles = rng.uniform(0.0, 2.0 * math.pi, (len(entries), robots))
    windows = np.column_stack([entries[:, 0], entries[:, 0] + entries[:, 1]])
    forces = entries[:, 2, None, None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return windows, forces


def rotate_about(
    position: np.ndarray, quaternion: np.ndarray, centre: np.ndarray, offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A free body's pose moved rigidly: turned by ``offset[2]`` about ``centre``, then shifted.

    Args:
        position: (3,) world position [m].
        quaternion: (4,) orientation (w, x, y, z).
        centre: (2,) the planar point turned about (the table centre) [m].
        offset: ``(dx, dy, dtheta)`` [m, m, rad].

    Returns:
        The new position and quaternion.
    """
    c, s = math.cos(offset[2]), math.sin(offset[2])
    rel = position[:2] - centre
    moved = position.copy()
    moved[0] = centre[0] + c * rel[0] - s * rel[1] + offset[0]
    moved[1] = centre[1] + s * rel[0] + c * rel[1] + offset[1]
    half = 0.5 * offset[2]
    turned = np.empty(4)
    mujoco.mju_mulQuat(
        turned, np.array([math.cos(half), 0.0, 0.0, math.sin(half)]), np.asarray(quaternion, float)
    )
    return moved, turned
