"""The reference plane of the visual feedback and the camera pose of a homography (Eqs. 11-15).

The reference points are lifted onto a plane (``ReferencePlane``, Eq. 11); a homography between
them and their tracked pixels is decomposed into the camera pose of that plane
(``HomographyDecomposer``, Eqs. 12-15) with the 10 % singular-value check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.transforms import make_transform


@dataclass(frozen=True)
class ReferencePlane:
    """The plane on which the reference points are supposed to lie (Eq. 11).

    Attributes:
        plane_in_camera: pose (4 x 4) of the plane frame in the reference camera frame; the plane
            is its z = 0 plane.
    """

    plane_in_camera: np.ndarray

    @staticmethod
    def fronto_parallel(distance: float) -> ReferencePlane:
        """The paper's plane: parallel to the image at ``distance`` [m] (Eq. 11's d)."""
        if not distance > 0:
            raise PerceptionConfigError(f"plane distance must be > 0 m, got {distance}")
        return ReferencePlane(make_transform(np.eye(3), np.array([0.0, 0.0, float(distance)])))

    @staticmethod
    def fitted(points_camera: np.ndarray) -> ReferencePlane:
        """A plane fitted (least squares) to 3-D points (N, 3) of the robot in the camera frame.

        The plane's x axis is the camera x axis projected on it, its normal points to the camera.
        """
        pts = np.asarray(points_camera, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
            raise PerceptionInputError(f"need (N >= 3, 3) points to fit a plane, got {pts.shape}")
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        normal = vt[2]
        if normal @ centre > 0:  # plane z axis towards the camera, like the fronto-parallel plane
            normal = -normal
        # fronto-parallel convention: plane z along +camera z (away from the camera)
        z = -normal
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return ReferencePlane(make_transform(np.column_stack([x, y, z]), centre))


class HomographyDecomposer:
    """Camera pose of a plane from a homography (Eqs. 12-15).

    Args:
        K: camera intrinsics (3 x 3).
        singular_tolerance: largest relative deviation of a singular value of R' from 1.
    """

    def __init__(self, K: np.ndarray, singular_tolerance: float = 0.10) -> None:
        self.K = np.asarray(K, dtype=float)
        self.K_inv = np.linalg.inv(self.K)
        self.singular_tolerance = singular_tolerance

    def decompose(self, H: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Decompose ``H ~ K [R1 R2 t]`` (H maps plane (x, y, 1) [m] to pixels).

        Returns:
            ``(T_camera_plane (4 x 4), singular values of R', passes the tolerance check)``.
        """
        A = self.K_inv @ H
        scale = 0.5 * (np.linalg.norm(A[:, 0]) + np.linalg.norm(A[:, 1]))
        A = A / scale
        if A[2, 2] < 0:  # the plane lies in front of the camera: t_z > 0
            A = -A
        r1, r2, t = A[:, 0], A[:, 1], A[:, 2]
        R_prime = np.column_stack([r1, r2, np.cross(r1, r2)])
        U, S, Vt = np.linalg.svd(R_prime)
        R = U @ Vt
        if np.linalg.det(R) < 0:
            R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
        ok = bool(np.all(np.abs(S - 1.0) <= self.singular_tolerance))
        return make_transform(R, t), S, ok


def apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Image of plane points (N, 2) under ``H`` [px]."""
    q = np.column_stack([pts, np.ones(len(pts))]) @ H.T
    return (q[:, :2] / q[:, 2:3]).astype(np.float32)
