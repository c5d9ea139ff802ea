"""Reference mask of the other robot for the visual feedback (Sec. 6.2, Fig. 8).

The paper photographed one Nao from the other at the synchronised position, painted the background a
uniform grey and blurred some edges so that the contour of the cropped robot does not yield false
corners. Here the "photograph" is a rendering and the cut-out comes from MuJoCo's segmentation
rendering (``mujoco.Renderer.enable_segmentation_rendering``), whose pixels hold ``(object id,
object type)``; the caller passes the geom ids of the other robot.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.images import to_grey

MJOBJ_GEOM = 5
"""``mujoco.mjtObj.mjOBJ_GEOM``: the object type of a geom in a segmentation image."""


@dataclass(frozen=True)
class MaskOptions:
    """How the reference image is cut out.

    Attributes:
        background_grey: uniform grey level painted over the background [0-255].
        edge_blur_px: width of the blurred band across the mask contour [px] (0: hard edge).
        erode_px: features are only taken this far inside the mask [px], so that the blurred
            contour does not give corners.
    """

    background_grey: int = 128
    edge_blur_px: int = 3
    erode_px: int = 2

    def __post_init__(self) -> None:
        if not 0 <= self.background_grey <= 255:
            raise PerceptionConfigError(f"background_grey must be in [0, 255], got {self.background_grey}")
        if self.edge_blur_px < 0 or self.erode_px < 0:
            raise PerceptionConfigError(
                f"edge_blur_px and erode_px must be >= 0, got {self.edge_blur_px}, {self.erode_px}"
            )


@dataclass(frozen=True)
class ReferenceMask:
    """A cut-out reference image of the other robot.

    Attributes:
        image: grey reference image (H, W) uint8, background painted uniform grey, edges blurred.
        mask: pixels of the other robot (H, W) bool.
        feature_mask: where reference features may be taken (H, W) uint8 (255 inside): the mask
            eroded by ``erode_px``.
    """

    image: np.ndarray
    mask: np.ndarray
    feature_mask: np.ndarray


def robot_mask(segmentation: np.ndarray, geom_ids: Iterable[int]) -> np.ndarray:
    """Pixels whose segmentation belongs to one of ``geom_ids``.

    Args:
        segmentation: MuJoCo segmentation image (H, W, 2) int (object id, object type), or (H, W)
            geom ids.
        geom_ids: geom ids of the robot to keep.

    Returns:
        (H, W) bool mask.
    """
    seg = np.asarray(segmentation)
    ids = np.fromiter((int(g) for g in geom_ids), dtype=np.int64)
    if ids.size == 0:
        raise PerceptionInputError("geom_ids is empty: no robot geom to build the mask from")
    if seg.ndim == 3 and seg.shape[2] == 2:
        return np.isin(seg[..., 0], ids) & (seg[..., 1] == MJOBJ_GEOM)
    if seg.ndim == 2:
        return np.isin(seg, ids)
    raise PerceptionInputError(
        f"segmentation must be (H, W, 2) (id, type) or (H, W) ids, got shape {seg.shape}"
    )


class MaskBuilder:
    """Builds the reference cut-out of the other robot from one rendering and its segmentation.

    Args:
        options: cut-out options (defaults: :class:`MaskOptions`).
    """

    def __init__(self, options: MaskOptions | None = None) -> None:
        self.options = options if options is not None else MaskOptions()

    def build(self, image: np.ndarray, segmentation: np.ndarray, geom_ids: Iterable[int]) -> ReferenceMask:
        """Cut the other robot out of ``image``.

        Args:
            image: RGB (H, W, 3) or grey (H, W) uint8 image taken at the synchronised position.
            segmentation: matching segmentation image (see :func:`robot_mask`).
            geom_ids: geom ids of the other robot.

        Returns:
            The reference image, the robot mask and the feature mask.
        """
        grey = to_grey(image)
        mask = robot_mask(segmentation, geom_ids)
        if mask.shape != grey.shape:
            raise PerceptionInputError(f"segmentation {mask.shape} and image {grey.shape} sizes differ")
        if not mask.any():
            raise PerceptionInputError("the other robot is not visible: its mask is empty")
        opts = self.options
        alpha = mask.astype(np.float32)
        if opts.edge_blur_px > 0:
            k = 2 * opts.edge_blur_px + 1
            alpha = cv2.GaussianBlur(alpha, (k, k), 0) * mask
            # feather only inwards: the background stays exactly grey
        out = alpha * grey.astype(np.float32) + (1.0 - alpha) * opts.background_grey
        cut = np.clip(np.rint(out), 0, 255).astype(np.uint8)
        feature_mask = mask.astype(np.uint8) * 255
        if opts.erode_px > 0:
            k = 2 * opts.erode_px + 1
            feature_mask = cv2.erode(feature_mask, np.ones((k, k), np.uint8))
        return ReferenceMask(image=cut, mask=mask, feature_mask=feature_mask)
