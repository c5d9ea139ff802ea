"""Planar rigid motions, SE(2): poses ``(x, y, yaw)`` [m, m, rad], their composition and inverse.

The one copy the whole project uses (the env's sensors, the pipeline, the evaluation). Angles are
wrapped to ``[-pi, pi)``. The ``*_floats`` variants work on plain float triples for per-tick paths
where small arrays cost more than the arithmetic.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(a: float | np.ndarray) -> Any:
    """Wraps an angle to ``[-pi, pi)`` [rad] (floats stay floats, arrays stay arrays)."""
    if isinstance(a, float | int):
        return (a + math.pi) % TWO_PI - math.pi
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


def wrap_angles(a: float | np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` that always returns an array (a 0-d one for a scalar) [rad]."""
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


def wrap_float(a: float) -> float:
    """:func:`wrap_angle` of a float [rad]."""
    return (a + math.pi) % TWO_PI - math.pi


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar pose composition ``a * b`` (``b`` expressed in ``a``'s frame)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    c, s = math.cos(a2), math.sin(a2)
    return np.array([a0 + c * b0 - s * b1, a1 + s * b0 + c * b1, wrap_angle(a2 + b2)])


def inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of a planar pose."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    c, s = math.cos(a2), math.sin(a2)
    return np.array([-c * a0 - s * a1, s * a0 - c * a1, wrap_angle(-a2)])


def difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``b - a`` for planar poses, the yaw wrapped to [-pi, pi) [m, m, rad] (not a frame change)."""
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    d[2] = wrap_float(float(d[2]))
    return d


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose of ``b`` in ``a``'s frame: ``a^-1 * b``."""
    return compose(inverse(a), b)


def compose_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``compose(a[i], b[i])`` of every row of two (N, 3) pose arrays."""
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    x, y = a[:, 0] + c * b[:, 0] - s * b[:, 1], a[:, 1] + s * b[:, 0] + c * b[:, 1]
    return np.stack([x, y, wrap_angle(a[:, 2] + b[:, 2])], axis=1)


def inverse_floats(a0: float, a1: float, a2: float) -> tuple[float, float, float]:
    """:func:`inverse` of the planar pose ``(a0, a1, a2)`` on floats."""
    c, s = math.cos(a2), math.sin(a2)
    return (-c * a0 - s * a1, s * a0 - c * a1, wrap_float(-a2))


def compose_floats(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float]:
    """:func:`compose` on float triples."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    c, s = math.cos(a2), math.sin(a2)
    return (a0 + c * b0 - s * b1, a1 + s * b0 + c * b1, wrap_float(a2 + b2))
