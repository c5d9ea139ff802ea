"""Generates envs/assets/floor_texture.png: a deterministic, feature-rich floor for visual odometry.

python scripts/make_floor_texture.py
"""

import cv2
import numpy as np


def main() -> None:
    """Draws 900 random boxes and ellipses over a tinted background (seed 7) and writes the PNG."""
    rng = np.random.default_rng(7)
    n = 512
    img = np.full((n, n, 3), (120, 105, 90), np.float32)
    low = cv2.resize(rng.normal(0, 18, (8, 8)).astype(np.float32), (n, n), interpolation=cv2.INTER_CUBIC)
    img += low[..., None]
    for _ in range(900):
        c = rng.uniform(0, n, 2).astype(int)
        s = rng.integers(3, 14, 2)
        col = rng.uniform(30, 230) + rng.normal(0, 12, 3)
        if rng.random() < 0.5:
            cv2.rectangle(img, tuple(int(v) for v in c - s), tuple(int(v) for v in c + s), col.tolist(), -1)
        else:
            centre, axes, angle = (int(c[0]), int(c[1])), (int(s[0]), int(s[1])), float(rng.uniform(0, 180))
            cv2.ellipse(img, centre, axes, angle, 0, 360, col.tolist(), -1)
    cv2.imwrite("envs/assets/floor_texture.png", np.clip(img, 0, 255).astype(np.uint8))


if __name__ == "__main__":
    main()
