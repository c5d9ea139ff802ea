"""Synthetic RGB-D views of a floor and boxes (pinhole camera, exact depth), for tests.

No simulator: a ray per pixel is intersected with the floor plane (textured or plain) and with
axis-aligned boxes, which gives an exact planar depth and a known camera pose.
"""

from __future__ import annotations

import cv2
import numpy as np

W, H = 320, 240
"""Image size [px]."""
K = np.array([[289.7, 0.0, (W - 1) / 2], [0.0, 289.7, (H - 1) / 2], [0.0, 0.0, 1.0]])
TEXEL = 0.004
"""Floor metres per texture pixel [m]."""
ORIGIN = -4.0
"""World x and y of texture pixel 0 [m]."""


def floor_texture(rng: np.random.Generator, size: int = 2000, plain: bool = False) -> np.ndarray:
    """A random blocky floor texture (size, size) uint8, or a uniform one if ``plain``."""
    if plain:
        return np.full((size, size), 140, np.uint8)
    coarse = rng.integers(0, 256, (size // 8, size // 8)).astype(np.uint8)
    tex = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(tex, (5, 5), 0)


def camera_pose(x: float, y: float, yaw: float, height: float = 0.45, pitch: float = 0.6) -> np.ndarray:
    """OpenCV camera pose in the world: at (x, y, height), heading yaw, pitched down [rad]."""
    # camera axes for yaw 0, pitch 0: z forward = world x, x right = -world y, y down = -world z
    base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    cp, sp = np.cos(pitch), np.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cp, sp], [0, -sp, cp]])  # optical axis tilted towards +y (down)
    T = np.eye(4)
    T[:3, :3] = Rz @ base @ Rx
    T[:3, 3] = (x, y, height)
    return T


def render_floor(tex: np.ndarray, T_w_c: np.ndarray, obstacles: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
    """Grey image and planar depth [m] (inf above the horizon) of the floor seen from T_w_c.

    obstacles: (x_min, y_min, x_max, y_max, height) axis-aligned boxes, drawn as flat-shaded
    (their depth is exact; their image is a uniform grey).
    """
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    R, t = T_w_c[:3, :3], T_w_c[:3, 3]
    rays_w = rays_c @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -t[2] / rays_w[..., 2]
    s[~(s > 0)] = np.inf
    depth = s.copy()  # planar depth: rays_c has z = 1
    img_val = np.full((H, W), 90.0)
    hit = np.isfinite(s)
    px = t[0] + s * rays_w[..., 0]
    py = t[1] + s * rays_w[..., 1]
    mx = ((px - ORIGIN) / TEXEL).astype(np.float32)
    my = ((py - ORIGIN) / TEXEL).astype(np.float32)
    mx[~hit], my[~hit] = -1, -1
    floor = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderValue=90).astype(float)
    img_val[hit] = floor[hit]
    for x0, y0, x1, y1, hgt in obstacles:
        # slab intersection of each ray with the box
        tmin = np.zeros((H, W))
        tmax = np.full((H, W), np.inf)
        for ax, lo, hi in ((0, x0, x1), (1, y0, y1), (2, 0.0, hgt)):
            d = rays_w[..., ax]
            with np.errstate(divide="ignore", invalid="ignore"):
                a, b = (lo - t[ax]) / d, (hi - t[ax]) / d
            near, far = np.minimum(a, b), np.maximum(a, b)
            inside = (t[ax] >= lo) & (t[ax] <= hi)
            near = np.where(d == 0, np.where(inside, -np.inf, np.inf), near)
            far = np.where(d == 0, np.where(inside, np.inf, -np.inf), far)
            tmin, tmax = np.maximum(tmin, near), np.minimum(tmax, far)
        box = (tmax >= tmin) & (tmin > 0) & (tmin < depth)
        depth[box] = tmin[box]
        img_val[box] = 200.0
    return np.clip(img_val, 0, 255).astype(np.uint8), depth.astype(np.float32)
