"""The residual walking task: the pair carries the table along a straight path, cameras off.

The base is the classical walking stack alone (``baseline.locomotion.walking.WalkingController``
per robot: footsteps, ZMP preview, whole-body QP), each robot following its pelvis share of the
table-centre path, on an open floor whose goal is the path's end. Each episode draws a foot-slip
window and a push on the torsos from the reset seed (``envs.config.FaultOptions`` ranges), so that
the base alone fails on part of the episodes. Success is the env's ``goal_reached``: the table
within ``goal_tolerance`` (10 cm) of the path's end, settled (both robots still for
``settle_time``), with no fall, collision or broken grasp before.

The residual (``agents.residual``) acts on the leg joints only (``LEG_JOINTS``).

The fault ranges (``SLIP``, ``PUSH``) were fixed before any training, on tuning seeds only
(``agents.residual.TUNING_SEEDS``): the base alone delivered 26 of 40 episodes (65 %, Wilson 95 %
50-78 %; 8 falls), within the 40-80 % aimed at (``python -m benchmarks.residual --tuning
--episodes 40``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.per_robot import PerRobotResidualEnv
from agents.residual import LEG_JOINTS, ResidualEnv, ResidualOptions
from envs.config import CotransportOptions, FaultOptions
from envs.errors import ConfigError
from envs.options_io import from_mapping

SLIP = ((2.0, 5.0), (6.0, 10.0), (0.05, 0.4))
"""The slip window of an episode: start [s], end [s] and the feet's friction during it [-]."""
PUSH = ((3.0, 9.0), (0.1, 0.3), (8.0, 24.0))
"""The push of an episode: start [s], duration [s], force on each torso [N].

A 0.2 s push of 15 N was survived and one of 20 N felled the pair (seed 0, at 4 s, on the 0.5 m
path): the range straddles that edge.
"""


@dataclass(frozen=True)
class WalkingTaskOptions:
    """Options of the residual walking task.

    Attributes:
        path_length: length of the straight table-centre path, from the start along +x [m].
        speed: table-centre speed along it [m/s] (the walking controllers' 5 cm/s).
        max_residual: bound of each leg joint's residual [rad].
        foot_slip: ``FaultOptions.foot_slip`` entries, with ranges drawn per reset.
        pushes: ``FaultOptions.pushes`` entries, with ranges drawn per reset.
        goal_bonus: reward on a delivery (``ResidualOptions.goal_bonus``) [-].
        max_cycles: control ticks before truncation; None: the walk's time plus 8 s (the first
            step's wait, the 2 s settling, margin).
        table_mass: table mass [kg] (the controllers' hand loads follow it).
    """

    path_length: float = 0.5
    speed: float = 0.05
    max_residual: float = 0.02
    foot_slip: tuple = (SLIP,)
    pushes: tuple = (PUSH,)
    goal_bonus: float = 10.0
    max_cycles: int | None = None
    table_mass: float = 0.4

    def __post_init__(self) -> None:
        for name in ("path_length", "speed", "max_residual", "table_mass"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise ConfigError(f"WalkingTaskOptions.{name} must be a positive number, got {value!r}")
        if self.path_length > 2.5:
            raise ConfigError(
                f"WalkingTaskOptions.path_length must be <= 2.5 m (the room), got {self.path_length}"
            )
        cycles = self.max_cycles
        if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1):
            raise ConfigError(
                f"WalkingTaskOptions.max_cycles must be None or an integer >= 1, got {cycles!r}"
            )
        faults = FaultOptions(foot_slip=self.foot_slip, pushes=self.pushes)  # validates them
        object.__setattr__(self, "foot_slip", faults.foot_slip)
        object.__setattr__(self, "pushes", faults.pushes)
        ResidualOptions(residual_scale=self.max_residual, goal_bonus=self.goal_bonus)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> WalkingTaskOptions:
        """Options from a mapping (a YAML file's ``task``), rejecting unknown keys with the valid ones."""
        return from_mapping(cls, values, "task options", ConfigError)

    @property
    def faults(self) -> FaultOptions:
        """The env's faults: the slip windows and the pushes."""
        return FaultOptions(foot_slip=self.foot_slip, pushes=self.pushes)

    @property
    def walk_time(self) -> float:
        """The path's duration at ``speed`` [s]."""
        return self.path_length / self.speed

    @property
    def cycles(self) -> int:
        """``max_cycles`` resolved [ticks of 10 ms]."""
        return (
            self.max_cycles if self.max_cycles is not None else int(math.ceil(100 * (self.walk_time + 8.0)))
        )

    def env_options(self) -> CotransportOptions:
        """The env: an open 6 x 6 m floor, start at the origin, goal at the path's end, no cameras."""
        from envs.maps.spec import MapSpec, Pose2D

        room = (-3.0, -3.0, 3.0, 3.0)
        spec = MapSpec("open_floor", room, (), Pose2D(0.0, 0.0, 0.0), Pose2D(self.path_length, 0.0, 0.0))
        return CotransportOptions(
            map=spec, cameras=False, max_cycles=self.cycles, table_mass=self.table_mass, faults=self.faults
        )

    def residual_options(self) -> ResidualOptions:
        """The residual on the legs, at most ``max_residual``."""
        return ResidualOptions(
            residual_scale=self.max_residual, joints=LEG_JOINTS, goal_bonus=self.goal_bonus
        )


def straight_path(length: float, speed: float, samples: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """The table-centre path: ``length`` metres along +x at ``speed``.

    Returns:
        ``(times (N,) [s], poses (N, 3) [m, m, rad])`` in the world frame, from the origin.
    """
    times = np.linspace(0.0, length / speed, samples)
    return times, np.column_stack([speed * times, np.zeros(samples), np.zeros(samples)])


class WalkingBase:
    """The base policy: each robot's ``WalkingController`` walks its share of a straight path.

    Each robot sees only its own observation (encoders, IMU, FSRs). One controller tick per call.

    Args:
        path_length: the table-centre path's length [m].
        speed: its speed [m/s].
        table_mass: table mass [kg]: each hand carries a quarter of it in the controllers' model.
        agents: the robots.
    """

    def __init__(
        self,
        path_length: float,
        speed: float,
        table_mass: float = 0.4,
        agents: tuple[str, ...] = ("r1", "r2"),
    ) -> None:
        from baseline.locomotion.robot_model import with_hand_loads
        from envs.robot import build_pinocchio_model

        self.model = with_hand_loads(build_pinocchio_model(), table_mass / 4.0)
        self.agents = agents
        self.controllers: dict[str, Any] = {}
        self.path = straight_path(path_length, speed)

    def reset(self, observations: dict[str, Any]) -> None:
        """New controllers, started from each robot's measurements, on its pelvis trajectory.

        New rather than reset: ``WalkingController.reset`` keeps some state of the last episode
        (the previous QP velocities of the compliance terms, among others), so that an episode
        would depend on the one before; new ones make each seed's episode the same whatever ran
        before (about 10 ms per reset, under 1 % of an episode).
        """
        from baseline.locomotion.trajectories import robot_pelvis_trajectory
        from baseline.locomotion.walking import WalkingController

        times, centre = self.path
        self.controllers = {a: WalkingController(model=self.model) for a in self.agents}
        for i, agent in enumerate(self.agents):
            self.controllers[agent].reset(observations[agent])
            self.controllers[agent].set_trajectory(*robot_pelvis_trajectory(times, centre, i))

    def __call__(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """One controller tick per robot: its 25 joint targets [rad]."""
        return {a: self.controllers[a].step(observations[a]).action for a in observations}


def make_walking_env(options: WalkingTaskOptions | None = None) -> tuple[Any, WalkingBase]:
    """The task's ``cotransport_v1`` env and its walking base."""
    from envs.cotransport_v1 import CotransportEnv

    options = options or WalkingTaskOptions()
    env = CotransportEnv(options.env_options())
    return env, WalkingBase(
        options.path_length, options.speed, options.table_mass, tuple(env.possible_agents)
    )


def centralised_env(options: WalkingTaskOptions | None = None) -> ResidualEnv:
    """The centralised single-agent view of the task (both robots' legs, one policy)."""
    options = options or WalkingTaskOptions()
    env, base = make_walking_env(options)
    return ResidualEnv(env, base, options.residual_options())


def per_robot_env(options: WalkingTaskOptions | None = None) -> PerRobotResidualEnv:
    """The per-robot PettingZoo view of the task (each robot its legs' residual); it pickles."""
    options = options or WalkingTaskOptions()
    env, base = make_walking_env(options)
    rebuild = functools.partial(per_robot_env, options)
    return PerRobotResidualEnv(env, base, options.residual_options(), rebuild=rebuild)
