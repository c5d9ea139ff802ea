"""Small 2D convex-geometry helpers for the maps package (no MuJoCo, numpy only).

Polygons are ``(n, 2)`` float arrays of vertices in counter-clockwise order [m]. Every overlap
test here is *strict*: shapes that only touch along an edge (within ``EPS``) do not overlap, so
boxes built from grid cells do not spill into the neighbouring cells.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-9
"""Tolerance of the strict overlap tests [m]."""


def rect_corners(cx: float, cy: float, half_x: float, half_y: float, yaw: float) -> np.ndarray:
    """Corners of a rotated rectangle, counter-clockwise.

    Args:
        cx: centre x [m].
        cy: centre y [m].
        half_x: half extent along the rectangle's own x axis [m].
        half_y: half extent along the rectangle's own y axis [m].
        yaw: rotation of the rectangle's x axis from the world x axis [rad].

    Returns:
        ``(4, 2)`` array of corners [m].
    """
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[-half_x, -half_y], [half_x, -half_y], [half_x, half_y], [-half_x, half_y]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of a point set (Andrew's monotone chain), counter-clockwise.

    Args:
        points: ``(n, 2)`` points [m].

    Returns:
        ``(m, 2)`` hull vertices, counter-clockwise, without collinear points.
    """
    pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _edge_normals(poly: np.ndarray) -> np.ndarray:
    """Unit outward normals of a counter-clockwise convex polygon's edges, ``(n, 2)``.

    Row ``i`` is the normal of the edge from vertex ``i`` to vertex ``i + 1``; a degenerate edge
    gets a zero normal (it separates nothing).
    """
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons overlap (separating-axis theorem, strict).

    Args:
        a: ``(n, 2)`` convex polygon [m].
        b: ``(m, 2)`` convex polygon [m].

    Returns:
        True when the interiors intersect by more than ``EPS``.
    """
    for axis in np.concatenate([_edge_normals(a), _edge_normals(b)]):
        pa, pb = a @ axis, b @ axis
        if pa.max() <= pb.min() + EPS or pb.max() <= pa.min() + EPS:
            return False
    return True


def convex_circle_overlap(poly: np.ndarray, centre: tuple[float, float], radius: float) -> bool:
    """Whether a convex polygon and a disc overlap (strict).

    Args:
        poly: ``(n, 2)`` convex polygon, counter-clockwise [m].
        centre: disc centre (x, y) [m].
        radius: disc radius [m].

    Returns:
        True when the distance from the centre to the polygon is below ``radius - EPS``.
    """
    return polygon_distance(poly, np.array(centre, dtype=float)) < radius - EPS


def polygon_distance(poly: np.ndarray, point: np.ndarray) -> float:
    """Distance from a point to a counter-clockwise convex polygon, 0 inside [m]."""
    signed = np.einsum("ij,ij->i", point - poly, _edge_normals(poly))
    if np.all(signed <= 0.0):
        return 0.0
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / denom, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.min(np.linalg.norm(closest - point, axis=1)))


def polygon_touch_mask(
    poly: np.ndarray, xs: np.ndarray, ys: np.ndarray, half: float, pad: float = 0.0
) -> np.ndarray:
    """Which axis-aligned squares overlap a convex polygon (vectorised separating axes).

    Args:
        poly: ``(n, 2)`` convex polygon [m].
        xs: square centres' x, any shape [m].
        ys: square centres' y, same shape as ``xs`` [m].
        half: half side of the squares [m]; 0 tests the centre points.
        pad: extra margin added to the polygon on every axis [m] (a conservative inflation).

    Returns:
        Boolean array shaped like ``xs``: True where the square overlaps the padded polygon.
    """
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    hit = np.ones(xs.shape, dtype=bool)
    axes = np.concatenate([_edge_normals(poly), np.eye(2)])
    for axis in axes:
        proj = poly @ axis
        centre = xs * axis[0] + ys * axis[1]
        reach = half * (abs(axis[0]) + abs(axis[1]))
        hit &= centre + reach > proj.min() - pad + EPS
        hit &= centre - reach < proj.max() + pad - EPS
    return hit


def circle_touch_mask(
    cx: float, cy: float, radius: float, xs: np.ndarray, ys: np.ndarray, half: float
) -> np.ndarray:
    """Which axis-aligned squares overlap a disc.

    Args:
        cx: disc centre x [m].
        cy: disc centre y [m].
        radius: disc radius [m].
        xs: square centres' x, any shape [m].
        ys: square centres' y, same shape as ``xs`` [m].
        half: half side of the squares [m]; 0 tests the centre points.

    Returns:
        Boolean array shaped like ``xs``.
    """
    dx = np.maximum(np.abs(np.asarray(xs) - cx) - half, 0.0)
    dy = np.maximum(np.abs(np.asarray(ys) - cy) - half, 0.0)
    return dx * dx + dy * dy < (radius - EPS) ** 2
