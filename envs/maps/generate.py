"""Random cluttered maps that the carried pair can cross.

:func:`generate_cluttered_map` draws a start and a goal pose, then box and cylinder obstacles
(the first one across the start-goal segment, so that the straight line is usually blocked), and
keeps the first draw that passes :func:`envs.maps.feasibility.pair_path_exists`. All randomness
comes from ``np.random.default_rng(seed)``: the same seed and options give the same map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs.errors import MapError
from envs.maps._polygons import convex_circle_overlap, convex_overlap, rect_corners
from envs.maps.feasibility import pair_path_exists
from envs.maps.spec import BoxObstacle, CylinderObstacle, MapSpec, Pose2D, pair_footprint


@dataclass(frozen=True)
class GeneratorOptions:
    """Options of :func:`generate_cluttered_map`.

    Attributes:
        room_size: room extent (x, y) [m]; the room spans ``[0, x] x [0, y]``.
        obstacle_count: inclusive range of the number of obstacles.
        box_size: range of each box side [m].
        obstacle_height: range of obstacle heights [m] (above the table, 0.2-0.35 m, so that the
            table would hit them and the cameras see them).
        cylinder_fraction: probability that an obstacle is a cylinder, in [0, 1].
        cylinder_radius: range of cylinder radii [m].
        clearance: minimal gap between an obstacle and the start/goal pair footprints [m].
        wall_margin: minimal gap between the start/goal pair footprints and the walls [m].
        min_start_goal_distance: minimal straight-line distance between start and goal [m].
        max_start_goal_distance: maximal straight-line distance between start and goal [m].
        heading_step: start/goal headings are multiples of this angle [rad].
        max_tries: number of draws before giving up.
        resolution: lattice cell of the feasibility check [m].
        headings: lattice headings of the feasibility check.
    """

    room_size: tuple[float, float] = (4.0, 4.0)
    obstacle_count: tuple[int, int] = (7, 12)
    box_size: tuple[float, float] = (0.25, 0.8)
    obstacle_height: tuple[float, float] = (0.3, 0.6)
    cylinder_fraction: float = 0.25
    cylinder_radius: tuple[float, float] = (0.08, 0.2)
    clearance: float = 0.1
    wall_margin: float = 0.1
    min_start_goal_distance: float = 2.0
    max_start_goal_distance: float = 3.0
    heading_step: float = math.pi / 4
    max_tries: int = 200
    resolution: float = 0.05
    headings: int = 16

    def __post_init__(self) -> None:
        def bad(name: str, valid: str) -> MapError:
            return MapError(f"GeneratorOptions.{name} must be {valid}, got {getattr(self, name)!r}")

        for name in ("room_size", "box_size", "obstacle_height", "cylinder_radius"):
            lo_hi = getattr(self, name)
            if (
                not isinstance(lo_hi, (tuple, list))
                or len(lo_hi) != 2
                or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in lo_hi)
            ):
                raise bad(name, "a pair of positive finite numbers [m]")
            if name != "room_size" and lo_hi[0] > lo_hi[1]:
                raise bad(name, "a range (low, high) with low <= high [m]")
        lo, hi = self.obstacle_count
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi):
            raise bad("obstacle_count", "integers (low, high) with 0 <= low <= high")
        if not 0.0 <= self.cylinder_fraction <= 1.0:
            raise bad("cylinder_fraction", "in [0, 1]")
        for name in ("clearance", "wall_margin"):
            if not getattr(self, name) >= 0:
                raise bad(name, ">= 0 [m]")
        if not 0 <= self.min_start_goal_distance <= self.max_start_goal_distance:
            raise bad("min_start_goal_distance", "in [0, max_start_goal_distance] [m]")
        if not self.heading_step > 0:
            raise bad("heading_step", "> 0 [rad]")
        if not (isinstance(self.max_tries, int) and self.max_tries >= 1):
            raise bad("max_tries", "an integer >= 1")


def _footprint_bounds(pose: Pose2D) -> np.ndarray:
    pts = np.concatenate(pair_footprint(pose))
    return np.concatenate([pts.min(axis=0), pts.max(axis=0)])


def _draw_pose(rng: np.random.Generator, opts: GeneratorOptions) -> Pose2D | None:
    """A pose whose footprint stays ``wall_margin`` inside the room, or None."""
    steps = max(1, round(2 * math.pi / opts.heading_step))
    theta = float(rng.integers(steps)) * opts.heading_step
    w, h = opts.room_size
    b = _footprint_bounds(Pose2D(0.0, 0.0, theta))
    m = opts.wall_margin
    xlo, xhi = m - b[0], w - m - b[2]
    ylo, yhi = m - b[1], h - m - b[3]
    if xlo > xhi or ylo > yhi:
        return None
    return Pose2D(float(rng.uniform(xlo, xhi)), float(rng.uniform(ylo, yhi)), theta)


def _draw_obstacle(
    rng: np.random.Generator, opts: GeneratorOptions, centre: tuple[float, float] | None
) -> BoxObstacle | CylinderObstacle:
    w, h = opts.room_size
    height = float(rng.uniform(*opts.obstacle_height))
    x, y = centre if centre is not None else (rng.uniform(0, w), rng.uniform(0, h))
    if rng.random() < opts.cylinder_fraction:
        r = float(rng.uniform(*opts.cylinder_radius))
        x, y = np.clip(x, r, w - r), np.clip(y, r, h - r)
        return CylinderObstacle(float(x), float(y), r, height)
    sx, sy = (float(v) for v in rng.uniform(*opts.box_size, size=2))
    yaw = float(rng.uniform(0, math.pi))
    half = BoxObstacle(0.0, 0.0, sx, sy, height, yaw).bounds()[2:]
    x, y = np.clip(x, half[0], w - half[0]), np.clip(y, half[1], h - half[1])
    return BoxObstacle(float(x), float(y), sx, sy, height, yaw)


def _inflated_footprint(pose: Pose2D, margin: float) -> list[np.ndarray]:
    """The pair footprint with every rectangle grown by ``margin`` on each side [m]."""
    out = []
    for poly in pair_footprint(pose):
        centre = poly.mean(axis=0)
        half_x = np.linalg.norm(poly[1] - poly[0]) / 2 + margin
        half_y = np.linalg.norm(poly[2] - poly[1]) / 2 + margin
        out.append(rect_corners(centre[0], centre[1], half_x, half_y, pose.theta))
    return out


def _clear_of(obstacle: BoxObstacle | CylinderObstacle, zones: list[np.ndarray]) -> bool:
    if isinstance(obstacle, BoxObstacle):
        shape = obstacle.polygon()
        return not any(convex_overlap(shape, z) for z in zones)
    return not any(convex_circle_overlap(z, (obstacle.x, obstacle.y), obstacle.radius) for z in zones)


def _draw_map(rng: np.random.Generator, opts: GeneratorOptions, name: str) -> MapSpec | None:
    start, goal = _draw_pose(rng, opts), _draw_pose(rng, opts)
    if start is None or goal is None:
        return None
    distance = math.hypot(goal.x - start.x, goal.y - start.y)
    if not opts.min_start_goal_distance <= distance <= opts.max_start_goal_distance:
        return None
    c = opts.clearance
    zones = _inflated_footprint(start, c) + _inflated_footprint(goal, c)
    count = int(rng.integers(opts.obstacle_count[0], opts.obstacle_count[1] + 1))
    obstacles: list[BoxObstacle | CylinderObstacle] = []
    for k in range(count):
        centre = None
        if k == 0:
            t = float(rng.uniform(1 / 3, 2 / 3))
            centre = (start.x + t * (goal.x - start.x), start.y + t * (goal.y - start.y))
        for attempt in range(20):
            if k == 0 and 0 < attempt < 10:
                t = float(rng.uniform(1 / 3, 2 / 3))
                centre = (start.x + t * (goal.x - start.x), start.y + t * (goal.y - start.y))
            elif attempt >= 10:
                centre = None
            obstacle = _draw_obstacle(rng, opts, centre)
            if _clear_of(obstacle, zones):
                obstacles.append(obstacle)
                break
    spec = MapSpec(
        name=name,
        room=(0.0, 0.0, *opts.room_size),
        obstacles=tuple(obstacles),
        start=start,
        goal=goal,
        description="generated by envs.maps.generate_cluttered_map",
    )
    return spec


def generate_cluttered_map(seed: int, options: GeneratorOptions | None = None) -> MapSpec:
    """A random cluttered room with a start and goal the rigid pair can join.

    Args:
        seed: seed of ``np.random.default_rng``; the same seed and options give the same map.
        options: generator options; None uses the defaults.

    Returns:
        A map named ``"generated_<seed>"`` that passes :func:`pair_path_exists`.

    Raises:
        MapError: when no feasible map is found within ``options.max_tries`` draws.
    """
    opts = options if options is not None else GeneratorOptions()
    rng = np.random.default_rng(seed)
    for _ in range(opts.max_tries):
        spec = _draw_map(rng, opts, f"generated_{seed}")
        if spec is not None and pair_path_exists(spec, opts.resolution, opts.headings):
            return spec
    raise MapError(
        f"no feasible map found in {opts.max_tries} tries (seed {seed}); raise "
        "GeneratorOptions.max_tries, enlarge room_size, or lower obstacle_count/box_size"
    )
