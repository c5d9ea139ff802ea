"""Map files: a small YAML format, and the named built-in maps.

Format (every length in metres, every angle in radians)::

    name: paper_1                    # required, non-empty string
    description: free text           # optional
    room: [0.0, 0.0, 3.5, 3.5]       # required: x_min, y_min, x_max, y_max of the floor
    start: {x: 0.8, y: 0.9, theta: 0.0}   # required: table-centre pose, theta from robot 1
    goal: {x: 2.7, y: 2.6, theta: 1.571}  #   towards robot 2; theta optional (default 0)
    obstacles:                       # optional list (default empty)
      - {type: box, x: 1.7, y: 1.2, size_x: 0.4, size_y: 0.8, height: 0.5, yaw: 0.0}
      - {type: cylinder, x: 2.5, y: 1.0, radius: 0.15, height: 0.4}
    moving:                          # optional list (default empty): obstacle ``index`` jumps to
      - {index: 0, time_s: 30.0, pose: {x: 1.7, y: 2.0, theta: 0.0}}   # ``pose`` at ``time_s`` [s]

Box ``size_x``/``size_y``/``height`` are full extents; ``yaw`` is optional (default 0). Every key
is checked: an unknown key, a missing key, a wrong type or a non-number raises
:class:`envs.errors.MapError` naming the key and listing the valid ones. Files are read with
``yaml.safe_load`` only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from envs.errors import MapError
from envs.maps.spec import BoxObstacle, CylinderObstacle, MapSpec, MovingObstacle, Pose2D

_TOP_REQUIRED = ("name", "room", "start", "goal")
_TOP_OPTIONAL = ("description", "obstacles", "moving")
_POSE_KEYS = (("x", "y"), ("theta",))
_BOX_KEYS = (("type", "x", "y", "size_x", "size_y", "height"), ("yaw",))
_CYLINDER_KEYS = (("type", "x", "y", "radius", "height"), ())
_MOVING_KEYS = (("index", "time_s", "pose"), ())
_OBSTACLE_TYPES = ("box", "cylinder")


def _check_keys(where: str, data: object, required: tuple, optional: tuple) -> Mapping:
    valid = ", ".join(required + optional)
    if not isinstance(data, Mapping):
        raise MapError(f"{where} must be a mapping with keys {valid}, got {type(data).__name__}")
    for key in data:
        if key not in required and key not in optional:
            raise MapError(f"{where}: unknown key {key!r}; valid keys: {valid}")
    for key in required:
        if key not in data:
            raise MapError(f"{where}: missing key {key!r}; required keys: {', '.join(required)}")
    return data


def _num(where: str, value: object, unit: str = "m") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{where} must be a number [{unit}], got {value!r} ({type(value).__name__})")
    if not math.isfinite(value):
        raise MapError(f"{where} must be a finite number [{unit}], got {value!r}")
    return float(value)


def _list(where: str, value: object) -> list:
    if not isinstance(value, list):
        raise MapError(f"{where} must be a list, got {type(value).__name__}")
    return value


def _pose(where: str, data: object) -> Pose2D:
    data = _check_keys(where, data, *_POSE_KEYS)
    theta = _num(f"{where}.theta", data.get("theta", 0.0), "rad")
    return Pose2D(_num(f"{where}.x", data["x"]), _num(f"{where}.y", data["y"]), theta)


def _obstacle(where: str, data: object) -> BoxObstacle | CylinderObstacle:
    if not isinstance(data, Mapping) or "type" not in data:
        raise MapError(f"{where} must be a mapping with a 'type' key (one of {', '.join(_OBSTACLE_TYPES)})")
    kind = data["type"]
    if kind == "box":
        data = _check_keys(f"{where} (box)", data, *_BOX_KEYS)
        values = {k: _num(f"{where}.{k}", data[k]) for k in _BOX_KEYS[0][1:]}
        yaw = _num(f"{where}.yaw", data.get("yaw", 0.0), "rad")
        return BoxObstacle(yaw=yaw, **values)
    if kind == "cylinder":
        data = _check_keys(f"{where} (cylinder)", data, *_CYLINDER_KEYS)
        return CylinderObstacle(**{k: _num(f"{where}.{k}", data[k]) for k in _CYLINDER_KEYS[0][1:]})
    raise MapError(f"{where}.type must be one of {', '.join(_OBSTACLE_TYPES)}, got {kind!r}")


def _moving(where: str, data: object) -> MovingObstacle:
    data = _check_keys(where, data, *_MOVING_KEYS)
    index = data["index"]
    if isinstance(index, bool) or not isinstance(index, int):
        raise MapError(f"{where}.index must be an integer obstacle index, got {index!r}")
    return MovingObstacle(
        index, _num(f"{where}.time_s", data["time_s"], "s"), _pose(f"{where}.pose", data["pose"])
    )


def map_from_dict(data: object) -> MapSpec:
    """Build a map from parsed YAML data (the format of the module docstring).

    Args:
        data: the parsed document.

    Returns:
        The validated map.

    Raises:
        MapError: on any unknown, missing or malformed key, or an invalid map.
    """
    data = _check_keys("map", data, _TOP_REQUIRED, _TOP_OPTIONAL)
    name = data["name"]
    if not isinstance(name, str):
        raise MapError(f"map.name must be a string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise MapError(f"map.description must be a string, got {description!r}")
    room = _list("map.room", data["room"])
    if len(room) != 4:
        raise MapError(f"map.room must be [x_min, y_min, x_max, y_max] [m], got {room!r}")
    labels = ("x_min", "y_min", "x_max", "y_max")
    room_t = tuple(_num(f"map.room.{k}", v) for k, v in zip(labels, room, strict=True))
    obstacles = tuple(
        _obstacle(f"map.obstacles[{i}]", o)
        for i, o in enumerate(_list("map.obstacles", data.get("obstacles", [])))
    )
    moving = tuple(
        _moving(f"map.moving[{i}]", m) for i, m in enumerate(_list("map.moving", data.get("moving", [])))
    )
    return MapSpec(
        name=name,
        room=room_t,  # type: ignore[arg-type]
        obstacles=obstacles,
        start=_pose("map.start", data["start"]),
        goal=_pose("map.goal", data["goal"]),
        moving=moving,
        description=description,
    )


def map_to_dict(spec: MapSpec) -> dict[str, Any]:
    """The YAML-ready dictionary of a map (inverse of :func:`map_from_dict`)."""

    def pose(p: Pose2D) -> dict[str, float]:
        return {"x": p.x, "y": p.y, "theta": p.theta}

    def obstacle(o: BoxObstacle | CylinderObstacle) -> dict[str, Any]:
        if isinstance(o, BoxObstacle):
            return {
                "type": "box",
                "x": o.x,
                "y": o.y,
                "size_x": o.size_x,
                "size_y": o.size_y,
                "height": o.height,
                "yaw": o.yaw,
            }
        return {"type": "cylinder", "x": o.x, "y": o.y, "radius": o.radius, "height": o.height}

    out: dict[str, Any] = {"name": spec.name}
    if spec.description:
        out["description"] = spec.description
    out["room"] = list(spec.room)
    out["start"] = pose(spec.start)
    out["goal"] = pose(spec.goal)
    out["obstacles"] = [obstacle(o) for o in spec.obstacles]
    if spec.moving:
        out["moving"] = [{"index": m.index, "time_s": m.time_s, "pose": pose(m.pose)} for m in spec.moving]
    return out


def load_map_yaml(path: str | Path) -> MapSpec:
    """Load a map from a YAML file.

    Args:
        path: the file.

    Returns:
        The validated map.

    Raises:
        MapError: when the file cannot be read or parsed, or is not a valid map (the message
            starts with the path).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{path}: cannot read the map file ({exc})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: not valid YAML ({exc})") from exc
    try:
        return map_from_dict(data)
    except MapError as exc:
        raise MapError(f"{path}: {exc}") from exc


def save_map_yaml(spec: MapSpec, path: str | Path) -> None:
    """Write a map to a YAML file that :func:`load_map_yaml` reads back equal.

    Args:
        spec: the map.
        path: the file to write (overwritten).
    """
    text = yaml.safe_dump(map_to_dict(spec), sort_keys=False, default_flow_style=None, width=100)
    Path(path).write_text(text, encoding="utf-8")


def named_maps() -> tuple[str, ...]:
    """Names of the built-in maps (``envs/maps/data/*.yaml``), sorted."""
    data = resources.files("envs.maps") / "data"
    return tuple(sorted(p.name[:-5] for p in data.iterdir() if p.name.endswith(".yaml")))


def load_map(name_or_path: str | Path) -> MapSpec:
    """Load a built-in map by name, or a map file by path.

    Args:
        name_or_path: a name from :func:`named_maps` (``"paper_1"``) or a YAML file path.

    Returns:
        The validated map.

    Raises:
        MapError: when it is neither a built-in name nor an existing file, or the file is invalid.
    """
    names = named_maps()
    if isinstance(name_or_path, str) and name_or_path in names:
        resource = resources.files("envs.maps") / "data" / f"{name_or_path}.yaml"
        with resources.as_file(resource) as path:
            return load_map_yaml(path)
    path = Path(name_or_path)
    if not path.is_file():
        raise MapError(
            f"unknown map {str(name_or_path)!r}: not a built-in map ({', '.join(names)}) "
            "and not an existing file"
        )
    return load_map_yaml(path)
