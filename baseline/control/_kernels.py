"""Numba kernels of the per-tick hot path: task-row assembly and the closed-form cascade levels.

They compute exactly what the NumPy code in ``wbc.py`` / ``cascade.py`` does (tests compare them);
they exist because at this size (16 + 36 rows, 28 variables) Python call overhead, not arithmetic,
sets the cost of a control tick.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (the inverse of Rodrigues' formula) [rad]."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    theta = np.arccos(c)
    w = np.empty(3)
    w[0] = R[2, 1] - R[1, 2]
    w[1] = R[0, 2] - R[2, 0]
    w[2] = R[1, 0] - R[0, 1]
    if theta < 1e-6:
        return 0.5 * w
    if np.pi - theta > 1e-4:
        return (theta / (2.0 * np.sin(theta))) * w
    # Near pi: the axis from the diagonal of (R + I) / 2 = a a^T, sign from the skew part.
    axis = np.empty(3)
    for i in range(3):
        axis[i] = np.sqrt(max(0.0, 0.5 * (R[i, i] + 1.0)))
    k = int(np.argmax(axis))
    for i in range(3):
        if i != k:
            axis[i] = (R[i, k] + R[k, i]) / (4.0 * axis[k])
    if w[k] < 0.0:
        axis = -axis
    return theta * axis / np.linalg.norm(axis)


@njit(cache=True)
def pose_rows(
    J: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    p_ref: np.ndarray,
    R_ref: np.ndarray,
    twist: np.ndarray,
    gain: float,
    weights: np.ndarray,
    J_out: np.ndarray,
    v_out: np.ndarray,
) -> None:
    """Write the 6 weighted rows ``w J``, ``w (twist + gain * pose error)`` of a frame task."""
    err = np.empty(6)
    err[:3] = p_ref - p
    err[3:] = log3(R_ref @ np.ascontiguousarray(R.T))
    for i in range(6):
        w = weights[i]
        v_out[i] = w * (twist[i] + gain * err[i])
        for j in range(J.shape[1]):
            J_out[i, j] = w * J[i, j]


@njit(cache=True)
def closed_form_levels(
    J1: np.ndarray,
    v1: np.ndarray,
    J2: np.ndarray,
    v2: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    damping1: float,
    damping2: float,
) -> tuple[int, np.ndarray, np.ndarray]:
    """Both levels without bounds; status 0 if both optima satisfy the bounds.

    Returns ``(status, x1, x2)``: status 1 when level 1's optimum breaks a bound or misses its
    equalities, 2 when level 2's does (then ``x1`` is level 1's optimum).
    """
    m1 = J1.shape[0]
    J1T = np.ascontiguousarray(J1.T)
    J2T = np.ascontiguousarray(J2.T)
    G = J1 @ J1T
    for i in range(m1):
        G[i, i] += max(damping1, 1e-12)
    x1 = J1T @ np.linalg.solve(G, v1)
    x2 = np.zeros_like(x1)
    for i in range(x1.size):
        if not (lb[i] <= x1[i] <= ub[i]):
            return 1, x1, x2
    if np.max(np.abs(J1 @ x1 - v1)) >= 1e-7:
        return 1, x1, x2
    n = x1.size
    H = J2T @ J2
    for i in range(n):
        H[i, i] += damping2
    g = -(J2T @ v2)
    rhs = np.empty((n, 1 + m1))
    rhs[:, 0] = g
    rhs[:, 1:] = J1T
    X = np.linalg.solve(H, rhs)
    Xg = np.ascontiguousarray(X[:, 0])
    XA = np.ascontiguousarray(X[:, 1:])
    b = J1 @ x1
    S = J1 @ XA
    y = np.linalg.solve(S, -(J1 @ Xg) - b)
    x2 = -Xg - XA @ y
    for i in range(n):
        if not (lb[i] <= x2[i] <= ub[i]):
            return 2, x1, x2
    if np.max(np.abs(J1 @ x2 - b)) >= 1e-9:
        return 2, x1, x2
    return 0, x1, x2
