"""2-D occupancy mapping from the head cameras' depth (Sec. 3.1).

Each depth pixel (subsampled) is lifted to the world with the camera's pose (the robot's fused
pose times the camera's pose in the chest frame from the kinematics). Points in the obstacle
height band mark their cell as an obstacle; points on the ground mark it free. Points inside the
footprints of the two robots and the table (placed from the fused poses, see
:func:`pair_footprints`) are dropped, so the pair never maps itself. Both robots feed the same
mapper, or each its own and :func:`fuse_grids` merges them.

The default is deterministic, as RTAB-Map's grids in the paper: a cell is an obstacle once it
has been hit in ``min_hits`` frames, free if it was seen as ground and never as an obstacle.
``mode="log_odds"`` keeps a clamped log-odds per cell instead (obstacles can be cleared).

Grid convention (what the planner takes): ``occupied[row, col]`` with row = y, col = x;
``origin`` is the world (x, y) of cell (0, 0)'s lower-left corner; ``resolution`` in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from baseline.perception._kernels import bin_points, hidden_pixels
from baseline.perception.errors import PerceptionConfigError, PerceptionInputError
from baseline.perception.transforms import check_transform


@dataclass(frozen=True)
class MappingOptions:
    """Options of the occupancy mapper.

    Attributes:
        resolution: cell size [m].
        obstacle_min_height: lowest point that is an obstacle [m].
        obstacle_max_height: highest point that is an obstacle [m] (higher: ignored).
        ground_max_height: points below this are ground (free) [m].
        min_range: nearest usable depth [m].
        max_range: farthest usable depth [m].
        pixel_stride: use one pixel in ``stride x stride``.
        mode: ``"deterministic"`` (the paper) or ``"log_odds"``.
        min_hits: frames in which a cell must be hit to become an obstacle (deterministic).
        depth_median_px: median filter over this many pixels square (3 or 5) applied to each
            depth image before it is lifted (0: none). Depth noise smears obstacle faces along
            the rays: cells in front of a face collect hits and the faces thicken until gaps
            close; the median keeps the faces' edges and cuts the noise about threefold.
        carve_height: each point's ray marks the cells it crosses below this height as seen
            free (log-odds mode: the noise's stray points and an obstacle's old place are cleared)
            [m]; 0: no carving. Keep it at or below the lowest obstacle mapped: a ray higher up
            may pass over one.
        min_cell_points: obstacle points a cell needs in one image to count as hit (a real face
            gives tens at the pipeline's stride within 3.5 m; depth noise gives stray ones).
        log_odds_hit: log-odds added per frame with an obstacle hit in the cell.
        log_odds_free: log-odds added per frame with only ground points in the cell (< 0).
        log_odds_clamp: bound of the log-odds magnitude.
    """

    resolution: float = 0.05
    obstacle_min_height: float = 0.04
    obstacle_max_height: float = 0.8
    ground_max_height: float = 0.02
    min_range: float = 0.2
    max_range: float = 3.5
    pixel_stride: int = 2
    mode: Literal["deterministic", "log_odds"] = "deterministic"
    min_hits: int = 2
    depth_median_px: int = 0
    carve_height: float = 0.0
    min_cell_points: int = 1
    log_odds_hit: float = 0.85
    log_odds_free: float = -0.4
    log_odds_clamp: float = 5.0

    def __post_init__(self) -> None:
        if self.resolution <= 0:
            raise PerceptionConfigError(f"resolution must be > 0 m, got {self.resolution}")
        if not self.ground_max_height <= self.obstacle_min_height < self.obstacle_max_height:
            raise PerceptionConfigError(
                "need ground_max_height <= obstacle_min_height < obstacle_max_height, got "
                f"{self.ground_max_height}, {self.obstacle_min_height}, {self.obstacle_max_height}"
            )
        if not 0 < self.min_range < self.max_range:
            raise PerceptionConfigError(
                f"need 0 < min_range < max_range, got {self.min_range}, {self.max_range}"
            )
        if self.pixel_stride < 1 or self.min_hits < 1 or self.min_cell_points < 1:
            raise PerceptionConfigError("pixel_stride, min_hits and min_cell_points must be >= 1")
        if not 0.0 <= self.carve_height <= self.obstacle_max_height:
            raise PerceptionConfigError(
                f"carve_height must be in [0, obstacle_max_height], got {self.carve_height}"
            )
        if self.depth_median_px not in (0, 3, 5):
            raise PerceptionConfigError(f"depth_median_px must be 0, 3 or 5, got {self.depth_median_px}")
        if self.mode not in ("deterministic", "log_odds"):
            raise PerceptionConfigError(f"mode must be 'deterministic' or 'log_odds', got {self.mode!r}")
        if self.log_odds_hit <= 0 or self.log_odds_free >= 0 or self.log_odds_clamp <= 0:
            raise PerceptionConfigError("need log_odds_hit > 0, log_odds_free < 0, clamp > 0")


@dataclass(frozen=True)
class Footprint:
    """An oriented rectangle on the ground whose points are not mapped (a robot, the table).

    Attributes:
        x: centre x [m].
        y: centre y [m].
        yaw: orientation of the length axis [rad].
        length: extent along the length axis [m].
        width: extent across [m].
    """

    x: float
    y: float
    yaw: float
    length: float
    width: float

    def contains(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Which world points ``(px, py)`` [m] lie inside the rectangle."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        dx, dy = px - self.x, py - self.y
        u, v = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(u) <= 0.5 * self.length) & (np.abs(v) <= 0.5 * self.width)


@dataclass(frozen=True)
class OccupancyGrid:
    """A 2-D occupancy grid for the planner.

    Attributes:
        occupied: (ny, nx) bool, row = y, col = x.
        known: (ny, nx) bool, cells observed at least once (free or obstacle).
        resolution: cell size [m].
        origin: world (x, y) of cell (0, 0)'s lower-left corner [m].
    """

    occupied: np.ndarray
    known: np.ndarray
    resolution: float
    origin: tuple[float, float]


@dataclass(frozen=True)
class MapUpdate:
    """What one depth image contributed.

    Attributes:
        n_points: usable points (in range, inside the grid, in the obstacle or ground band,
            outside the footprints).
        n_obstacle: of those, points in the obstacle band.
        n_ground: of those, ground points.
        n_excluded: points in range, inside the grid and in a band, dropped because they fell in
            a footprint.
    """

    n_points: int
    n_obstacle: int
    n_ground: int
    n_excluded: int


def pair_footprints(
    pose_r1: Sequence[float],
    pose_r2: Sequence[float],
    robot_length: float = 0.22,
    robot_width: float = 0.34,
    table_width: float = 0.30,
    margin: float = 0.05,
) -> tuple[Footprint, ...]:
    """Footprints of the two robots and the table between them, from their (fused) poses.

    The table spans the two robots' chest frames (its ends sit in their hands), so its footprint
    is the rectangle joining the two poses.

    Args:
        pose_r1: robot 1's chest pose (x, y, yaw) [m, m, rad].
        pose_r2: robot 2's chest pose.
        robot_length: a robot's footprint along its heading [m].
        robot_width: a robot's footprint across, arms included [m].
        table_width: the table's width [m].
        margin: added on every side [m].

    Returns:
        Footprints of robot 1, robot 2 and the table.
    """
    (x1, y1, a1), (x2, y2, a2) = pose_r1, pose_r2
    span = float(np.hypot(x2 - x1, y2 - y1))
    heading = float(np.arctan2(y2 - y1, x2 - x1))
    m2 = 2.0 * margin
    return (
        Footprint(x1, y1, a1, robot_length + m2, robot_width + m2),
        Footprint(x2, y2, a2, robot_length + m2, robot_width + m2),
        Footprint(0.5 * (x1 + x2), 0.5 * (y1 + y2), heading, span, table_width + m2),
    )


def median_depth(depth: np.ndarray, size: int) -> np.ndarray:
    """A depth image's median over ``size x size`` pixels (3 or 5), edges kept (OpenCV).

    Args:
        depth: planar depth (H, W) [m]; 0, inf or NaN where nothing was hit (all taken as 0).
        size: the window's side [px].

    Returns:
        (H, W) float32 [m], 0 where nothing was hit.

    Raises:
        PerceptionConfigError: a window other than 3 or 5 pixels.
        PerceptionInputError: an image that is not 2-D.
    """
    import cv2

    if size not in (3, 5):
        raise PerceptionConfigError(f"median size must be 3 or 5 pixels, got {size}")
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise PerceptionInputError(f"depth must be (H, W), got {depth.shape}")
    finite = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    return cv2.medianBlur(finite, size)


class OccupancyMapper:
    """Accumulates depth images of any number of cameras into one world-frame grid.

    Args:
        shape: grid size ``(ny, nx)`` [cells].
        origin: world (x, y) of cell (0, 0)'s lower-left corner [m].
        options: options (defaults: :class:`MappingOptions`).
    """

    def __init__(
        self,
        shape: tuple[int, int],
        origin: tuple[float, float],
        options: MappingOptions | None = None,
    ) -> None:
        self.options = options if options is not None else MappingOptions()
        ny, nx = (int(v) for v in shape)
        if ny < 1 or nx < 1:
            raise PerceptionConfigError(f"grid shape must be positive, got {shape}")
        self.shape = (ny, nx)
        self.origin = (float(origin[0]), float(origin[1]))
        self._hits = np.zeros(self.shape, dtype=np.int32)
        self._free = np.zeros(self.shape, dtype=np.int32)
        self._log_odds = np.zeros(self.shape, dtype=np.float64)
        self._pixels: tuple[np.ndarray, np.ndarray] | None = None

    def update(
        self,
        depth: np.ndarray,
        K: np.ndarray,
        camera_in_world: np.ndarray,
        exclude: Sequence[Footprint] = (),
    ) -> MapUpdate:
        """Add one depth image.

        Args:
            depth: planar depth (H, W) [m] (inf or NaN where nothing was hit).
            K: intrinsics (3 x 3) [px].
            camera_in_world: pose (4 x 4) of the OpenCV camera frame in the world (from the
                robot's fused pose and its kinematics).
            exclude: footprints whose points are dropped (the robots and the table).

        Returns:
            Point counts of this image.
        """
        opts = self.options
        if np.ndim(depth) != 2:
            raise PerceptionInputError(f"depth must be (H, W), got {np.shape(depth)}")
        if opts.depth_median_px:
            depth = median_depth(depth, opts.depth_median_px)
        depth = np.asarray(depth, dtype=np.float64)
        K = np.asarray(K, dtype=float)
        if K.shape != (3, 3):
            raise PerceptionInputError(f"K must be 3x3, got {K.shape}")
        T = check_transform(camera_in_world, "camera_in_world")
        u, v = self._pixel_grid(depth.shape)
        z = depth[v, u]
        keep = np.isfinite(z) & (z >= opts.min_range) & (z <= opts.max_range)
        u, v, z = u[keep], v[keep], z[keep]
        pts_c = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])
        pts = T[:3, :3] @ pts_c + T[:3, 3:4]
        fps = footprint_rows(exclude)
        n_points, n_obstacle, n_ground, n_excluded = bin_points(
            pts,
            np.array(self.origin),
            float(opts.resolution),
            np.array([opts.obstacle_min_height, opts.obstacle_max_height, opts.ground_max_height]),
            fps,
            self._hits,
            self._free,
            self._log_odds,
            np.array([opts.log_odds_hit, opts.log_odds_free, opts.log_odds_clamp]),
            np.ascontiguousarray(T[:3, 3]),
            float(opts.carve_height),
            int(opts.min_cell_points),
        )
        return MapUpdate(n_points=n_points, n_obstacle=n_obstacle, n_ground=n_ground, n_excluded=n_excluded)

    def _pixel_grid(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        if self._pixels is None or self._pixels[0].shape != shape:
            s = self.options.pixel_stride
            v, u = np.mgrid[0 : shape[0] : s, 0 : shape[1] : s]
            self._pixels = (u, v)
        return self._pixels[0].ravel(), self._pixels[1].ravel()

    def grid(self) -> OccupancyGrid:
        """The current grid (a copy)."""
        opts = self.options
        if opts.mode == "deterministic":
            occupied = self._hits >= opts.min_hits
        else:
            occupied = self._log_odds > 0.0
        known = (self._hits > 0) | (self._free > 0)
        return OccupancyGrid(occupied.copy(), known, opts.resolution, self.origin)


def fuse_grids(grids: Sequence[OccupancyGrid]) -> OccupancyGrid:
    """Merge grids of the same geometry (one per robot): obstacle in any, known in any.

    Raises:
        PerceptionInputError: no grid, or grids of different shape, resolution or origin.
    """
    if not grids:
        raise PerceptionInputError("no grid to fuse")
    g0 = grids[0]
    for g in grids[1:]:
        if g.occupied.shape != g0.occupied.shape or g.resolution != g0.resolution or g.origin != g0.origin:
            raise PerceptionInputError(
                "grids to fuse must share shape, resolution and origin, got "
                f"{g.occupied.shape}/{g.resolution}/{g.origin} and "
                f"{g0.occupied.shape}/{g0.resolution}/{g0.origin}"
            )
    occupied = np.logical_or.reduce([g.occupied for g in grids])
    known = np.logical_or.reduce([g.known for g in grids])
    return OccupancyGrid(occupied, known, g0.resolution, g0.origin)


def footprint_rows(footprints: Sequence[Footprint]) -> np.ndarray:
    """Footprints as the kernels' (F, 6) rows ``(x, y, cos yaw, sin yaw, length / 2, width / 2)`` [m]."""
    rows = [(f.x, f.y, np.cos(f.yaw), np.sin(f.yaw), 0.5 * f.length, 0.5 * f.width) for f in footprints]
    return np.array(rows, dtype=np.float64).reshape(-1, 6)


def footprint_pixel_mask(
    depth: np.ndarray,
    K: np.ndarray,
    camera_in_ground: np.ndarray,
    footprints: Sequence[Footprint],
    min_height: float = 0.02,
) -> np.ndarray:
    """Pixels that do *not* see the robots or the table: True where features may be taken.

    A geometric mask from the known relative positions: each pixel is lifted with its depth into a
    ground frame (z up from the floor, for example the robot's chest frame dropped to the floor)
    and masked out when it falls inside one of the footprints above ``min_height``.

    Args:
        depth: planar depth (H, W) [m] (0, inf or NaN where nothing was hit).
        K: intrinsics (3 x 3) [px].
        camera_in_ground: pose (4 x 4) of the OpenCV camera frame in that ground frame.
        footprints: footprints in the same ground frame.
        min_height: points at or below this height are floor and kept [m].

    Returns:
        (H, W) bool mask.
    """
    depth = np.asarray(depth, dtype=np.float32)
    T = check_transform(camera_in_ground, "camera_in_ground")
    K = np.asarray(K, dtype=float)
    z = np.where(np.isfinite(depth), depth, np.float32(0.0))
    fps = footprint_rows(footprints)
    hidden = hidden_pixels(z, np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]), np.ascontiguousarray(T[:3, :3]),
                           np.ascontiguousarray(T[:3, 3]), fps, float(min_height))  # fmt: skip
    return ~hidden


def pair_pixel_mask(
    depth: np.ndarray,
    K: np.ndarray,
    camera_in_chest: np.ndarray,
    chest_height: float,
    partner_in_chest: Sequence[float],
    margin: float = 0.05,
) -> np.ndarray:
    """Mask for the visual odometry: hide the partner robot and the table (True = usable).

    Features on the partner and the table move with the camera, so they would tell the visual
    odometry that the robot stands still. Their place is known from the synchronised relative
    position, so a geometric mask (:func:`footprint_pixel_mask` of :func:`pair_footprints`) hides
    them; the floor under them stays usable.

    Args:
        depth: planar depth (H, W) [m].
        K: intrinsics (3 x 3) [px].
        camera_in_chest: pose (4 x 4) of the OpenCV camera frame in the chest frame (kinematics).
        chest_height: height of the chest frame above the floor [m] (leg kinematics).
        partner_in_chest: the partner's nominal chest pose (x, y, yaw) in this chest frame, for
            example ``(2 * PELVIS_TO_TABLE_CENTRE, 0, pi)`` [m, m, rad].
        margin: added around each footprint [m].

    Returns:
        (H, W) bool mask.
    """
    lift = np.eye(4)
    lift[2, 3] = float(chest_height)
    fps = pair_footprints((0.0, 0.0, 0.0), tuple(partner_in_chest), margin=margin)
    return footprint_pixel_mask(depth, K, lift @ check_transform(camera_in_chest, "camera_in_chest"), fps)
