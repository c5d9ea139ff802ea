"""Maps of the cooperative-transport room: specs, files, ROS maps, generator, feasibility.

No MuJoCo here: the scene builder (``envs``) and the planner consume these plain specs.
"""

from envs.maps._images import read_pgm
from envs.maps.feasibility import (
    PairPathResult,
    PairPoses,
    pair_path_exists,
    pair_path_search,
    pick_pair_poses,
)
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
from envs.maps.ros import (
    RosMapCells,
    RosMapFiles,
    load_ros_map,
    read_ros_cells,
    read_ros_map,
    save_ros_map,
)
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
    "PairPoses",
    "RosMapCells",
    "RosMapFiles",
    "Pose2D",
    "generate_cluttered_map",
    "pick_pair_poses",
    "read_ros_map",
    "save_ros_map",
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
