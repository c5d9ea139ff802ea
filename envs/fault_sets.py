"""Named fault sets of ``cotransport_v1``: the paper's failure cases and a realistic sensor model.

A fault set is the options an env is built with (``build``: what cannot change between episodes,
the plain floor's texture) and the options of each ``reset`` (``reset``: faults and noise levels,
see ``envs.config.EPISODE_OPTIONS``)::

    env = cotransport_v1.parallel_env(map="paper_3", **fault_set("realistic").build)
    env.reset(seed=100, options=fault_set("realistic").reset)

The ``moved`` set depends on the map (:func:`moved_obstacle_fault`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from envs.errors import ConfigError


class FaultSet(NamedTuple):
    """A named fault set.

    Attributes:
        build: ``cotransport_v1`` constructor options.
        reset: ``reset(options=...)`` options.
    """

    build: dict[str, Any]
    reset: dict[str, Any]

    def env_options(self) -> dict[str, Any]:
        """Both parts as constructor options (every episode the same set, no reset options)."""
        faults = {**self.build.get("faults", {}), **self.reset.get("faults", {})}
        return {**self.build, **self.reset, **({"faults": faults} if faults else {})}


REALISTIC_NOISE: dict[str, Any] = {
    "faults": {
        # Nao H25 V5 datasheet (Aldebaran, "NAO H25 technical overview"): 12-bit magnetic rotary
        # encoders, 4096 counts a turn (1.53 mrad); quantisation noise 1.53 / sqrt(12) = 0.44
        # mrad, rounded up for the gears' backlash.
        "encoder_noise_std": 0.0005,
        # PrimeSense sensors (the Xtion the paper's Naos wore): Khoshelham & Oude Elberink 2012,
        # "Accuracy and resolution of Kinect depth data", Sensors 12(2): random error growing
        # with the square of the distance, 1.5 mm at 1 m to about 4 cm at 5 m.
        "depth_noise_std": 0.0015,
        # Missing returns along depth discontinuities (the projector's shadow): Nguyen, Izadi &
        # Lovell 2012, "Modeling Kinect sensor noise for improved 3D reconstruction and tracking"
        # (3DIMPVT): half the pixels at a jump of 4 % of the depth or more read no return.
        "depth_edge_dropout": 0.5,
        "depth_edge_jump": 0.04,
        # The RGB camera: about 1 % of the grey range, with the exposure's motion blur (30 fps).
        "image_noise_std": 2.5,
        "motion_blur": True,
    },
    # The Nao V5 inertial unit (same datasheet): 3-axis gyrometer of 5 % precision, 3-axis
    # accelerometer of 1 % precision (0.1 m/s^2 of 1 g); the board's angle estimate 0.3 deg.
    "gyro_noise_std": 0.005,
    "accel_noise_std": 0.1,
    "angle_noise_std": 0.005,
}
"""Sensor noise at the levels of the paper's hardware (the ``realistic`` fault set)."""

FAULT_SETS: dict[str, FaultSet] = {
    "none": FaultSet({}, {}),
    "blackout": FaultSet({}, {"faults": {"camera_blackouts": [(10.0, 15.0)]}}),
    "slip": FaultSet({}, {"faults": {"foot_slip": [(5.0, 20.0, 0.3)]}}),
    "moved": FaultSet({}, {}),  # map-dependent: see moved_obstacle_fault
    "plain": FaultSet({"faults": {"plain_floor": True}}, {}),
    "noise": FaultSet(
        {}, {"faults": {"encoder_noise_std": 0.001, "image_noise_std": 4.0, "depth_noise_std": 0.005}}
    ),
    "realistic": FaultSet({}, REALISTIC_NOISE),
}
"""The named fault sets (``noise``: heavier than ``realistic``, with no IMU noise or depth-edge dropout)."""

MOVED_OBSTACLE_TIME = 20.0
"""When the ``moved`` set's obstacle starts to slide [s]."""
MOVED_OBSTACLE_SPEED = 0.1
"""How fast it slides [m/s]: a person pushing a box, twice the pair's walking speed."""


def moved_obstacle_fault(map_spec: Any) -> dict[str, Any]:
    """The ``moved`` set's reset options on a map: an obstacle slides toward the pair's way.

    The obstacle nearest the start-goal midpoint slides, from ``MOVED_OBSTACLE_TIME`` on, halfway
    toward that midpoint at ``MOVED_OBSTACLE_SPEED``, halting short of the pair
    (``FaultOptions.obstacle_clearance``) rather than into it.

    Args:
        map_spec: an ``envs.maps.MapSpec``.

    Returns:
        Reset options (empty when the map has no obstacle).
    """
    if not map_spec.obstacles:
        return {}
    s = np.array([map_spec.start.x, map_spec.start.y])
    g = np.array([map_spec.goal.x, map_spec.goal.y])
    mid = 0.5 * (s + g)
    i = int(np.argmin([math.hypot(o.x - mid[0], o.y - mid[1]) for o in map_spec.obstacles]))
    ob = map_spec.obstacles[i]
    target = (ob.x + 0.5 * (mid[0] - ob.x), ob.y + 0.5 * (mid[1] - ob.y))
    move = (i, MOVED_OBSTACLE_TIME, float(target[0]), float(target[1]), float(getattr(ob, "yaw", 0.0)))
    return {"faults": {"moved_obstacles": [move], "obstacle_speed": MOVED_OBSTACLE_SPEED}}


def fault_set(name: str, map_spec: Any = None) -> FaultSet:
    """The named fault set (``moved`` needs the map).

    Raises:
        ConfigError: an unknown name (the message lists the valid ones), or ``moved`` without a map.
    """
    if name not in FAULT_SETS:
        raise ConfigError(f"unknown fault set {name!r}; choices: {sorted(FAULT_SETS)}")
    if name == "moved":
        if map_spec is None:
            raise ConfigError("the 'moved' fault set depends on the map: pass map_spec")
        return FaultSet({}, moved_obstacle_fault(map_spec))
    return FAULT_SETS[name]
