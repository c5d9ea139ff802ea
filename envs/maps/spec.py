"""Map specifications: the room, its floor obstacles, and the carried pair's start and goal.

Units are metres and radians; poses are top-view ``(x, y, theta)``. ``MapSpec.start`` and
``MapSpec.goal`` are *table-centre* poses with ``theta`` pointing from robot 1 towards robot 2
(see :mod:`envs.geometry`). Every obstacle blocks the whole pair whatever its height: obstacles
stand on the floor, where the robots' legs are, and the table (0.2-0.35 m high) passes over none
of the 0.3-0.6 m boxes the maps use.

All classes validate in ``__post_init__`` and raise :class:`envs.errors.MapError` with a message
that names the field and its valid range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs import geometry as geo
from envs.errors import MapError
from envs.maps._polygons import convex_circle_overlap, convex_overlap, rect_corners
from envs.maps.grid import OccupancyGrid, rasterise


def _number(owner: str, name: str, value: object, positive: bool = False, unit: str = "m") -> float:
    """Coerce a field to float, raising MapError when it is not a finite (positive) number."""
    valid = f"a positive finite number [{unit}]" if positive else f"a finite number [{unit}]"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MapError(f"{owner}.{name} must be {valid}, got {value!r} ({type(value).__name__})")
    out = float(value)
    if not math.isfinite(out) or (positive and out <= 0.0):
        raise MapError(f"{owner}.{name} must be {valid}, got {out!r}")
    return out


@dataclass(frozen=True)
class Pose2D:
    """A planar pose.

    Attributes:
        x: position x [m].
        y: position y [m].
        theta: heading, counter-clockwise from the world x axis [rad].
    """

    x: float
    y: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _number("Pose2D", "x", self.x))
        object.__setattr__(self, "y", _number("Pose2D", "y", self.y))
        object.__setattr__(self, "theta", _number("Pose2D", "theta", self.theta, unit="rad"))


@dataclass(frozen=True)
class BoxObstacle:
    """A box standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        size_x: full extent along the box's own x axis [m], > 0.
        size_y: full extent along the box's own y axis [m], > 0.
        height: full height [m], > 0.
        yaw: rotation about the vertical axis [rad].
    """

    x: float
    y: float
    size_x: float
    size_y: float
    height: float
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            object.__setattr__(self, name, _number("BoxObstacle", name, getattr(self, name)))
        for name in ("size_x", "size_y", "height"):
            value = _number("BoxObstacle", name, getattr(self, name), positive=True)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "yaw", _number("BoxObstacle", "yaw", self.yaw, unit="rad"))

    def polygon(self) -> np.ndarray:
        """Top-view corners, ``(4, 2)`` counter-clockwise [m]."""
        return rect_corners(self.x, self.y, self.size_x / 2, self.size_y / 2, self.yaw)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounds ``(x_min, y_min, x_max, y_max)`` of the top view [m]."""
        poly = self.polygon()
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def moved(self, pose: Pose2D) -> BoxObstacle:
        """The same box at another centre and yaw (``pose.theta``)."""
        return BoxObstacle(pose.x, pose.y, self.size_x, self.size_y, self.height, pose.theta)


@dataclass(frozen=True)
class CylinderObstacle:
    """A vertical cylinder standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        radius: radius [m], > 0.
        height: full height [m], > 0.
    """

    x: float
    y: float
    radius: float
    height: float

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            object.__setattr__(self, name, _number("CylinderObstacle", name, getattr(self, name)))
        for name in ("radius", "height"):
            value = _number("CylinderObstacle", name, getattr(self, name), positive=True)
            object.__setattr__(self, name, value)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounds ``(x_min, y_min, x_max, y_max)`` of the top view [m]."""
        r = self.radius
        return self.x - r, self.y - r, self.x + r, self.y + r

    def moved(self, pose: Pose2D) -> CylinderObstacle:
        """The same cylinder at another centre (``pose.theta`` is ignored)."""
        return CylinderObstacle(pose.x, pose.y, self.radius, self.height)


Obstacle = BoxObstacle | CylinderObstacle
"""Any static obstacle."""


@dataclass(frozen=True)
class MovingObstacle:
    """A scripted move: obstacle ``index`` jumps to ``pose`` at simulated time ``time_s``.

    Attributes:
        index: index into ``MapSpec.obstacles``.
        time_s: simulated time of the move [s], >= 0.
        pose: new centre and yaw of the obstacle [m, rad].
    """

    index: int
    time_s: float
    pose: Pose2D

    def __post_init__(self) -> None:
        if isinstance(self.index, bool) or not isinstance(self.index, (int, np.integer)):
            raise MapError(f"MovingObstacle.index must be an integer obstacle index, got {self.index!r}")
        object.__setattr__(self, "index", int(self.index))
        time_s = _number("MovingObstacle", "time_s", self.time_s, unit="s")
        if time_s < 0:
            raise MapError(f"MovingObstacle.time_s must be >= 0 [s], got {time_s}")
        object.__setattr__(self, "time_s", time_s)
        if not isinstance(self.pose, Pose2D):
            raise MapError(f"MovingObstacle.pose must be a Pose2D, got {type(self.pose).__name__}")


def pair_footprint(pose: Pose2D) -> list[np.ndarray]:
    """Top-view polygons of the carried pair in its nominal configuration.

    The nominal configuration has both robots on the table's long axis, facing each other, each
    pelvis ``PELVIS_TO_TABLE_CENTRE`` from the table centre (robot 1 behind, robot 2 ahead along
    ``pose.theta``). The arms are the band between each robot's front edge and the table's short
    edge, as wide as the hands' span.

    Args:
        pose: table-centre pose, theta from robot 1 towards robot 2 [m, rad].

    Returns:
        Five ``(4, 2)`` counter-clockwise polygons [m]: robot 1, robot 2, table top, arms of
        robot 1, arms of robot 2.
    """
    c, s = math.cos(pose.theta), math.sin(pose.theta)

    def along(dist: float) -> tuple[float, float]:
        return pose.x + dist * c, pose.y + dist * s

    d = geo.PELVIS_TO_TABLE_CENTRE
    robot_half = (geo.ROBOT_FOOTPRINT_LENGTH / 2, geo.ROBOT_FOOTPRINT_WIDTH / 2)
    table_end = geo.TABLE_TOP_LENGTH / 2
    robot_front = d - geo.ROBOT_FOOTPRINT_LENGTH / 2
    arm_mid = (table_end + robot_front) / 2
    arm_half = (max(robot_front - table_end, 0.0) / 2 + 1e-3, geo.HAND_HALF_SPACING)
    return [
        rect_corners(*along(-d), *robot_half, pose.theta),
        rect_corners(*along(d), *robot_half, pose.theta),
        rect_corners(pose.x, pose.y, table_end, geo.TABLE_TOP_WIDTH / 2, pose.theta),
        rect_corners(*along(-arm_mid), *arm_half, pose.theta),
        rect_corners(*along(arm_mid), *arm_half, pose.theta),
    ]


def _describe(obstacle: Obstacle) -> str:
    kind = "box" if isinstance(obstacle, BoxObstacle) else "cylinder"
    return f"{kind} at x={obstacle.x:.3f}, y={obstacle.y:.3f}"


def _obstacle_overlaps(poly: np.ndarray, obstacle: Obstacle) -> bool:
    if isinstance(obstacle, BoxObstacle):
        return convex_overlap(poly, obstacle.polygon())
    return convex_circle_overlap(poly, (obstacle.x, obstacle.y), obstacle.radius)


@dataclass(frozen=True)
class MapSpec:
    """A room with floor obstacles and the pair's start and goal.

    Attributes:
        name: map name, non-empty.
        room: ``(x_min, y_min, x_max, y_max)`` of the room's floor [m]; walls bound it.
        obstacles: static obstacles (boxes and cylinders), each inside the room.
        start: table-centre start pose [m, rad]; the pair footprint must fit inside the room, clear
            of obstacles.
        goal: table-centre goal pose [m, rad]; same constraints as ``start``.
        moving: scripted obstacle moves (see :class:`MovingObstacle`), default none.
        description: free text.
    """

    name: str
    room: tuple[float, float, float, float]
    obstacles: tuple[Obstacle, ...]
    start: Pose2D
    goal: Pose2D
    moving: tuple[MovingObstacle, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise MapError(f"MapSpec.name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.description, str):
            raise MapError(f"MapSpec.description must be a string, got {self.description!r}")
        self._check_room()
        self._check_obstacles()
        for field in ("start", "goal"):
            self._check_pair_pose(field, getattr(self, field))
        self._check_moving()

    def _check_room(self) -> None:
        room = self.room
        if isinstance(room, (str, bytes)) or not hasattr(room, "__len__") or len(room) != 4:
            raise MapError(f"MapSpec.room must be (x_min, y_min, x_max, y_max) [m], 4 numbers, got {room!r}")
        names = ("x_min", "y_min", "x_max", "y_max")
        values = tuple(_number("MapSpec.room", n, v) for n, v in zip(names, room, strict=True))
        if values[2] <= values[0] or values[3] <= values[1]:
            raise MapError(f"MapSpec.room must satisfy x_min < x_max and y_min < y_max [m], got {values}")
        object.__setattr__(self, "room", values)

    def _check_obstacles(self) -> None:
        if not isinstance(self.obstacles, (tuple, list)):
            raise MapError(
                "MapSpec.obstacles must be a tuple of BoxObstacle/CylinderObstacle, "
                f"got {type(self.obstacles).__name__}"
            )
        obstacles = tuple(self.obstacles)
        for i, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, (BoxObstacle, CylinderObstacle)):
                raise MapError(
                    f"MapSpec.obstacles[{i}] must be a BoxObstacle or CylinderObstacle, "
                    f"got {type(obstacle).__name__}"
                )
            self._check_inside_room(f"obstacles[{i}] ({_describe(obstacle)})", obstacle.bounds())
        object.__setattr__(self, "obstacles", obstacles)

    def _check_inside_room(self, what: str, bounds: tuple[float, float, float, float]) -> None:
        x0, y0, x1, y1 = self.room
        tol = 1e-9
        if bounds[0] < x0 - tol or bounds[2] > x1 + tol:
            raise MapError(
                f"MapSpec.{what} extends outside the room: its x extent "
                f"[{bounds[0]:.3f}, {bounds[2]:.3f}] must lie within the room's x range "
                f"[{x0:.3f}, {x1:.3f}] [m]"
            )
        if bounds[1] < y0 - tol or bounds[3] > y1 + tol:
            raise MapError(
                f"MapSpec.{what} extends outside the room: its y extent "
                f"[{bounds[1]:.3f}, {bounds[3]:.3f}] must lie within the room's y range "
                f"[{y0:.3f}, {y1:.3f}] [m]"
            )

    def _check_pair_pose(self, field: str, pose: Pose2D) -> None:
        if not isinstance(pose, Pose2D):
            raise MapError(f"MapSpec.{field} must be a Pose2D, got {type(pose).__name__}")
        where = f"{field} (x={pose.x:.3f}, y={pose.y:.3f}, theta={pose.theta:.3f})"
        polys = pair_footprint(pose)
        pts = np.concatenate(polys)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self._check_inside_room(f"{where} pair footprint", (lo[0], lo[1], hi[0], hi[1]))
        hit = self.footprint_collisions(pose)
        if hit:
            names = ", ".join(f"obstacles[{i}] ({_describe(self.obstacles[i])})" for i in hit[:3])
            raise MapError(
                f"MapSpec.{where}: the pair footprint (robots, arms and table) must be clear of "
                f"every obstacle, but it overlaps {names}"
            )

    def _check_moving(self) -> None:
        if not isinstance(self.moving, (tuple, list)):
            raise MapError(
                f"MapSpec.moving must be a tuple of MovingObstacle, got {type(self.moving).__name__}"
            )
        moving = tuple(self.moving)
        n = len(self.obstacles)
        for k, move in enumerate(moving):
            if not isinstance(move, MovingObstacle):
                raise MapError(f"MapSpec.moving[{k}] must be a MovingObstacle, got {type(move).__name__}")
            if not 0 <= move.index < n:
                valid = f"0..{n - 1}" if n else "none: the map has no obstacles"
                raise MapError(
                    f"MapSpec.moving[{k}].index must be an index into obstacles (valid: {valid}), "
                    f"got {move.index}"
                )
            moved = self.obstacles[move.index].moved(move.pose)
            self._check_inside_room(f"moving[{k}] ({_describe(moved)})", moved.bounds())
        object.__setattr__(self, "moving", moving)

    def footprint_collisions(self, pose: Pose2D, time_s: float | None = None) -> list[int]:
        """Indices of the obstacles that the nominal pair footprint at ``pose`` overlaps.

        Args:
            pose: table-centre pose [m, rad].
            time_s: simulated time [s] at which to take the obstacles (``obstacles_at``); None
                uses the static obstacles.

        Returns:
            Sorted obstacle indices (empty when the pose is clear).
        """
        obstacles = self.obstacles if time_s is None else self.obstacles_at(time_s)
        polys = pair_footprint(pose)
        pts = np.concatenate(polys)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        hits = []
        for i, obstacle in enumerate(obstacles):
            b = obstacle.bounds()
            if b[0] >= hi[0] or b[2] <= lo[0] or b[1] >= hi[1] or b[3] <= lo[1]:
                continue
            if any(_obstacle_overlaps(poly, obstacle) for poly in polys):
                hits.append(i)
        return hits

    def obstacles_at(self, time_s: float) -> tuple[Obstacle, ...]:
        """The obstacles after applying every move with ``move.time_s <= time_s``.

        Args:
            time_s: simulated time [s].

        Returns:
            Obstacles in the same order as ``self.obstacles``.
        """
        current = list(self.obstacles)
        for move in sorted(self.moving, key=lambda m: m.time_s):
            if move.time_s <= time_s:
                current[move.index] = self.obstacles[move.index].moved(move.pose)
        return tuple(current)

    def occupancy_grid(
        self,
        resolution: float = 0.025,
        conservative: bool = False,
        time_s: float | None = None,
        walls: bool = True,
    ) -> OccupancyGrid:
        """Rasterise the room into an occupancy grid, boundary cells marked as walls.

        Args:
            resolution: cell side [m], > 0.
            conservative: False marks cells whose centre is inside an obstacle; True marks every
                cell an obstacle overlaps.
            time_s: simulated time [s] for the moving obstacles; None uses the static layout.
            walls: mark the boundary cells (outer ring) as occupied.

        Returns:
            The grid (origin = the room's lower-left corner).
        """
        obstacles = self.obstacles if time_s is None else self.obstacles_at(time_s)
        boxes = [(o.polygon(), o.bounds()) for o in obstacles if isinstance(o, BoxObstacle)]
        circles = [(o.x, o.y, o.radius) for o in obstacles if isinstance(o, CylinderObstacle)]
        return rasterise(self.room, boxes, circles, resolution, conservative, walls)
