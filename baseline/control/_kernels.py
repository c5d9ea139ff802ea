"""Numba kernels of the per-tick hot path: task-row assembly, Eq. 17 and the closed-form levels.

They compute exactly what the NumPy reference code does (``tasks.py``, ``limits.py``, the proxsuite
levels of ``cascade.py``; tests compare them); they exist because at this size (16 + 36 rows, 28
variables) Python call overhead, not arithmetic, sets the cost of a control tick. The frame
Jacobians are read from Pinocchio's world joint Jacobians (``data.J``, kept as a view), shifted to
the frame origin (``LOCAL_WORLD_ALIGNED``) on the columns of the frame's supporting joints.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

SIZE_EXEMPT = "numba kernels"


class RobotState(NamedTuple):
    """The configuration and Pinocchio's buffers at it (views, world frame).

    Attributes:
        q: configuration (nq,): free flyer ``x y z qx qy qz qw`` then the joints.
        joint_jacobians: world joint Jacobians (``data.J``, 6 x nv).
        com_jacobian: CoM Jacobian (3 x nv).
        com: CoM position [m].
        frames: per frame slot (``LEFT_SOLE`` ... ``TORSO``), its position [m] and rotation,
            flattened: ``(p_lf, R_lf, p_rf, R_rf, p_lh, R_lh, p_rh, R_rh, p_t, R_t)``.
    """

    q: np.ndarray
    joint_jacobians: np.ndarray
    com_jacobian: np.ndarray
    com: np.ndarray
    frames: tuple


class TaskReferences(NamedTuple):
    """One tick's task references (world frame) [m, m/s, rad/s].

    Attributes:
        com, com_velocity: the CoM's position and velocity.
        left_sole_position, left_sole_rotation, left_sole_twist: the left sole's reference; the
            ``right_sole_*`` fields the right sole's.
        torso_rotation: the torso's orientation.
        hands: whether the hand tasks are on; the ``*_hand_*`` fields their poses, ``hand_twist``
            their twist.
        chest_velocity: the chest velocity correction (vx, vy, wz).
        posture: the joints' posture reference [rad].
    """

    com: np.ndarray
    com_velocity: np.ndarray
    left_sole_position: np.ndarray
    left_sole_rotation: np.ndarray
    left_sole_twist: np.ndarray
    right_sole_position: np.ndarray
    right_sole_rotation: np.ndarray
    right_sole_twist: np.ndarray
    torso_rotation: np.ndarray
    hands: bool
    left_hand_position: np.ndarray
    left_hand_rotation: np.ndarray
    right_hand_position: np.ndarray
    right_hand_rotation: np.ndarray
    hand_twist: np.ndarray
    chest_velocity: np.ndarray
    posture: np.ndarray


class RowLayout(NamedTuple):
    """The controller's constants and the columns the rows are written on.

    Attributes:
        par: float parameters (``P_*`` entries).
        hyp: velocity indices of the coupled hip yaw-pitch joints.
        support: per frame slot, which velocity columns move it (bool, 5 x nv).
        cols: the velocity columns written.
        posture_idx: joints with a posture row.
        q_min, q_max, qdot_max: joint limits [rad, rad, rad/s].
        passive: velocity indices of the joints left out of the QP (their velocities apart).
    """

    par: np.ndarray
    hyp: np.ndarray
    support: np.ndarray
    cols: np.ndarray
    posture_idx: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray
    passive: np.ndarray


class RowBuffers(NamedTuple):
    """Preallocated outputs, overwritten by each call.

    Attributes:
        level1_rows, level1_targets: level 1's Jacobian rows and target velocities; the
            ``level2_*`` fields level 2's.
        lower, upper: the Eq. 17 bounds on ``cols``.
        passive_qdot: the passive joints' velocities.
    """

    level1_rows: np.ndarray
    level1_targets: np.ndarray
    level2_rows: np.ndarray
    level2_targets: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    passive_qdot: np.ndarray


# Frame slots of ``build_rows``: the order of its ``support`` rows and frame pose arguments.
LEFT_SOLE, RIGHT_SOLE, LEFT_HAND, RIGHT_HAND, TORSO = range(5)
# Entries of ``build_rows``' float parameter vector.
(
    P_COM_GAIN, P_FOOT_GAIN, P_HAND_GAIN, P_TORSO_GAIN, P_POSTURE_GAIN, P_HAND_W, P_HAND_OW,
    P_TORSO_W, P_CHEST_W, P_POSTURE_W, P_COUPLING_GAIN, P_RHO_I, P_RHO_S, P_DT,
) = range(14)  # fmt: skip
N_PARAMS = 14
# Status codes of ``closed_form_levels``.
CF_SOLVED, CF_LEVEL1, CF_LEVEL2, CF_BAD_INPUT = 0, 1, 2, -1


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
def _rotation_error(R_ref: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``log3(R_ref R^T)``."""
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = R_ref[i, 0] * R[j, 0] + R_ref[i, 1] * R[j, 1] + R_ref[i, 2] * R[j, 2]
    return log3(M)


@njit(cache=True)
def _jac_entry(Jw: np.ndarray, p: np.ndarray, i: int, c: int) -> float:
    """Row ``i`` (x y z wx wy wz) of column ``c`` of the world-aligned Jacobian at point ``p``.

    ``Jw`` holds world spatial velocities (at the world origin): the point's linear velocity is
    ``v + w x p``.
    """
    if i == 0:
        return Jw[0, c] + Jw[4, c] * p[2] - Jw[5, c] * p[1]
    if i == 1:
        return Jw[1, c] + Jw[5, c] * p[0] - Jw[3, c] * p[2]
    if i == 2:
        return Jw[2, c] + Jw[3, c] * p[1] - Jw[4, c] * p[0]
    return Jw[i, c]


@njit(cache=True)
def frame_jacobian(Jw: np.ndarray, p: np.ndarray, support: np.ndarray) -> np.ndarray:
    """6 x nv ``LOCAL_WORLD_ALIGNED`` Jacobian of the frame at ``p`` with supporting columns."""
    nv = Jw.shape[1]
    J = np.zeros((6, nv))
    for c in range(nv):
        if support[c]:
            for i in range(6):
                J[i, c] = _jac_entry(Jw, p, i, c)
    return J


@njit(cache=True)
def _frame_rows(Jw, p, support, cols, rows, weight, J_out, r0) -> None:
    """Write ``weight[k] * J[rows[k]]`` of one frame into ``J_out[r0 + k]`` on columns ``cols``."""
    for k in range(rows.size):
        i = rows[k]
        w = weight[k]
        for j in range(cols.size):
            c = cols[j]
            J_out[r0 + k, j] = w * _jac_entry(Jw, p, i, c) if support[c] else 0.0


@njit(cache=True)
def build_rows(state, ref, layout, out) -> int:  # long: one compiled (numba) loop
    """Both levels' rows of Eq. 16 on the columns ``cols``, the Eq. 17 bounds, passive velocities.

    Args: a :class:`RobotState`, :class:`TaskReferences`, :class:`RowLayout` and
    :class:`RowBuffers` (written).

    Level 1 (16 rows): CoM, left sole, right sole (6 each), hip yaw-pitch coupling. Level 2: both
    hands when ``hands`` (6 each, weighted), torso orientation (3), chest velocity (3), posture rows
    of the joints ``posture_idx``. ``lower`` / ``upper`` get the discrete Eq. 17 bounds on ``cols``
    (``-inf`` / ``inf`` on the floating base); ``passive_qdot`` the clipped posture velocities of
    the joint-space velocity indices ``passive``. Returns the number of level-2 rows.
    """
    q, Jw, Jcom, com, frames = state
    p_lf, R_lf, p_rf, R_rf, p_lh, R_lh, p_rh, R_rh, p_t, R_t = frames
    (com_ref, com_vel, lf_p, lf_R, lf_tw, rf_p, rf_R, rf_tw, torso_R, hands, lh_p, lh_R, rh_p, rh_R,
     hand_tw, chest_v, posture) = ref  # fmt: skip
    par, hyp, support, cols, posture_idx, q_min, q_max, qdot_max, passive = layout
    J1, v1, J2, v2, lower, upper, passive_qdot = out
    nc = cols.size
    # Level 1: CoM.
    for i in range(3):
        v1[i] = com_vel[i] + par[P_COM_GAIN] * (com_ref[i] - com[i])
        for j in range(nc):
            J1[i, j] = Jcom[i, cols[j]]
    six = np.arange(6)
    ones = np.ones(6)
    # Level 1: soles.
    g = par[P_FOOT_GAIN]
    for k in range(2):
        r0 = 3 + 6 * k
        if k == 0:
            p, R, pr, Rr, tw, s = p_lf, R_lf, lf_p, lf_R, lf_tw, LEFT_SOLE
        else:
            p, R, pr, Rr, tw, s = p_rf, R_rf, rf_p, rf_R, rf_tw, RIGHT_SOLE
        _frame_rows(Jw, p, support[s], cols, six, ones, J1, r0)
        rot = _rotation_error(Rr, R)
        for i in range(3):
            v1[r0 + i] = tw[i] + g * (pr[i] - p[i])
            v1[r0 + 3 + i] = tw[3 + i] + g * rot[i]
    # Level 1: hip yaw-pitch coupling.
    for j in range(nc):
        c = cols[j]
        J1[15, j] = 1.0 if c == hyp[0] else (-1.0 if c == hyp[1] else 0.0)
    v1[15] = -par[P_COUPLING_GAIN] * (q[hyp[0] + 1] - q[hyp[1] + 1])
    # Level 2.
    row = 0
    if hands:
        w = np.empty(6)
        w[:3] = par[P_HAND_W]
        w[3:] = par[P_HAND_OW]
        g = par[P_HAND_GAIN]
        for k in range(2):
            if k == 0:
                p, R, pr, Rr, s = p_lh, R_lh, lh_p, lh_R, LEFT_HAND
            else:
                p, R, pr, Rr, s = p_rh, R_rh, rh_p, rh_R, RIGHT_HAND
            _frame_rows(Jw, p, support[s], cols, six, w, J2, row)
            rot = _rotation_error(Rr, R)
            for i in range(3):
                v2[row + i] = w[i] * (hand_tw[i] + g * (pr[i] - p[i]))
                v2[row + 3 + i] = w[3 + i] * (hand_tw[3 + i] + g * rot[i])
            row += 6
    tw_w = par[P_TORSO_W]
    _frame_rows(Jw, p_t, support[TORSO], cols, six[3:], np.full(3, tw_w), J2, row)
    rot = _rotation_error(torso_R, R_t)
    for i in range(3):
        v2[row + i] = tw_w * par[P_TORSO_GAIN] * rot[i]
    row += 3
    chest_rows = np.array([0, 1, 5])
    cw = par[P_CHEST_W]
    _frame_rows(Jw, p_t, support[TORSO], cols, chest_rows, np.full(3, cw), J2, row)
    for i in range(3):
        v2[row + i] = cw * chest_v[i]
    row += 3
    pw = par[P_POSTURE_W]
    pg = par[P_POSTURE_GAIN]
    for k in range(posture_idx.size):
        c = 6 + posture_idx[k]
        for j in range(nc):
            J2[row, j] = pw if cols[j] == c else 0.0
        v2[row] = pw * pg * (posture[c - 6] - q[c + 1])
        row += 1
    # Eq. 17, tightened so that one Euler step of dt cannot overshoot (limits.discrete_bounds).
    rho_i, rho_s, dt = par[P_RHO_I], par[P_RHO_S], par[P_DT]
    for j in range(nc):
        c = cols[j]
        if c < 6:
            lower[j] = -np.inf
            upper[j] = np.inf
        else:
            lower[j], upper[j] = _damper(
                q[c + 1], q_min[c - 6], q_max[c - 6], qdot_max[c - 6], rho_i, rho_s, dt
            )
    for k in range(passive.size):
        c = passive[k]
        lo, hi = _damper(q[c + 1], q_min[c - 6], q_max[c - 6], qdot_max[c - 6], rho_i, rho_s, dt)
        wanted = pg * (posture[c - 6] - q[c + 1])
        passive_qdot[k] = min(max(wanted, lo), hi)
    return row


@njit(cache=True)
def _damper(q, q_min, q_max, qdot_max, rho_i, rho_s, dt) -> tuple[float, float]:
    """One joint's discrete Eq. 17 bounds (``VelocityDamper.discrete_bounds``)."""
    room_up = q_max - q - rho_s
    room_lo = q - q_min - rho_s
    scale = qdot_max / (rho_i - rho_s)
    upper = min(qdot_max, scale * room_up)
    lower = -min(qdot_max, scale * room_lo)
    upper = min(upper, max(room_up / dt, 0.0))
    lower = max(lower, min(-room_lo / dt, 0.0))
    return lower, max(upper, lower)


@njit(cache=True)
def _cholesky(A: np.ndarray, n: int) -> bool:
    """In-place lower Cholesky factor of the leading ``n x n`` block; False if not positive."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0 or not np.isfinite(d):
            return False
        d = np.sqrt(d)
        A[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s * inv
    return True


@njit(cache=True)
def _forward(L: np.ndarray, b: np.ndarray, n: int) -> None:
    """``b <- L^-1 b`` in place."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True)
def _backward(L: np.ndarray, b: np.ndarray, n: int) -> None:
    """``b <- L^-T b`` in place."""
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True)
def _max_residual(J: np.ndarray, x: np.ndarray, v: np.ndarray) -> float:
    """``||J x - v||_inf`` (0 for no rows)."""
    e = 0.0
    for i in range(J.shape[0]):
        s = -v[i]
        for j in range(J.shape[1]):
            s += J[i, j] * x[j]
        e = max(e, abs(s))
    return e


@njit(cache=True)
def closed_form_levels(  # long: one compiled (numba) loop
    J1: np.ndarray,
    v1: np.ndarray,
    J2: np.ndarray,
    v2: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    damping1: float,
    damping2: float,
    x1: np.ndarray,
    x2: np.ndarray,
) -> tuple[int, float, float]:
    """Both cascade levels without the box; they are the QPs' optima when they satisfy it.

    Level 1: ``x1 = J1^T (J1 J1^T + l1 I)^-1 v1``, the minimiser of ``||J1 x - v1||^2 + l1 ||x||^2``.
    Level 2: the KKT system of ``min ||J2 x - v2||^2 + l2 ||x||^2`` s.t. ``J1 x = J1 x1``, by the
    Schur complement on a Cholesky factor of ``J2^T J2 + l2 I``. Writes ``x1`` and ``x2``.

    Returns ``(status, e1, e2)``: ``CF_SOLVED`` when both optima satisfy ``lower <= x <= upper``
    and their equalities (then ``e1``, ``e2`` are ``||J1 x2 - v1||_inf``, ``||J2 x2 - v2||_inf``);
    ``CF_LEVEL1`` when level 1's optimum breaks a bound or misses its equalities by 1e-7 (or its
    Gram matrix is not positive), ``CF_LEVEL2`` when level 2's breaks a bound or misses
    ``J1 x2 = J1 x1`` by 1e-9 (``x1`` is then level 1's exact optimum); ``CF_BAD_INPUT`` when an
    input holds NaN or infinity or ``lower <= upper`` fails.
    """
    m1, n = J1.shape
    m2 = J2.shape[0]
    total = 0.0
    for i in range(m1):
        total += v1[i]
        for j in range(n):
            total += J1[i, j]
    for i in range(m2):
        total += v2[i]
        for j in range(n):
            total += J2[i, j]
    if not np.isfinite(total):
        return CF_BAD_INPUT, 0.0, 0.0
    for j in range(n):
        if not lower[j] <= upper[j]:
            return CF_BAD_INPUT, 0.0, 0.0
    # Level 1.
    G = np.empty((m1, m1))
    for i in range(m1):
        for k in range(i + 1):
            s = 0.0
            for j in range(n):
                s += J1[i, j] * J1[k, j]
            G[i, k] = s
    d1 = max(damping1, 1e-12)
    for i in range(m1):
        G[i, i] += d1
    for j in range(n):
        x2[j] = 0.0
    if not _cholesky(G, m1):
        for j in range(n):
            x1[j] = 0.0
        return CF_LEVEL1, 0.0, 0.0
    y = v1.copy()
    _forward(G, y, m1)
    _backward(G, y, m1)
    for j in range(n):
        s = 0.0
        for i in range(m1):
            s += J1[i, j] * y[i]
        x1[j] = s
    for j in range(n):
        if not (lower[j] <= x1[j] <= upper[j]):
            return CF_LEVEL1, 0.0, 0.0
    if _max_residual(J1, x1, v1) >= 1e-7:
        return CF_LEVEL1, 0.0, 0.0
    b = np.empty(m1)
    for i in range(m1):
        s = 0.0
        for j in range(n):
            s += J1[i, j] * x1[j]
        b[i] = s
    # Level 2: H = J2^T J2 + l2 I on each row's nonzero columns (the posture rows have one).
    H = np.zeros((n, n))
    g = np.zeros(n)
    nz = np.empty(n, dtype=np.int64)
    for r in range(m2):
        cnt = 0
        for j in range(n):
            if J2[r, j] != 0.0:
                nz[cnt] = j
                cnt += 1
        for a in range(cnt):
            ja = nz[a]
            va = J2[r, ja]
            g[ja] -= va * v2[r]
            for c in range(a + 1):
                jc = nz[c]
                H[ja, jc] += va * J2[r, jc]  # ja >= jc: the lower triangle
    for j in range(n):
        H[j, j] += damping2
    if not _cholesky(H, n):
        return CF_LEVEL2, 0.0, 0.0
    # Y = L^-1 J1^T (n x m1), w = L^-1 g, S = Y^T Y = J1 H^-1 J1^T.
    Y = np.empty((m1, n))  # row i: L^-1 of J1's row i
    for i in range(m1):
        for j in range(n):
            Y[i, j] = J1[i, j]
        _forward(H, Y[i], n)
    w = g.copy()
    _forward(H, w, n)
    S = np.empty((m1, m1))
    rhs = np.empty(m1)
    for i in range(m1):
        for k in range(i + 1):
            s = 0.0
            for j in range(n):
                s += Y[i, j] * Y[k, j]
            S[i, k] = s
        s = 0.0
        for j in range(n):
            s += Y[i, j] * w[j]
        rhs[i] = -s - b[i]
    if not _cholesky(S, m1):
        return CF_LEVEL2, 0.0, 0.0
    _forward(S, rhs, m1)
    _backward(S, rhs, m1)
    # x2 = -L^-T (w + Y^T y).
    for j in range(n):
        s = w[j]
        for i in range(m1):
            s += Y[i, j] * rhs[i]
        x2[j] = -s
    _backward(H, x2, n)
    for j in range(n):
        if not (lower[j] <= x2[j] <= upper[j]):
            return CF_LEVEL2, 0.0, 0.0
    if _max_residual(J1, x2, b) >= 1e-9:
        return CF_LEVEL2, 0.0, 0.0
    return CF_SOLVED, _max_residual(J1, x2, v1), _max_residual(J2, x2, v2)


@njit(cache=True)
def assemble_velocity(
    x: np.ndarray, active: np.ndarray, passive: np.ndarray, passive_qdot: np.ndarray, nv: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Full generalised velocity (nv,) from the QP's active and the passive joints, and ``dt`` times it."""
    qdot = np.zeros(nv)
    for k in range(active.size):
        qdot[active[k]] = x[k]
    for k in range(passive.size):
        qdot[passive[k]] = passive_qdot[k]
    return qdot, qdot * dt
