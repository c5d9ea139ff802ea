"""Compiled Gauss-Newton of the visual odometry's depth refinement (numba).

The refinement of :meth:`VisualOdometry._refine_with_depth` solves a 6 x 6 system a few times
per frame from a few hundred points; in NumPy the (N, 3, 6) Jacobian and its temporaries cost
about 1.2 ms a frame, as much as the PnP RANSAC before it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIZE_EXEMPT = "numba kernels"


@njit(cache=True)
def _rotation_of(w):
    """The rotation matrix of the rotation vector ``w`` [rad] (Rodrigues' formula)."""
    theta = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + K
    a = np.sin(theta) / theta
    b = (1.0 - np.cos(theta)) / (theta * theta)
    return np.eye(3) + a * K + b * (K @ K)


@njit(cache=True)
def refine_pose_with_depth(  # long: one compiled (numba) Gauss-Newton
    R, t, points, pixels, z_meas, depth_gain, intrinsics, iterations
):
    """Gauss-Newton on pixel and depth residuals, Huber-weighted beyond 1 px.

    A point's residuals are its reprojection error in x and y [px] and
    ``depth_gain * (Z - z_meas)`` [px]; the pose moves by a left perturbation
    ``P -> exp([dw]x) P + dt``.

    Args:
        R: (3, 3) the keyframe's rotation in the camera frame (initial guess).
        t: (3,) the keyframe's origin in the camera frame [m] (initial guess).
        points: (N, 3) keyframe points [m].
        pixels: (N, 2) their pixels in the current frame [px].
        z_meas: (N,) measured depths [m] (any value where ``depth_gain`` is 0).
        depth_gain: (N,) depth residual per metre [px/m]; 0 where no depth was measured.
        intrinsics: ``(fx, fy, cx, cy)`` [px].
        iterations: most Gauss-Newton steps.

    Returns:
        ``(R, t)`` refined.
    """
    fx, fy, cx, cy = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]
    R = R.copy()
    t = t.copy()
    n = points.shape[0]
    J = np.zeros((3, 6))
    for _ in range(iterations):
        H = np.zeros((6, 6))
        g = np.zeros(6)
        for i in range(n):
            X = R[0, 0] * points[i, 0] + R[0, 1] * points[i, 1] + R[0, 2] * points[i, 2] + t[0]
            Y = R[1, 0] * points[i, 0] + R[1, 1] * points[i, 1] + R[1, 2] * points[i, 2] + t[1]
            Z = max(R[2, 0] * points[i, 0] + R[2, 1] * points[i, 1] + R[2, 2] * points[i, 2] + t[2], 1e-6)
            res = (fx * X / Z + cx - pixels[i, 0], fy * Y / Z + cy - pixels[i, 1],
                   depth_gain[i] * (Z - z_meas[i]))  # fmt: skip
            # d(residual)/dP rows, then dP/d(twist) = [I, -[P]x]
            d = ((fx / Z, 0.0, -fx * X / Z**2), (0.0, fy / Z, -fy * Y / Z**2), (0.0, 0.0, depth_gain[i]))
            for r in range(3):
                J[r, 0], J[r, 1], J[r, 2] = d[r][0], d[r][1], d[r][2]
                J[r, 3] = d[r][2] * Y - d[r][1] * Z
                J[r, 4] = d[r][0] * Z - d[r][2] * X
                J[r, 5] = d[r][1] * X - d[r][0] * Y
                w = 1.0 / max(abs(res[r]), 1.0)
                for a in range(6):
                    g[a] += w * J[r, a] * res[r]
                    for b in range(6):
                        H[a, b] += w * J[r, a] * J[r, b]
        for a in range(6):
            H[a, a] += 1e-9
        step = -np.linalg.solve(H, g)
        dR = _rotation_of(step[3:])
        R = dR @ R
        t = dR @ t + step[:3]
        if np.sqrt(np.sum(step * step)) < 1e-9:
            break
    return R, t
