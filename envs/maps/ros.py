"""Load ROS ``map_server`` occupancy maps (a YAML file plus a PGM/PNG image) as map specs.

The YAML keys are those of ROS ``map_server`` / nav2 ``map_io``: ``image`` (path, relative to the
YAML file), ``resolution`` [m/pixel], ``origin`` ``[x, y, yaw]`` (world pose of the image's
lower-left pixel; yaw must be 0), and optionally ``negate`` (0), ``occupied_thresh`` (0.65),
``free_thresh`` (0.196) and ``mode`` (``trinary``, ``scale`` or ``raw``; default ``trinary``).

Pixel semantics (map_server): with ``v`` the grey value (colour channels averaged) and ``max`` the
image's maximal value, ``p = (max - v) / max``, or ``p = v / max`` when ``negate``. ``trinary``:
occupied if ``p > occupied_thresh``, free if ``p < free_thresh``, unknown otherwise; ``scale``:
occupied if ``p >= occupied_thresh``, free if ``p < free_thresh``, unknown otherwise (the partial
values between are not obstacles here); in both, a pixel with alpha below the maximum is unknown.
``raw``: ``v`` is an occupancy percentage, ``p = v / 100`` with the trinary rule, and ``v > 100``
is unknown. Image row 0 is the *top* of the map (largest y).

Occupied cells become axis-aligned boxes, merged greedily into maximal rectangles (extend a run to
the right, then upwards while the whole run stays occupied), so a real map gives tens to hundreds
of boxes rather than thousands.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy import ndimage

from envs.errors import MapError
from envs.maps import feasibility as feas
from envs.maps.grid import rasterise
from envs.maps.spec import BoxObstacle, MapSpec, Pose2D

_REQUIRED = ("image", "resolution", "origin")
_OPTIONAL = ("negate", "occupied_thresh", "free_thresh", "mode")
_MODES = ("trinary", "scale", "raw")
_PGM_WHITESPACE = b" \t\r\n\v\f"


def _pgm_tokens(data: bytes, count: int) -> tuple[list[bytes], int]:
    """The first ``count`` header tokens of a PGM file (comments skipped) and the end offset."""
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < count:
        while i < len(data) and data[i] in _PGM_WHITESPACE:
            i += 1
        if i < len(data) and data[i : i + 1] == b"#":
            while i < len(data) and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        if i >= len(data):
            raise MapError(f"PGM header truncated: found {len(tokens)} of {count} header fields")
        j = i
        while j < len(data) and data[j] not in _PGM_WHITESPACE and data[j : j + 1] != b"#":
            j += 1
        tokens.append(data[i:j])
        i = j
    return tokens, i


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    """Read a binary (P5) or ASCII (P2) PGM image.

    Args:
        path: the file.

    Returns:
        ``(image, maxval)``: an ``(height, width)`` integer array, row 0 at the top, and the
        image's maximal grey value.

    Raises:
        MapError: when the file is unreadable, not a PGM, or truncated.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read the PGM image ({exc})") from exc
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise MapError(f"{path}: not a PGM image (magic {magic!r}; valid: b'P5' binary, b'P2' ASCII)")
    try:
        tokens, end = _pgm_tokens(data[2:], 3)
        width, height, maxval = (int(t) for t in tokens)
    except ValueError as exc:
        raise MapError(f"{path}: malformed PGM header (width, height, maxval): {exc}") from exc
    except MapError as exc:
        raise MapError(f"{path}: {exc}") from exc
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(
            f"{path}: bad PGM header: width {width} and height {height} must be > 0, "
            f"maxval {maxval} in 1..65535"
        )
    body = data[2 + end + 1 :]
    if magic == b"P5":
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = width * height * dtype.itemsize
        if len(body) < need:
            raise MapError(
                f"{path}: truncated PGM: {len(body)} bytes of pixel data, expected {need} "
                f"({width} x {height})"
            )
        image = np.frombuffer(body[:need], dtype=dtype).reshape(height, width).astype(np.int64)
    else:
        try:
            values = [int(t) for t in body.split()]
        except ValueError as exc:
            raise MapError(f"{path}: non-integer pixel in ASCII PGM: {exc}") from exc
        if len(values) < width * height:
            raise MapError(
                f"{path}: truncated PGM: {len(values)} pixels, expected {width * height} ({width} x {height})"
            )
        image = np.array(values[: width * height], dtype=np.int64).reshape(height, width)
    if image.size and (image.min() < 0 or image.max() > maxval):
        raise MapError(f"{path}: PGM pixel values must lie in 0..{maxval}")
    return image, maxval


def _read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Grey image (row 0 at the top), optional alpha and maximal value."""
    if path.suffix.lower() in (".pgm", ".pnm"):
        image, maxval = read_pgm(path)
        return image, None, maxval
    if not path.is_file():
        raise MapError(f"{path}: map image not found")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise MapError(f"{path}: cannot decode the map image (valid: PGM, PNG, or any cv2 format)")
    maxval = 65535 if raw.dtype == np.uint16 else 255
    if raw.dtype not in (np.uint8, np.uint16):
        raise MapError(f"{path}: map image must be 8- or 16-bit, got {raw.dtype}")
    raw = raw.astype(np.int64)
    if raw.ndim == 2:
        return raw, None, maxval
    if raw.shape[2] == 4:
        return raw[:, :, :3].mean(axis=2), raw[:, :, 3], maxval
    return raw[:, :, :3].mean(axis=2), None, maxval


def _num(path: Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError(f"{path}: '{key}' must be a finite number, got {value!r}")
    return float(value)


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{path}: cannot read the ROS map YAML ({exc})") from exc
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: not valid YAML ({exc})") from exc
    valid = ", ".join(_REQUIRED + _OPTIONAL)
    if not isinstance(data, Mapping):
        raise MapError(f"{path}: a ROS map YAML must be a mapping with keys {valid}")
    for key in data:
        if key not in _REQUIRED + _OPTIONAL:
            raise MapError(f"{path}: unknown key {key!r}; valid keys: {valid}")
    for key in _REQUIRED:
        if key not in data:
            raise MapError(f"{path}: missing key {key!r}; required keys: {', '.join(_REQUIRED)}")
    return dict(data)


def read_ros_cells(
    yaml_path: str | Path,
) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float]]:
    """Classify a ROS map's cells.

    Args:
        yaml_path: the map_server YAML file.

    Returns:
        ``(occupied, unknown, resolution, origin)``: two ``(ny, nx)`` boolean arrays with row 0 at
        the *bottom* (row = y index, as :class:`envs.maps.grid.OccupancyGrid`), the resolution [m]
        and the world (x, y) of the lower-left corner [m].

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
    if abs(oyaw) > 1e-9:
        raise MapError(f"{path}: 'origin' yaw must be 0 (rotated maps are not supported), got {oyaw}")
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
    image, alpha, maxval = _read_image(path.parent / image_name)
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
    return occupied[::-1].copy(), unknown[::-1].copy(), resolution, (ox, oy)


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
        start: table-centre start pose [m, rad]; None picks one (see below).
        goal: table-centre goal pose [m, rad]; None picks one (see below).
        unknown_as_occupied: treat unknown cells as obstacles (the safe reading of a SLAM map).
        name: map name; None uses the YAML file's stem.
        goal_distance: straight-line start-goal distance aimed at when choosing a pose [m]
            (default: the paper's mean trajectory, 2.27 m, rounded).

    Returns:
        The map; the room is the image's extent.

    Start/goal choice (deterministic): on the rigid-pair lattice of
    :mod:`envs.maps.feasibility` (0.05 m, 16 headings) restricted to known-free cells, the start
    is the heading-0 pose farthest from any collision; the goal is the heading-0 pose reachable from
    the start whose distance to it is closest to ``goal_distance``. A given pose is used as it is.

    Raises:
        MapError: on malformed files, or when no pose fits the pair.
    """
    path = Path(yaml_path)
    if isinstance(obstacle_height, bool) or not (
        isinstance(obstacle_height, (int, float)) and obstacle_height > 0
    ):
        raise MapError(f"obstacle_height must be a positive number [m], got {obstacle_height!r}")
    occupied, unknown, res, (ox, oy) = read_ros_cells(path)
    blocked = occupied | unknown if unknown_as_occupied else occupied
    ny, nx = blocked.shape
    room = (ox, oy, ox + nx * res, oy + ny * res)
    boxes = tuple(
        BoxObstacle(
            x=ox + 0.5 * (c0 + c1) * res,
            y=oy + 0.5 * (r0 + r1) * res,
            size_x=(c1 - c0) * res,
            size_y=(r1 - r0) * res,
            height=float(obstacle_height),
        )
        for r0, c0, r1, c1 in merge_cells(blocked)
    )
    if start is None or goal is None:
        known_free = ~(occupied | unknown)
        start, goal = _pick_poses(room, boxes, known_free, res, (ox, oy), start, goal, goal_distance)
    return MapSpec(
        name=name or path.stem,
        room=room,
        obstacles=boxes,
        start=start,
        goal=goal,
        description=f"ROS map_server map {path.name}",
    )


def _pick_poses(
    room: tuple[float, float, float, float],
    boxes: tuple[BoxObstacle, ...],
    known_free: np.ndarray,
    map_res: float,
    origin: tuple[float, float],
    start: Pose2D | None,
    goal: Pose2D | None,
    goal_distance: float,
) -> tuple[Pose2D, Pose2D]:
    """Deterministic start/goal poses where the rigid pair fits (see :func:`load_ros_map`)."""
    if not known_free.any():
        raise MapError("the ROS map has no free cell: cannot place the pair's start and goal")
    rows, cols = np.nonzero(known_free)
    x0 = origin[0] + cols.min() * map_res - 0.5
    y0 = origin[1] + rows.min() * map_res - 0.5
    x1 = origin[0] + (cols.max() + 1) * map_res + 0.5
    y1 = origin[1] + (rows.max() + 1) * map_res + 0.5
    crop = (max(x0, room[0]), max(y0, room[1]), min(x1, room[2]), min(y1, room[3]))
    res = 0.05
    polys = [(b.polygon(), b.bounds()) for b in boxes]
    grid = rasterise(crop, polys, [], res, conservative=True)
    lattice = feas._build_lattice(grid, 16)
    # cells whose centre lies on a known-free map cell
    gx, gy = grid.cell_to_world(*np.indices(grid.shape))
    mc = np.floor((gx - origin[0]) / map_res).astype(int)
    mr = np.floor((gy - origin[1]) / map_res).astype(int)
    inside = (mr >= 0) & (mr < known_free.shape[0]) & (mc >= 0) & (mc < known_free.shape[1])
    on_free = np.zeros(grid.shape, dtype=bool)
    on_free[inside] = known_free[mr[inside], mc[inside]]
    candidates = lattice.free[0] & on_free
    if not candidates.any():
        raise MapError("no pose of the ROS map fits the pair footprint (robots + table)")

    def pose_of(state: tuple[int, int, int]) -> Pose2D:
        x, y = grid.cell_to_world(state[1], state[2])
        return Pose2D(float(x), float(y), 2 * math.pi * state[0] / 16)

    anchor_pose = start if start is not None else goal
    if anchor_pose is None:
        clearance = ndimage.distance_transform_edt(candidates)
        r, c = np.unravel_index(int(np.argmax(clearance)), grid.shape)
        anchor = (0, int(r), int(c))
        anchor_pose = pose_of(anchor)
    else:
        snapped, why = feas._snap(lattice, anchor_pose)
        if snapped is None:
            raise MapError(f"the given start/goal pose cannot be used: {why}")
        anchor = snapped
    dist = feas._wavefront(lattice, anchor, None)
    reach = (dist[0] >= 0) & candidates
    reach[anchor[1], anchor[2]] = False
    if not reach.any():
        raise MapError("no second pose reachable by the pair from the first one in the ROS map")
    ax, ay = grid.cell_to_world(anchor[1], anchor[2])
    error = np.abs(np.hypot(gx - ax, gy - ay) - goal_distance)
    error[~reach] = np.inf
    r, c = np.unravel_index(int(np.argmin(error)), grid.shape)
    other = pose_of((0, int(r), int(c)))
    if start is None and goal is None:
        return anchor_pose, other
    return (anchor_pose, other) if start is not None else (other, anchor_pose)
