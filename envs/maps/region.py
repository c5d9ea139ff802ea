"""A region of a ROS map as a map name: ``ros:PATH[@X0,Y0,X1,Y1][@start=X,Y,YAW][@goal=X,Y,YAW]``.

The maps' command-line options (``evaluation.evaluate --maps``, ``benchmarks.robustness --maps``) and
the env's ``map`` option take a ROS map_server YAML file this way, so that an episode can run in a
few metres of a real building's map rather than in all of it:

- ``ros:maps/depot.yaml``: the whole map, start and goal picked (``load_ros_map``).
- ``ros:maps/depot.yaml@15.5,3.2,20.5,6.8``: the cells whose centres lie in the rectangle
  ``x0 <= x <= x1``, ``y0 <= y <= y1`` of the map's frame (the frame the YAML's ``origin`` is
  given in) [m]; the rectangle's edges are walls, start and goal are picked in it.
- ``...@start=16.5,5.0,0@goal=19.5,5.0,0``: a table-centre pose ``(x, y, yaw)`` in the map's frame
  [m, m, rad] given instead of picked (either or both).

The fields after the path are separated by ``@`` (a path holding ``@`` cannot be named), and the
numbers inside a field by commas. A comma-separated list of maps (:func:`split_maps`) keeps a
field's commas with it: a token starting with a number, or an empty one, continues the field before
it while that field has fewer numbers than it needs (4 for a crop, 3 for a pose).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.errors import MapError
from envs.maps.ros import RosMapCells, read_ros_map, spec_from_cells
from envs.maps.spec import MapSpec, Pose2D, pair_footprint

ROS_PREFIX = "ros:"
"""What starts a ROS map's name."""
ROS_FORMS = "ros:PATH, ros:PATH@X0,Y0,X1,Y1 (a crop [m]), ros:PATH[@X0,Y0,X1,Y1]@start=X,Y,YAW@goal=X,Y,YAW"
"""The valid forms, for error messages."""
_POSE_KEYS = ("start", "goal")
_CROP_NUMBERS, _POSE_NUMBERS = 4, 3
_STARTS_NUMBER = re.compile(r"\s*[-+]?(\d|\.\d)")


@dataclass(frozen=True)
class Crop:
    """An axis-aligned rectangle of a ROS map's frame.

    Attributes:
        x0: lowest x [m].
        y0: lowest y [m].
        x1: highest x [m], > ``x0``.
        y1: highest y [m], > ``y0``.
    """

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        values = (self.x0, self.y0, self.x1, self.y1)
        if not all(math.isfinite(v) for v in values) or self.x1 <= self.x0 or self.y1 <= self.y0:
            raise MapError(f"a crop needs finite x0 < x1 and y0 < y1 [m], got {values}")

    def contains(self, x: float | np.ndarray, y: float | np.ndarray) -> np.ndarray:
        """Which points ``(x, y)`` [m] lie in the rectangle (edges included)."""
        return (self.x0 <= x) & (x <= self.x1) & (self.y0 <= y) & (y <= self.y1)

    def text(self) -> str:
        """``X0,Y0,X1,Y1`` as the map name writes it."""
        return ",".join(f"{v:g}" for v in (self.x0, self.y0, self.x1, self.y1))


@dataclass(frozen=True)
class RosRegion:
    """A parsed ``ros:`` map name.

    Attributes:
        path: the map_server YAML file.
        crop: the region kept, or None for the whole map.
        start: the given table-centre start pose in the map's frame [m, m, rad], or None to pick one.
        goal: the given goal pose, likewise, or None.
    """

    path: Path
    crop: Crop | None = None
    start: Pose2D | None = None
    goal: Pose2D | None = None

    def text(self) -> str:
        """The map name that parses back to this region."""
        parts = [f"{ROS_PREFIX}{self.path}"]
        if self.crop is not None:
            parts.append(self.crop.text())
        for key in _POSE_KEYS:
            pose = getattr(self, key)
            if pose is not None:
                parts.append(f"{key}={pose.x:g},{pose.y:g},{pose.theta:g}")
        return "@".join(parts)


def is_ros_name(name: object) -> bool:
    """Whether a map option names a ROS map (``ros:...``)."""
    return isinstance(name, str) and name.startswith(ROS_PREFIX)


def _bad(text: str, problem: str) -> MapError:
    return MapError(f"map {text!r}: {problem}; valid forms: {ROS_FORMS}")


def _numbers(text: str, field: str, count: int) -> tuple[float, ...]:
    """The ``count`` comma-separated finite numbers of one field."""
    try:
        values = tuple(float(v) for v in field.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise _bad(text, f"{field!r} must be {count} comma-separated finite numbers")
    return values


def parse_ros_region(text: str) -> RosRegion:
    """Reads a ``ros:`` map name (see the module docstring); the files are not read.

    Args:
        text: the map name.

    Returns:
        The region.

    Raises:
        MapError: not a ``ros:`` name, no path, a field that is not a crop or a pose, a repeated
            field, or a crop with x1 <= x0 or y1 <= y0; the message names the valid forms.
    """
    if not is_ros_name(text):
        raise _bad(str(text), f"a ROS map's name starts with {ROS_PREFIX!r}")
    path, *fields = text[len(ROS_PREFIX) :].split("@")
    if not path.strip():
        raise _bad(text, "no map_server YAML path after 'ros:'")
    found: dict[str, object] = {}
    for field in fields:
        key, sep, rest = field.partition("=")
        if sep and key.strip() in _POSE_KEYS:
            key = key.strip()
            value: object = Pose2D(*_numbers(text, rest, _POSE_NUMBERS))
        elif sep:
            raise _bad(text, f"unknown field {key!r} (fields: a crop, start=..., goal=...)")
        else:
            key = "crop"
            numbers = _numbers(text, field, _CROP_NUMBERS)
            try:
                value = Crop(*numbers)
            except MapError as exc:
                raise _bad(text, str(exc)) from exc
        if key in found:
            raise _bad(text, f"{key} given twice")
        found[key] = value
    return RosRegion(Path(path.strip()), **found)  # type: ignore[arg-type]


def _open_field(item: str) -> bool:
    """Whether a ``ros:`` item's last ``@`` field still lacks numbers (a comma continues it)."""
    if not is_ros_name(item) or "@" not in item:
        return False
    field = item.rsplit("@", 1)[1]
    key, sep, rest = field.partition("=")
    need, numbers = (_POSE_NUMBERS, rest) if sep else (_CROP_NUMBERS, field)
    return len(numbers.split(",")) < need


def split_maps(text: str) -> list[str]:
    """A comma-separated list of map names, a ``ros:`` item's crop and poses kept whole.

    ``"paper_1,ros:d.yaml@1,2,5,6@start=2,4,0,paper_2"`` -> ``["paper_1",
    "ros:d.yaml@1,2,5,6@start=2,4,0", "paper_2"]``; empty items are dropped.
    """
    out: list[str] = []
    for token in text.split(","):
        if out and _open_field(out[-1]) and (not token.strip() or _STARTS_NUMBER.match(token)):
            out[-1] += "," + token.strip()
        elif token.strip():
            out.append(token.strip())
    return out


def map_stem(name: str) -> str:
    """A file-name stem for a map name: ``ros:a/depot.yaml@1,2,5,6`` -> ``depot_1_2_5_6``."""
    if is_ros_name(name):
        region = parse_ros_region(name)
        crop = "" if region.crop is None else "_" + region.crop.text()
        stem = region.path.stem + crop
    else:
        stem = Path(str(name)).stem
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", stem)


def _extent(cells: RosMapCells) -> tuple[np.ndarray, np.ndarray]:
    """World ``(x, y)`` of every cell centre, ``(ny, nx)`` each [m]."""
    ny, nx = cells.occupied.shape
    ox, oy, yaw = cells.origin
    u, v = np.meshgrid((np.arange(nx) + 0.5) * cells.resolution, (np.arange(ny) + 0.5) * cells.resolution)
    c, s = math.cos(yaw), math.sin(yaw)
    return ox + c * u - s * v, oy + s * u + c * v


def crop_cells(cells: RosMapCells, crop: Crop, where: str = "the map") -> RosMapCells:
    """The cells of a ROS map in a rectangle of its frame, the rest of their bounding block blocked.

    The image rows and columns that hold a cell centre in ``crop`` are kept; a cell among them whose
    centre lies outside (only on a rotated map) becomes occupied, so the pair stays in the crop.

    Args:
        cells: the map's cells (:func:`envs.maps.ros.read_ros_map`).
        crop: the rectangle, in the map's frame [m].
        where: the map's name, for errors.

    Returns:
        The cropped cells, their origin moved to the kept block's lower-left corner.

    Raises:
        MapError: when the crop reaches past the map's extent.
    """
    xs, ys = _extent(cells)
    half = 0.5 * cells.resolution
    lo = (float(xs.min()) - half, float(ys.min()) - half)
    hi = (float(xs.max()) + half, float(ys.max()) + half)
    if crop.x0 < lo[0] or crop.y0 < lo[1] or crop.x1 > hi[0] or crop.y1 > hi[1]:
        raise MapError(
            f"{where}: crop {crop.text()} must lie within the map's extent "
            f"x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g} [m]"
        )
    inside = crop.contains(xs, ys)
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    if rows.size == 0:
        raise MapError(f"{where}: crop {crop.text()} holds no cell centre of the map")
    block = np.s_[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    outside = ~inside[block]
    ox, oy, yaw = cells.origin
    u, v = cols[0] * cells.resolution, rows[0] * cells.resolution
    c, s = math.cos(yaw), math.sin(yaw)
    origin = (ox + c * u - s * v, oy + s * u + c * v, yaw)
    occupied = cells.occupied[block] | outside
    return RosMapCells(occupied, cells.unknown[block] & ~outside, cells.resolution, origin)


def _pair_size() -> tuple[float, float]:
    """Length and width of the nominal pair's footprint (robots, arms, table) [m]."""
    points = np.concatenate(pair_footprint(Pose2D(0.0, 0.0, 0.0)))
    return tuple(float(v) for v in np.ptp(points, axis=0))  # type: ignore[return-value]


def load_ros_region(name: str | RosRegion) -> MapSpec:
    """The map a ``ros:`` name describes: the ROS map, cropped, with its start and goal.

    Args:
        name: a ``ros:`` map name or a parsed region.

    Returns:
        The map, named by the region's text; given poses are checked to lie in the crop.

    Raises:
        MapError: on a malformed name, a missing or malformed file, a crop outside the map, a given
            pose outside the crop, or a region with no start and goal that fit the pair.
    """
    region = parse_ros_region(name) if isinstance(name, str) else name
    text = region.text()
    if not region.path.is_file():
        raise _bad(text, f"the map_server YAML file {str(region.path)!r} does not exist")
    cells = read_ros_map(region.path)
    description = f"ROS map_server map {region.path.name}"
    if region.crop is not None:
        cells = crop_cells(cells, region.crop, f"map {text!r}")
        crop = region.crop
        description += f", the region x {crop.x0:g}..{crop.x1:g}, y {crop.y0:g}..{crop.y1:g} m"
        for key in _POSE_KEYS:
            pose = getattr(region, key)
            if pose is not None and not region.crop.contains(pose.x, pose.y):
                raise _bad(text, f"the given {key} ({pose.x:g}, {pose.y:g}) lies outside the crop")
    try:
        return spec_from_cells(cells, text, description, start=region.start, goal=region.goal)
    except MapError as exc:
        length, width = _pair_size()
        raise MapError(
            f"map {text!r}: no start and goal for the pair in this region ({exc}); the pair "
            f"needs about {length:.2f} x {width:.2f} m clear and room to move: choose a larger "
            f"or emptier crop, or give start=X,Y,YAW and goal=X,Y,YAW"
        ) from exc
