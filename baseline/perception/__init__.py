"""Perception stages: RGB-D visual odometry, odometry fusion (Eqs. 6-7) and occupancy mapping.

Each stage is a class with a frozen options dataclass and one ``update`` method:

* :class:`VisualOdometry` (RGB-D image -> camera pose, honest validity flag),
* :class:`OdometryFusion` (encoder + visual odometry -> fused chest pose, Eq. 7),
* :class:`OccupancyMapper` (depth + camera pose -> 2-D grid; :func:`fuse_grids` merges robots).
"""

from baseline.perception.errors import (
    PerceptionConfigError,
    PerceptionError,
    PerceptionInputError,
    PerceptionStateError,
)
from baseline.perception.fusion import FusedPose, FusionOptions, OdometryFusion
from baseline.perception.mapping import (
    Footprint,
    MappingOptions,
    MapUpdate,
    OccupancyGrid,
    OccupancyMapper,
    footprint_pixel_mask,
    fuse_grids,
    pair_footprints,
    pair_pixel_mask,
)
from baseline.perception.transforms import ChestVelocity, Pose2D
from baseline.perception.visual_odometry import (
    VisualOdometry,
    VisualOdometryOptions,
    VisualOdometryResult,
)

__all__ = [
    "ChestVelocity",
    "Footprint",
    "FusedPose",
    "FusionOptions",
    "MapUpdate",
    "MappingOptions",
    "OccupancyGrid",
    "OccupancyMapper",
    "OdometryFusion",
    "PerceptionConfigError",
    "PerceptionError",
    "PerceptionInputError",
    "PerceptionStateError",
    "Pose2D",
    "VisualOdometry",
    "VisualOdometryOptions",
    "VisualOdometryResult",
    "footprint_pixel_mask",
    "fuse_grids",
    "pair_footprints",
    "pair_pixel_mask",
]
