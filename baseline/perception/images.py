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
