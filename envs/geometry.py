"""Plain-number geometry of the carried system, shared by the scene, the maps and the planner.

No MuJoCo import here: the planner and the map generator use these numbers without a simulator.

Conventions (top view, metres, radians):
    * Robot 1 (``r1``) walks forward at the start: it faces the direction of travel, with the table
      in front of it. Robot 2 (``r2``) faces robot 1 across the table and walks backward.
    * A pair pose ``(x, y, yaw)`` is the pose of the table centre, ``yaw`` pointing from robot 1
      towards robot 2 (robot 1's heading in the nominal configuration).
    * Each robot's pivot is the midpoint of its two hands (Sec. 2.1 of the paper), on the table's
      grasp line, ``PIVOT_AHEAD_OF_PELVIS`` in front of the robot's pelvis (torso) frame.
"""

from __future__ import annotations

TABLE_TOP_LENGTH = 0.60
"""Table top length along the carrying axis [m]."""
TABLE_TOP_WIDTH = 0.30
"""Table top width [m]."""
TABLE_TOP_THICKNESS = 0.02
"""Table top thickness [m]."""
TABLE_LEG_LENGTH = 0.20
"""Length of each of the four table legs [m]."""
TABLE_LEG_RADIUS = 0.02
"""Radius of each table leg (40 mm diameter) [m]."""
TABLE_DEFAULT_MASS = 0.4
"""Default table mass [kg]."""
HANDLE_OFFSET = 0.02
"""Distance of each grasp handle's axis beyond the table top's short edge [m]."""
GRASP_HALF_LENGTH = TABLE_TOP_LENGTH / 2 + HANDLE_OFFSET
"""Distance from the table centre to each robot's pivot (grasp line) [m]."""
HAND_HALF_SPACING = 0.08
"""Lateral distance of each hand from the pivot, along the handle [m]."""
PIVOT_AHEAD_OF_PELVIS = 0.16
"""Distance from a robot's pelvis frame to its pivot, along its heading [m]."""
PELVIS_TO_TABLE_CENTRE = GRASP_HALF_LENGTH + PIVOT_AHEAD_OF_PELVIS
"""Distance from a robot's pelvis to the table centre in the nominal configuration [m]."""
ROBOT_FOOTPRINT_LENGTH = 0.22
"""Length (along its heading) of the rectangle that bounds one standing Nao from above [m]."""
ROBOT_FOOTPRINT_WIDTH = 0.34
"""Width of the rectangle that bounds one standing Nao (arms included) from above [m]."""
