"""``cotransport_v1``'s ground truth: metrics, rewards, the episode's end, infos and the state.

One compiled call (``_truth_kernel``) reads every privileged number of an instant; the mixin
``GroundTruthRewards`` of ``envs.cotransport_v1.CotransportEnv`` turns them into the reward terms,
the termination cause (delivery after settling, fall, broken grasp, collision, divergence) and the
infos. None of it is a policy input of the baseline.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from envs.sensors import planar_from_matrix

REWARD_TERMS = ("progress", "sync", "tilt", "collision", "fall", "effort")
"""Names of the reward terms, in ``infos[agent]["reward_terms"]``."""


# Layout of ``_truth_kernel``'s output after the poses (robots * 3 torso, then 3 table numbers).
T_DISTANCE, T_YAW, T_SYNC, T_TILT, T_DRIFT, T_TABLE_HIT, T_EFFORT, T_DIVERGED, T_ROBOTS = (
    0, 1, 2, 5, 6, 7, 8, 9, 10
)  # fmt: skip


@njit(cache=True)
def _truth_kernel(  # long: one compiled (numba) loop
    xpos: np.ndarray,
    xmat: np.ndarray,
    sensordata: np.ndarray,
    qpos: np.ndarray,
    force: np.ndarray,
    contacts: np.ndarray,
    ncon: int,
    solid: np.ndarray,
    owner: np.ndarray,
    bodies: np.ndarray,
    table: bool,
    weld_index: np.ndarray,
    weld_anchor: np.ndarray,
    params: np.ndarray,
) -> np.ndarray:
    """The ground truth of one instant in one compiled call (``GroundTruth``'s numbers).

    Args:
        xpos: ``data.xpos``.
        xmat: ``data.xmat``.
        sensordata: ``data.sensordata`` (the weld-gap sensors).
        qpos: ``data.qpos`` (checked for NaN and infinities).
        force: ``data.actuator_force`` (the effort).
        contacts: ``data.contact.geom``; the first ``ncon`` rows are the contacts.
        ncon: number of contacts.
        solid: per geom, 1 for an obstacle or a wall.
        owner: per geom, 0 none, 1 robot 1, 2 robot 2, 3 the table.
        bodies: the torsos, then the table when ``table``.
        table: the pair carries the table.
        weld_index: (k, 3) sensordata indices of the grippers in the table frame.
        weld_anchor: (k, 3) the welds' anchors in the table frame.
        params: goal x, y, yaw; fall height; fall tilt; nominal torso distance.

    Returns:
        Poses (robots torsos, then the table or torso 1) (x, y, yaw), then the ``T_*`` entries,
        robot collisions and falls per robot (0/1).
    """
    n = bodies.shape[0] - (1 if table else 0)
    base = 3 * n + 3
    out = np.zeros(base + T_ROBOTS + 2 * n)
    for k in range(bodies.shape[0]):
        b = bodies[k]
        out[3 * k] = xpos[b, 0]
        out[3 * k + 1] = xpos[b, 1]
        out[3 * k + 2] = math.atan2(xmat[b, 3], xmat[b, 0])
    if not table:
        out[3 * n : 3 * n + 3] = out[0:3]
    tx, ty, tyaw = out[3 * n], out[3 * n + 1], out[3 * n + 2]
    out[base + T_DISTANCE] = math.hypot(tx - params[0], ty - params[1])
    out[base + T_YAW] = abs((tyaw - params[2] + math.pi) % (2 * math.pi) - math.pi)
    if n == 2:  # robot 2 in robot 1's frame minus the nominal
        c, s = math.cos(out[2]), math.sin(out[2])
        ix = -c * out[0] - s * out[1]
        iy = s * out[0] - c * out[1]
        iyaw = (-out[2] + math.pi) % (2 * math.pi) - math.pi
        c, s = math.cos(iyaw), math.sin(iyaw)
        rx = ix + c * out[3] - s * out[4]
        ry = iy + s * out[3] + c * out[4]
        ryaw = (iyaw + out[5] + math.pi) % (2 * math.pi) - math.pi
        out[base + T_SYNC] = rx - params[5]
        out[base + T_SYNC + 1] = ry
        out[base + T_SYNC + 2] = (ryaw - math.pi + math.pi) % (2 * math.pi) - math.pi
    for i in range(n):
        b = bodies[i]
        tilt = math.acos(max(-1.0, min(1.0, xmat[b, 8])))
        if xpos[b, 2] < params[3] or tilt > params[4]:
            out[base + T_ROBOTS + n + i] = 1.0
    if table:
        b = bodies[n]
        out[base + T_TILT] = math.acos(max(-1.0, min(1.0, xmat[b, 8])))
        drift = 0.0
        for k in range(weld_index.shape[0]):
            gap = 0.0
            for j in range(3):
                d = sensordata[weld_index[k, j]] - weld_anchor[k, j]
                gap += d * d
            drift = max(drift, gap)
        out[base + T_DRIFT] = math.sqrt(drift)
    for c in range(ncon):
        g1, g2 = contacts[c, 0], contacts[c, 1]
        if solid[g1] or solid[g2]:
            other = owner[g2] if solid[g1] else owner[g1]
            if other == 3:
                out[base + T_TABLE_HIT] = 1.0
            elif 1 <= other <= n:
                out[base + T_ROBOTS + other - 1] = 1.0
    effort = 0.0
    for j in range(force.shape[0]):
        effort += force[j] * force[j]
    out[base + T_EFFORT] = effort
    for j in range(qpos.shape[0]):
        if not math.isfinite(qpos[j]):
            out[base + T_DIVERGED] = 1.0
            break
    return out


class GroundTruth(NamedTuple):
    """Privileged metrics of one instant (for rewards and infos, never for a policy).

    Attributes:
        torso_poses: planar world pose of each robot's torso [m, rad].
        table_pose: planar world pose of the table centre (the torso for a single robot).
        distance_to_goal: table-centre distance to the goal [m].
        yaw_to_goal: absolute table yaw error to the goal [rad].
        sync_error: robot 2's pose in robot 1's frame minus the nominal (x, y, yaw) [m, rad].
        robot_collision: per robot, touching an obstacle or a wall.
        table_collision: the table touches an obstacle or a wall.
        fallen: per robot, torso too low or too tilted.
        table_tilt: angle of the table's normal from the vertical [rad].
        hand_drift: largest hand-weld gap [m].
    """

    torso_poses: list[np.ndarray]
    table_pose: np.ndarray
    distance_to_goal: float
    yaw_to_goal: float
    sync_error: np.ndarray
    robot_collision: list[bool]
    table_collision: bool
    fallen: list[bool]
    table_tilt: float
    hand_drift: float


STATE_BOUND = 1.0e4


class GroundTruthRewards:
    """Ground truth, rewards and infos of ``CotransportEnv`` (a mixin: the state lives on the env)."""

    def _torso_planar(self, i: int) -> np.ndarray:
        b = self._torso[i]
        return planar_from_matrix(self.data.xpos[b], self.data.xmat[b].reshape(3, 3))

    def _table_planar(self) -> np.ndarray:
        if self._table < 0:
            return self._torso_planar(0)
        b = self._table
        return planar_from_matrix(self.data.xpos[b], self.data.xmat[b].reshape(3, 3))

    def _ground_truth(self) -> GroundTruth:
        data = self.data
        n = len(self.possible_agents)
        qpos, _, sensordata, xpos, xmat, force = self._views
        v = _truth_kernel(
            xpos, xmat, sensordata, qpos, force, data.contact.geom,
            data.ncon, self._geom_solid_u8, self._geom_owner, self._truth_bodies, self._table >= 0,
            self._weld_index, self._weld_anchor, self._truth_params,
        )  # fmt: skip
        base = 3 * n + 3
        x = v[base:].tolist()
        self._effort = x[T_EFFORT]
        self._diverged = x[T_DIVERGED] > 0
        return GroundTruth(
            torso_poses=[v[3 * i : 3 * i + 3] for i in range(n)],
            table_pose=v[3 * n : base],
            distance_to_goal=x[T_DISTANCE],
            yaw_to_goal=x[T_YAW],
            sync_error=v[base + T_SYNC : base + T_SYNC + 3],
            robot_collision=[h > 0 for h in x[T_ROBOTS : T_ROBOTS + n]],
            table_collision=x[T_TABLE_HIT] > 0,
            fallen=[f > 0 for f in x[T_ROBOTS + n : T_ROBOTS + 2 * n]],
            table_tilt=x[T_TILT],
            hand_drift=x[T_DRIFT],
        )

    def sync_error(self) -> np.ndarray:
        """Ground truth: robot 2's planar pose in robot 1's frame minus the nominal (x, y, yaw)."""
        return self._ground_truth().sync_error

    def _collisions(self) -> tuple[list[bool], bool]:
        ncon = self.data.ncon
        robots = [False] * len(self.possible_agents)
        if ncon == 0:
            return robots, False
        geoms = self.data.contact.geom[:ncon]
        solid = self._geom_solid[geoms]
        hit = solid[:, 0] | solid[:, 1]
        if not hit.any():
            return robots, False
        owner = self._geom_owner[geoms]
        other = np.where(solid[:, 0], owner[:, 1], owner[:, 0])[hit]
        for i in range(len(robots)):
            robots[i] = bool(np.any(other == i + 1))
        return robots, bool(np.any(other == 3))

    def _zero_terms(self) -> dict[str, float]:
        return dict.fromkeys(REWARD_TERMS, 0.0)

    def _reward_terms_and_end(self, truth: GroundTruth) -> tuple[dict[str, float], str]:
        scales = self.options.reward
        collided = any(truth.robot_collision) or truth.table_collision
        fell = any(truth.fallen)
        sync = truth.sync_error
        terms = {
            "progress": scales.progress * (self._prev_distance - truth.distance_to_goal),
            "sync": -scales.sync * math.hypot(sync[0], sync[1]),
            "tilt": -scales.tilt * truth.table_tilt,
            "collision": -scales.collision * float(collided),
            "fall": -scales.fall * float(fell),
            "effort": -scales.effort * self._effort,
        }
        self._prev_distance = truth.distance_to_goal
        cause = ""
        if fell:
            cause = "fall"
        elif self._table >= 0 and truth.hand_drift > self.options.grasp_break_distance:
            cause = "grasp_broken"
            self.data.eq_active[list(self.scene.weld_ids)] = 0
        elif self.options.terminate_on_collision and collided:
            cause = "collision"
        elif self._settled(truth, collided):
            cause = "goal_reached"
        if self._diverged:
            cause = "simulation_diverged"
        return terms, cause

    def _settled(self, truth: GroundTruth, collided: bool) -> bool:
        """Counts a tick of settling at the goal; whether the table is now delivered.

        Delivered: the table centre within the goal's tolerances and both robots standing still
        (torso speed and yaw rate under ``settle_speed`` and ``settle_yaw_rate``, ground truth)
        for ``settle_time``, with no contact with an obstacle meanwhile.
        """
        opts = self.options
        inside = truth.distance_to_goal < opts.goal_tolerance and truth.yaw_to_goal < opts.goal_yaw_tolerance
        if not inside:
            self._settled_ticks = 0
            return False
        if self._goal_entry_time is None:
            self._goal_entry_time = float(self.data.time)
        still = not collided and all(self._standing_still(i) for i in range(len(self.possible_agents)))
        self._settled_ticks = self._settled_ticks + 1 if still else 0
        return self._settled_ticks * opts.control_dt >= opts.settle_time - 1e-9

    def _standing_still(self, i: int) -> bool:
        """Robot ``i``'s torso moves slower than the settle thresholds (ground truth)."""
        v = self.data.qvel[self._root_dof[i] : self._root_dof[i] + 6]
        if math.hypot(v[0], v[1]) >= self.options.settle_speed:
            return False
        # The free joint's angular velocity is in the body frame: its world z component.
        yaw_rate = float(self.data.xmat[self._torso[i]].reshape(3, 3)[2] @ v[3:6])
        return abs(yaw_rate) < self.options.settle_yaw_rate

    def _infos(self, truth: GroundTruth, terms: dict[str, float], cause: str) -> dict[str, dict[str, Any]]:
        common = {
            "time": float(self.data.time),
            "goal_entry_time": self._goal_entry_time,
            "settled_time": self._settled_ticks * self.options.control_dt,
            "sync_error": truth.sync_error,
            "table_tilt": truth.table_tilt,
            "hand_drift": truth.hand_drift,
            "distance_to_goal": truth.distance_to_goal,
            "yaw_to_goal": truth.yaw_to_goal,
            "table_collision": truth.table_collision,
            "table_pose": truth.table_pose,
            "termination": cause,
            "reward_terms": terms,
        }
        out = {}
        live = self.agents
        for i, agent in enumerate(self.possible_agents):
            if agent in live:
                out[agent] = {
                    **common,
                    "robot_collision": truth.robot_collision[i],
                    "fallen": truth.fallen[i],
                    "torso_pose": truth.torso_poses[i],
                }
        return out

    def state(self) -> np.ndarray:
        """The privileged global state (see the manual's State section)."""
        data = self.data
        parts = []
        for i in range(len(self.possible_agents)):
            r, v = self.scene.root_qpos[i], self.scene.root_dof[i]
            parts += [data.qpos[r : r + 7], data.qvel[v : v + 6]]
            parts += [data.qpos[self.scene.joint_qpos[i]], data.qvel[self.scene.joint_dof[i]]]
        if self._table >= 0:
            t = self.scene.table_qpos
            dof = int(self.model.jnt_dofadr[self.model.joint("table_root").id])
            parts += [data.qpos[t : t + 7], data.qvel[dof : dof + 6]]
        return np.clip(np.concatenate(parts), -STATE_BOUND, STATE_BOUND)
