"""Image helpers shared by the perception and synchronisation stages."""

from __future__ import annotations

import cv2
import numpy as np

from baseline.perception.errors import PerceptionInputError


def to_grey(image: np.ndarray) -> np.ndarray:
    """Grey uint8 (H, W) view of an RGB (H, W, 3) or grey (H, W) uint8 image."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise PerceptionInputError(f"images must be uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    if image.ndim == 2:
        return image
    raise PerceptionInputError(f"image must be (H, W, 3) RGB or (H, W) grey, got {image.shape}")


def pinhole_intrinsics(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """Intrinsics K (3 x 3) of a MuJoCo camera, OpenCV pixel-centre convention.

    MuJoCo cameras have square pixels and the optical axis through the image centre, so
    ``f = (height / 2) / tan(fovy / 2)`` and the principal point is ``((W - 1) / 2, (H - 1) / 2)``.

    Args:
        fovy_deg: vertical field of view [deg].
        width: image width [px].
        height: image height [px].
    """
    if not 0.0 < fovy_deg < 180.0 or width < 1 or height < 1:
        raise PerceptionInputError(
            f"need 0 < fovy < 180 deg and a positive size, got {fovy_deg}, {width}x{height}"
        )
    f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
