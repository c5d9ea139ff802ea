"""What a scene contains: its options (robots, table, room, obstacles, floor) and obstacle shapes.

``SceneOptions`` is validated on construction (``SceneError`` names the problem); ``Box`` and
``Cylinder`` are the obstacle shapes the builder accepts (any object with their attributes, such as
an ``envs.maps`` obstacle, is accepted too). ``envs.scene.build_scene`` compiles a scene from them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from envs import geometry as geo
from envs.errors import ConfigError, SceneError
from envs.robot_description import NaoModelOptions

FLOOR_KINDS = ("textured", "plain")
"""Valid values of ``SceneOptions.floor``."""


@dataclass(frozen=True)
class Box:
    """A box obstacle standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        size_x: full extent along its own x axis [m].
        size_y: full extent along its own y axis [m].
        height: height [m].
        yaw: rotation about the vertical [rad].
    """

    x: float
    y: float
    size_x: float
    size_y: float
    height: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    """A cylinder obstacle standing on the floor.

    Attributes:
        x: centre x [m].
        y: centre y [m].
        radius: radius [m].
        height: height [m].
    """

    x: float
    y: float
    radius: float
    height: float


@dataclass(frozen=True)
class SceneOptions:
    """What the scene contains.

    Attributes:
        robots: 2 (the carrying pair) or 1 (a single Nao, for walking tests).
        table: include the table welded to the hands (requires ``robots == 2``).
        table_mass: table mass [kg].
        room: ``(x_min, y_min, x_max, y_max)`` of the walled room [m].
        walls: build the room's walls.
        obstacles: boxes and cylinders (any objects with the attributes of ``Box`` or
            ``Cylinder``, such as ``envs.maps`` obstacles).
        start: pose ``(x, y, yaw)`` of the table centre (the pair) or of the single robot's
            torso [m, rad].
        floor: ``"textured"``: the floor, the walls and the obstacles carry a speckle texture (the
            head cameras see features everywhere, as in a furnished room; visual odometry works),
            or ``"plain"``: all of them plain colours (visual odometry fails, as on the paper's
            plain floor).
        timestep: physics step [s].
        weld_solref: ``(timeconst [s], dampratio)`` of the hand-to-handle welds.
        robot: servo and contact parameters of both robots.
        offscreen_size: largest offscreen render ``(width, height)`` [px].
    """

    robots: int = 2
    table: bool = True
    table_mass: float = geo.TABLE_DEFAULT_MASS
    room: tuple[float, float, float, float] = (-1.5, -1.5, 3.5, 1.5)
    walls: bool = True
    obstacles: tuple[Any, ...] = ()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    floor: str = "textured"
    timestep: float = 0.002
    weld_solref: tuple[float, float] = (0.01, 1.0)
    robot: NaoModelOptions = field(default_factory=NaoModelOptions)
    offscreen_size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        if self.robots not in (1, 2):
            raise SceneError(f"SceneOptions.robots must be 1 or 2, got {self.robots!r}")
        if self.table and self.robots != 2:
            raise SceneError("SceneOptions.table=True needs robots=2 (the table is carried by two)")
        if self.floor not in FLOOR_KINDS:
            raise SceneError(f"SceneOptions.floor must be one of {FLOOR_KINDS}, got {self.floor!r}")
        if not (self.table_mass > 0 and math.isfinite(self.table_mass)):
            raise SceneError(f"SceneOptions.table_mass must be > 0 kg, got {self.table_mass!r}")
        if not (0 < self.timestep <= 0.01):
            raise SceneError(f"SceneOptions.timestep must be in (0, 0.01] s, got {self.timestep!r}")
        x0, y0, x1, y1 = self.room
        if not (x1 > x0 and y1 > y0):
            raise SceneError(f"SceneOptions.room must be (x_min, y_min, x_max, y_max), got {self.room}")
        for i, ob in enumerate(self.obstacles):
            _check_obstacle(i, ob, self.room)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SceneOptions:
        """Builds options from a mapping, rejecting unknown keys.

        Args:
            values: option names and values.

        Returns:
            The options.

        Raises:
            ConfigError: a key that is not an option; the message lists the valid keys.
        """
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(valid))
        if unknown:
            raise ConfigError(f"unknown scene option(s) {unknown}; valid options: {valid}")
        return cls(**values)


def _check_obstacle(index: int, ob: Any, room: tuple[float, float, float, float]) -> None:
    x0, y0, x1, y1 = room
    if hasattr(ob, "radius"):
        half = (ob.radius, ob.radius)
        sizes = (ob.radius, ob.height)
    elif hasattr(ob, "size_x"):
        c, s = abs(math.cos(ob.yaw)), abs(math.sin(ob.yaw))
        half = (0.5 * (c * ob.size_x + s * ob.size_y), 0.5 * (s * ob.size_x + c * ob.size_y))
        sizes = (ob.size_x, ob.size_y, ob.height)
    else:
        raise SceneError(
            f"obstacle {index} ({type(ob).__name__}) is neither a box (x, y, size_x, size_y, "
            "height, yaw) nor a cylinder (x, y, radius, height)"
        )
    if not all(math.isfinite(v) and v > 0 for v in sizes):
        raise SceneError(f"obstacle {index} has a non-positive or non-finite size: {ob}")
    tol = 1e-3  # obstacles may touch the walls
    if (
        ob.x - half[0] < x0 - tol
        or ob.x + half[0] > x1 + tol
        or ob.y - half[1] < y0 - tol
        or ob.y + half[1] > y1 + tol
    ):
        raise SceneError(f"obstacle {index} {ob} lies (partly) outside the room {room}")
