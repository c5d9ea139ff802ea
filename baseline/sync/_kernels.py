"""Compiled per-frame loop of the visual feedback (numba).

The contrast test of the tracked points (:meth:`VisualFeedback._textured`) takes a patch's standard
deviation around each point; a Python loop over the points cost about 1 ms a frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIZE_EXEMPT = "numba kernels"


@njit(cache=True)
def patch_contrast(grey, pixels, candidates, half, min_std):
    """Which points have a patch standard deviation of at least ``min_std`` around them.

    Args:
        grey: (H, W) uint8 image.
        pixels: (N, 2) float32 points ``(u, v)`` [px].
        candidates: (N,) bool, the points to test (the others are False).
        half: half the patch side [px]; the patch is clipped at the image's top and left edges.
        min_std: least standard deviation [grey levels].

    Returns:
        (N,) bool.
    """
    h, w = grey.shape
    out = np.zeros(pixels.shape[0], dtype=np.bool_)
    for k in range(pixels.shape[0]):
        if not candidates[k]:
            continue
        u, v = np.int64(np.round(np.float64(pixels[k, 0]))), np.int64(np.round(np.float64(pixels[k, 1])))
        r0, r1 = max(v - half, 0), min(v + half + 1, h)
        c0, c1 = max(u - half, 0), min(u + half + 1, w)
        n = (r1 - r0) * (c1 - c0)
        if r1 <= r0 or c1 <= c0:
            continue
        total = 0.0
        for r in range(r0, r1):
            for c in range(c0, c1):
                total += grey[r, c]
        mean = total / n
        dev = 0.0
        for r in range(r0, r1):
            for c in range(c0, c1):
                d = grey[r, c] - mean
                dev += d * d
        out[k] = np.sqrt(dev / n) >= min_std
    return out
