"""Maps of the cooperative-transport room: specs, files, ROS maps, generator, feasibility.

No MuJoCo here: the scene builder (``envs``) and the planner consume these plain specs.
"""

from envs.maps.feasibility import PairPathResult, pair_path_exists, pair_path_search
from envs.maps.generate import GeneratorOptions, generate_cluttered_map
from envs.maps.grid import OccupancyGrid
from envs.maps.io import (
    load_map,
    load_map_yaml,
    map_from_dict,
    map_to_dict,
    named_maps,
    save_map_yaml,
)
from envs.maps.ros import load_ros_map, read_pgm, read_ros_cells
from envs.maps.spec import (
    BoxObstacle,
    CylinderObstacle,
    MapSpec,
    MovingObstacle,
    Obstacle,
    Pose2D,
    pair_footprint,
)

__all__ = [
    "BoxObstacle",
    "CylinderObstacle",
    "GeneratorOptions",
    "MapSpec",
    "MovingObstacle",
    "Obstacle",
    "OccupancyGrid",
    "PairPathResult",
    "Pose2D",
    "generate_cluttered_map",
    "load_map",
    "load_map_yaml",
    "load_ros_map",
    "map_from_dict",
    "map_to_dict",
    "named_maps",
    "pair_footprint",
    "pair_path_exists",
    "pair_path_search",
    "read_pgm",
    "read_ros_cells",
    "save_map_yaml",
]
