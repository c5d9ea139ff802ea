"""Read and write ROS ``map_server`` occupancy maps (a YAML file plus a PGM/PNG/BMP image).

Reading follows nav2's ``map_io``. The YAML keys used are ``image`` (path, relative to the YAML
file), ``resolution`` [m/pixel], ``origin`` ``[x, y, yaw]`` and optionally ``negate`` (0),
``occupied_thresh`` (0.65), ``free_thresh`` (0.196) and ``mode`` (``trinary``, ``scale`` or
``raw``; default ``trinary``). Other keys (nav2's system-test maps have ``map_type``) are ignored,
as nav2 ignores them, with a :class:`UserWarning` naming them. ``origin`` is the world pose of the
image's lower-left corner, yaw counter-clockwise [rad]; the map's frame is that pose: pixel column
``i``, row ``j`` from the bottom is centred at ``(x, y) + R(yaw) ((i + 0.5) r, (j + 0.5) r)``.

Pixel semantics (map_server): with ``v`` the grey value (colour channels averaged) and ``max`` the
image's maximal value, ``p = (max - v) / max``, or ``p = v / max`` when ``negate``. ``trinary``:
occupied if ``p > occupied_thresh``, free if ``p < free_thresh``, unknown otherwise; ``scale``:
occupied if ``p >= occupied_thresh``, free if ``p < free_thresh``, unknown otherwise (the partial
values between are not obstacles here); in both, a pixel with alpha below the maximum is unknown.
``raw``: ``v`` is an occupancy percentage, ``p = v / 100`` with the trinary rule, and ``v > 100``
is unknown. Image row 0 is the *top* of the map (largest y).

As a :class:`MapSpec` (:func:`load_ros_map`), occupied cells become boxes, merged greedily into
maximal rectangles (extend a run to the right, then upwards while the whole run stays occupied): a
real map gives hundreds of boxes, not hundreds of thousands. A rotated map's boxes have its yaw;
its room is the axis-aligned bounding box of the rotated image, and the room outside the image is
walled off with axis-aligned boxes over the world cells (of the map's resolution) that reach out of
the image, so they overlap the image's edge by less than a cell diagonal.

Writing (:func:`save_ros_map`) follows nav2's ``map_saver`` in trinary mode (0 occupied, 254 free,
205 unknown).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from envs.errors import MapError
from envs.maps._images import read_image
from envs.maps.feasibility import pick_pair_poses
from envs.maps.spec import BoxObstacle, MapSpec, Pose2D

_REQUIRED = ("image", "resolution", "origin")
_OPTIONAL = ("negate", "occupied_thresh", "free_thresh", "mode")
_MODES = ("trinary", "scale", "raw")
_IMAGE_FORMATS = ("pgm", "png", "bmp")
_SAVED_GREY = {"occupied": 0, "free": 254, "unknown": 205}
"""The grey levels nav2's map_saver writes in trinary mode."""

def _num(path: Path, key: str, value: object) -> float:
    try:
        ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    except OverflowError:  # an integer beyond the floats
        ok = False
    if not ok:
        raise MapError(f"{path}: '{key}' must be a finite number, got {value!r}")
    return float(value)


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{path}: cannot read the ROS map YAML ({exc})") from exc
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: not valid YAML ({exc})") from exc
    used = ", ".join(_REQUIRED + _OPTIONAL)
    if not isinstance(data, Mapping):
        raise MapError(f"{path}: a ROS map YAML must be a mapping with keys {used}")
    for key in data:
        if key not in _REQUIRED + _OPTIONAL:
            warnings.warn(
                f"{path}: ignoring unknown key {key!r}; the keys used are {used}", UserWarning, stacklevel=3
            )
    for key in _REQUIRED:
        if key not in data:
            raise MapError(f"{path}: missing key {key!r}; required keys: {', '.join(_REQUIRED)}")
    return dict(data)


@dataclass(frozen=True, eq=False)
class RosMapCells:
    """A ROS map's classified cells.

    Attributes:
        occupied: ``(ny, nx)`` boolean, row 0 at the *bottom* (row = y in the map's frame).
        unknown: ``(ny, nx)`` boolean; the other cells are free.
        resolution: cell side [m].
        origin: world pose ``(x, y, yaw)`` of the lower-left corner [m, m, rad].
    """

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float, float]

    @property
    def free(self) -> np.ndarray:
        """``(ny, nx)`` boolean: the known-free cells."""
        return ~(self.occupied | self.unknown)

    def occupancy(self) -> np.ndarray:
        """``(ny, nx)`` int8 ROS occupancy values: 100 occupied, 0 free, -1 unknown."""
        return np.where(self.unknown, -1, np.where(self.occupied, 100, 0)).astype(np.int8)


def read_ros_map(yaml_path: str | Path) -> RosMapCells:
    """Read and classify a ROS map's cells (see the module docstring for the rules).

    Args:
        yaml_path: the map_server YAML file.

    Returns:
        The cells, resolution and origin pose.

    Raises:
        MapError: on a malformed YAML or image.
    """
    path = Path(yaml_path)
    data = _read_yaml(path)
    resolution = _num(path, "resolution", data["resolution"])
    if resolution <= 0:
        raise MapError(f"{path}: 'resolution' must be > 0 [m/pixel], got {resolution}")
    origin = data["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"{path}: 'origin' must be a list [x, y, yaw], got {origin!r}")
    ox, oy, oyaw = (_num(path, f"origin[{i}]", v) for i, v in enumerate(origin))
    negate = data.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: 'negate' must be 0 or 1, got {negate!r}")
    occ_t = _num(path, "occupied_thresh", data.get("occupied_thresh", 0.65))
    free_t = _num(path, "free_thresh", data.get("free_thresh", 0.196))
    if not 0.0 <= free_t < occ_t <= 1.0:
        raise MapError(
            f"{path}: thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1, "
            f"got free_thresh={free_t}, occupied_thresh={occ_t}"
        )
    mode = data.get("mode", "trinary")
    if mode not in _MODES:
        raise MapError(f"{path}: 'mode' must be one of {', '.join(_MODES)}, got {mode!r}")
    image_name = data["image"]
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{path}: 'image' must be a file name, got {image_name!r}")
    image, alpha, maxval = read_image(path.parent / image_name)
    if mode == "raw":
        p = image / 100.0
        occupied = (p > occ_t) & (image <= 100)
        free = (p < free_t) & (image <= 100)
    else:
        p = image / maxval if negate else (maxval - image) / maxval
        occupied = p >= occ_t if mode == "scale" else p > occ_t
        free = p < free_t
        if alpha is not None:
            opaque = alpha >= maxval
            occupied &= opaque
            free &= opaque
    unknown = ~(occupied | free)
    return RosMapCells(occupied[::-1].copy(), unknown[::-1].copy(), resolution, (ox, oy, oyaw))


def read_ros_cells(
    yaml_path: str | Path,
) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float]]:
    """:func:`read_ros_map` as ``(occupied, unknown, resolution [m], origin (x, y) [m])``, no yaw."""
    cells = read_ros_map(yaml_path)
    return cells.occupied, cells.unknown, cells.resolution, cells.origin[:2]


def merge_cells(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the occupied cells exactly with few rectangles (greedy, row-major).

    Args:
        occupied: ``(ny, nx)`` boolean array.

    Returns:
        Rectangles ``(row0, col0, row1, col1)``, half-open, disjoint, covering ``occupied``.
    """
    remaining = np.array(occupied, dtype=bool)
    ny = remaining.shape[0]
    rects = []
    for r in range(ny):
        while True:
            cols = np.flatnonzero(remaining[r])
            if cols.size == 0:
                break
            c0 = int(cols[0])
            gaps = np.flatnonzero(~remaining[r, c0:])
            c1 = c0 + (int(gaps[0]) if gaps.size else remaining.shape[1] - c0)
            r1 = r + 1
            while r1 < ny and remaining[r1, c0:c1].all():
                r1 += 1
            remaining[r:r1, c0:c1] = False
            rects.append((r, c0, r1, c1))
    return rects


def _outside_walls(
    room: tuple[float, float, float, float], to_map, size: tuple[float, float], res: float, height: float
) -> list[BoxObstacle]:
    """Merged axis-aligned boxes over the room's world cells (side ``res`` [m]) that reach outside the image.

    The image is ``size`` [m] in the map's frame (``to_map``); the last cells are clipped to the room.
    """
    x0, y0, x1, y1 = room
    xs = np.append(x0 + np.arange(max(1, math.ceil((x1 - x0) / res - 1e-9))) * res, x1)
    ys = np.append(y0 + np.arange(max(1, math.ceil((y1 - y0) / res - 1e-9))) * res, y1)
    u, v = to_map(*np.meshgrid(xs, ys))
    tol = 1e-6 * res
    inside = (u >= -tol) & (u <= size[0] + tol) & (v >= -tol) & (v <= size[1] + tol)
    # a square lies in the (convex) image when its four corners do
    outside = ~(inside[:-1, :-1] & inside[1:, :-1] & inside[:-1, 1:] & inside[1:, 1:])
    return [
        BoxObstacle((xs[c0] + xs[c1]) / 2, (ys[r0] + ys[r1]) / 2, xs[c1] - xs[c0], ys[r1] - ys[r0], height)
        for r0, c0, r1, c1 in merge_cells(outside)
    ]


def load_ros_map(
    yaml_path: str | Path,
    obstacle_height: float = 0.5,
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    unknown_as_occupied: bool = True,
    name: str | None = None,
    goal_distance: float = 2.3,
) -> MapSpec:
    """Load a ROS map_server map as a :class:`MapSpec` of merged box obstacles.

    Args:
        yaml_path: the map_server YAML file.
        obstacle_height: height given to every box [m], > 0.
        start: table-centre start pose in the world [m, rad]; None picks one (see below).
        goal: table-centre goal pose in the world [m, rad]; None picks one (see below).
        unknown_as_occupied: treat unknown cells as obstacles (the safe reading of a SLAM map).
        name: map name; None uses the YAML file's stem.
        goal_distance: straight-line start-goal distance aimed at when choosing a pose [m]
            (default: the paper's mean trajectory, 2.27 m, rounded).

    Returns:
        The map; the room is the image's extent (rotated: see the module docstring).

    Start/goal choice (deterministic): :func:`envs.maps.feasibility.pick_pair_poses` in the map's
    frame, on the blocked cells plus the image's outer ring (one 0.05 m lattice cell, and at least 2
    cells on a rotated map, clear of the boxes outside it): the start is the heading-0 pose farthest
    from where the pair cannot move, the goal the heading-0 pose reachable from it whose distance to
    it is closest to ``goal_distance``; heading 0 is the map's x axis (world heading: the origin's
    yaw). A given pose is used as it is.

    Raises:
        MapError: on malformed files, or when no pose fits the pair.
    """
    path = Path(yaml_path)
    if isinstance(obstacle_height, bool) or not (
        isinstance(obstacle_height, (int, float)) and obstacle_height > 0
    ):
        raise MapError(f"obstacle_height must be a positive number [m], got {obstacle_height!r}")
    cells = read_ros_map(path)
    return spec_from_cells(
        cells, name or path.stem, f"ROS map_server map {path.name}", obstacle_height, start, goal,
        unknown_as_occupied, goal_distance,
    )  # fmt: skip


def spec_from_cells(
    cells: RosMapCells,
    name: str,
    description: str,
    obstacle_height: float = 0.5,
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    unknown_as_occupied: bool = True,
    goal_distance: float = 2.3,
) -> MapSpec:
    """A :class:`MapSpec` of merged boxes from classified cells, as :func:`load_ros_map` builds it.

    Args:
        cells: the classified cells (:func:`read_ros_map`, or a crop of them).
        name: the map's name.
        description: the map's description.
        obstacle_height: height given to every box [m], > 0.
        start: table-centre start pose in the world [m, rad]; None picks one.
        goal: table-centre goal pose in the world [m, rad]; None picks one.
        unknown_as_occupied: treat unknown cells as obstacles.
        goal_distance: start-goal distance aimed at when choosing a pose [m].

    Returns:
        The map (see :func:`load_ros_map` for the room and the start/goal choice).

    Raises:
        MapError: when no pose fits the pair.
    """
    blocked = cells.occupied | cells.unknown if unknown_as_occupied else cells.occupied
    res, (ox, oy, yaw), (ny, nx) = cells.resolution, cells.origin, blocked.shape
    c, s = math.cos(yaw), math.sin(yaw)

    def to_world(u, v):
        return ox + (c * u - s * v), oy + (s * u + c * v)

    def to_map(x, y):
        return c * (x - ox) + s * (y - oy), c * (y - oy) - s * (x - ox)

    size = (nx * res, ny * res)
    corners = np.array([to_world(u, v) for u, v in ((0.0, 0.0), (size[0], 0.0), size, (0.0, size[1]))])
    room = (*(float(a) for a in corners.min(axis=0)), *(float(a) for a in corners.max(axis=0)))
    h = float(obstacle_height)
    boxes = [
        BoxObstacle(
            *to_world(0.5 * (c0 + c1) * res, 0.5 * (r0 + r1) * res), (c1 - c0) * res, (r1 - r0) * res, h, yaw
        )
        for r0, c0, r1, c1 in merge_cells(blocked)
    ]
    rotated = yaw != 0.0
    if rotated:
        boxes += _outside_walls(room, to_map, size, res, h)
    if start is None or goal is None:
        ring = max(math.ceil(0.05 / res - 1e-9), 2 if rotated else 1)
        walled = blocked.copy()
        walled[:ring, :] = walled[-ring:, :] = walled[:, :ring] = walled[:, -ring:] = True

        def in_map(pose: Pose2D | None) -> Pose2D | None:
            return None if pose is None else Pose2D(*to_map(pose.x, pose.y), pose.theta - yaw)

        def in_world(pose: Pose2D) -> Pose2D:
            return Pose2D(*(float(a) for a in to_world(pose.x, pose.y)), pose.theta + yaw)

        picked = pick_pair_poses(walled, cells.free, res, in_map(start), in_map(goal), goal_distance)
        start = start if start is not None else in_world(picked.start)
        goal = goal if goal is not None else in_world(picked.goal)
    return MapSpec(
        name=name, room=room, obstacles=tuple(boxes), start=start, goal=goal, description=description
    )


@dataclass(frozen=True)
class RosMapFiles:
    """The files :func:`save_ros_map` wrote.

    Attributes:
        yaml: the map's YAML file.
        image: its image.
    """

    yaml: Path
    image: Path


def _yaml_float(value: float) -> str:
    """A float written exactly and without exponent (PyYAML reads ``1e-05`` as a string)."""
    return np.format_float_positional(float(value), unique=True, trim="0")


def save_ros_map(
    path_yaml: str | Path,
    occupancy: np.ndarray,
    resolution: float,
    origin: tuple[float, float] | tuple[float, float, float],
    *,
    image_format: str = "pgm",
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> RosMapFiles:
    """Write an occupancy grid as a ROS map, as nav2's ``map_saver`` does in trinary mode.

    ``v`` in 0..100 is saved free (grey 254) when ``v <= round(100 free_thresh)``, occupied (0) when
    ``v >= round(100 occupied_thresh)``, else unknown (205), as is ``v`` outside 0..100. The YAML has
    map_saver's keys in its order, its numbers exact (map_saver rounds them to 3 digits).

    Args:
        path_yaml: the YAML file; the image goes beside it (same stem, suffix ``image_format``).
        occupancy: ``(ny, nx)``, row 0 at the *bottom*: ROS occupancy values (integers: -1 unknown,
            0..100 percent; :meth:`RosMapCells.occupancy`) or booleans (True occupied, else free).
        resolution: cell side [m], > 0.
        origin: world ``(x, y)`` or ``(x, y, yaw)`` of the lower-left corner [m, m, rad].
        image_format: ``pgm`` (binary P5), ``png`` or ``bmp``.
        occupied_thresh: the occupied threshold, in (free_thresh, 1].
        free_thresh: the free threshold, in [0, occupied_thresh). The default is ROS 1's 0.196, not
            nav2 map_saver's 0.25: read with 0.25 (by nav2 too), the unknown grey 205 has
            ``p = 50 / 255 = 0.196 < 0.25`` and loads as free.

    Returns:
        The two files written.

    Raises:
        MapError: on a bad argument or an unwritable file.
    """
    grid = np.asarray(occupancy)
    integral = grid.dtype == bool or np.issubdtype(grid.dtype, np.integer)
    if grid.ndim != 2 or min(grid.shape) < 1 or not integral:
        raise MapError(
            f"occupancy must be a non-empty 2D (ny, nx) array of integers (-1, 0..100) or booleans, "
            f"got shape {grid.shape}, dtype {grid.dtype}"
        )
    grid = np.where(grid, 100, 0) if grid.dtype == bool else grid
    pose = tuple(origin)
    numbers = {"resolution": resolution, "occupied_thresh": occupied_thresh, "free_thresh": free_thresh}
    numbers.update({f"origin[{i}]": v for i, v in enumerate(pose)})
    for key, value in numbers.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise MapError(f"{key} must be a finite number, got {value!r}")
    if resolution <= 0 or len(pose) not in (2, 3):
        raise MapError(f"need resolution > 0 [m] and origin (x, y[, yaw]), got {resolution!r}, {origin!r}")
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise MapError(
            "thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1, "
            f"got free_thresh={free_thresh}, occupied_thresh={occupied_thresh}"
        )
    if image_format not in _IMAGE_FORMATS:
        raise MapError(f"image_format must be one of {', '.join(_IMAGE_FORMATS)}, got {image_format!r}")
    yaml_path = Path(path_yaml)
    image_path = yaml_path.with_suffix(f".{image_format}")
    known = (grid >= 0) & (grid <= 100)
    grey = np.full(grid.shape, _SAVED_GREY["unknown"], dtype=np.uint8)
    grey[known & (grid <= round(100 * free_thresh))] = _SAVED_GREY["free"]
    grey[known & (grid >= round(100 * occupied_thresh))] = _SAVED_GREY["occupied"]
    pixels = np.ascontiguousarray(grey[::-1])  # image row 0 is the top
    lines = [
        f"image: {image_path.name}",
        "mode: trinary",
        f"resolution: {_yaml_float(resolution)}",
        f"origin: [{', '.join(_yaml_float(v) for v in (*pose, 0.0)[:3])}]",
        "negate: 0",
        f"occupied_thresh: {_yaml_float(occupied_thresh)}",
        f"free_thresh: {_yaml_float(free_thresh)}",
    ]
    try:
        if image_format == "pgm":
            header = f"P5\n# CREATOR: envs.maps.ros.save_ros_map\n{grey.shape[1]} {grey.shape[0]}\n255\n"
            image_path.write_bytes(header.encode("ascii") + pixels.tobytes())
        elif not cv2.imwrite(str(image_path), pixels):
            raise OSError("cv2.imwrite failed")
        yaml_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise MapError(f"{yaml_path}: cannot write the ROS map ({exc})") from exc
    return RosMapFiles(yaml_path, image_path)
