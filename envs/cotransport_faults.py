"""``cotransport_v1``'s faults during an episode: moved and sliding obstacles, foot slip, pushes.

``EpisodeFaults`` (a mixin of ``envs.cotransport_v1.CotransportEnv``) applies, tick by tick, the
faults drawn at reset (``envs.randomisation``): obstacles placed or slid to new poses (halting
short of the pair), the feet's friction in slip windows, and horizontal pushes on the torsos.
"""

from __future__ import annotations

import math

import numpy as np

from envs.config import FaultOptions
from envs.errors import ConfigError

HALT_TORSO_RADIUS = 0.2
"""A robot as a disc, for a sliding obstacle's halt test: the torso with its arms [m]."""
HALT_TABLE_RADIUS = 0.34
"""The 600 x 300 mm table as a disc (its half-diagonal) for the same test [m]."""


class EpisodeFaults:
    """The faults of ``CotransportEnv`` (a mixin: the env's state lives on the env)."""

    def _collect_moves(self, faults: FaultOptions) -> list[tuple[float, int, float, float, float]]:
        moves = [(m.time_s, m.index, m.pose.x, m.pose.y, m.pose.theta) for m in self.map.moving]
        moves += [(time_s, int(index), x, y, yaw) for index, time_s, x, y, yaw in faults.moved_obstacles]
        return sorted(moves)

    def _check_moves(self, faults: FaultOptions) -> None:
        for entry in faults.moved_obstacles:
            if int(entry[0]) >= len(self.map.obstacles):
                raise ConfigError(
                    f"faults.moved_obstacles: obstacle index {int(entry[0])} does not exist; the map "
                    f"has {len(self.map.obstacles)} obstacle(s)"
                )

    def _apply_faults(self) -> None:
        t = self.data.time
        while self._next_move < len(self._moves) and self._moves[self._next_move][0] <= t:
            _, index, x, y, yaw = self._moves[self._next_move]
            if self._faults.obstacle_speed > 0:
                self._sliding[index] = (x, y, yaw)
            else:
                self._place_obstacle(index, x, y, yaw)
            self._next_move += 1
        for index, target in list(self._sliding.items()):
            self._slide_obstacle(index, target)
        slip = None
        for t0, t1, mu in self._faults.foot_slip:
            if t0 <= t < t1:
                slip = mu
        if slip != self._slip_friction:  # the feet's friction changes only at a window's edge
            friction = self._foot_friction if slip is None else np.full_like(self._foot_friction, slip)
            self.model.geom_friction[self._foot_geoms, 0] = friction
            self._slip_friction = slip

    def _apply_pushes(self) -> None:
        """This tick's push forces on the torsos (``xfrc_applied``; zero outside every window)."""
        t = self.data.time
        active = (self._push_windows[:, 0] <= t) & (t < self._push_windows[:, 1])
        self.data.xfrc_applied[self._torso, :2] = self._push_forces[active].sum(axis=0)

    def _slide_obstacle(self, index: int, target: tuple[float, float, float]) -> None:
        """One tick of a moved obstacle sliding at ``obstacle_speed`` toward ``target``.

        It halts (this tick) while its footprint at the next position would come nearer to a
        robot's torso or the table, both taken as discs (``HALT_TORSO_RADIUS``,
        ``HALT_TABLE_RADIUS``), than ``obstacle_clearance`` and than it is now: it never closes
        in on the pair within that margin, and moves on once the way is clear.
        """
        x, y, yaw = self._obstacle_pose[index]
        dx, dy = target[0] - x, target[1] - y
        left = math.hypot(dx, dy)
        step = self._faults.obstacle_speed * self.options.control_dt
        k = 1.0 if left <= step else step / left
        nx, ny, nyaw = x + k * dx, y + k * dy, yaw + k * (target[2] - yaw)
        for body, radius in zip(self._truth_bodies, self._halt_radii, strict=True):
            centre = self.data.xpos[body, :2]
            gap = self._obstacle_gap(index, (nx, ny, nyaw), centre) - radius
            if (
                gap < self._faults.obstacle_clearance
                and gap < self._obstacle_gap(index, (x, y, yaw), centre) - radius
            ):
                return
        self._place_obstacle(index, nx, ny, nyaw)
        if k >= 1.0:
            del self._sliding[index]

    def _obstacle_gap(self, index: int, pose: tuple[float, float, float], point: np.ndarray) -> float:
        """Distance from a planar point to obstacle ``index``'s footprint at ``pose`` [m]."""
        hx, hy, r = self._obstacle_shape[index]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = point[0] - pose[0], point[1] - pose[1]
        u, v = c * dx + s * dy, -s * dx + c * dy  # the point in the obstacle's frame
        return math.hypot(max(abs(u) - hx, 0.0), max(abs(v) - hy, 0.0)) - r

    def _place_obstacle(self, index: int, x: float, y: float, yaw: float) -> None:
        self._obstacle_pose[index] = (x, y, yaw)
        mocap = self._obstacle_mocap[index]
        self.data.mocap_pos[mocap, :2] = (x, y)
        self.data.mocap_quat[mocap] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
