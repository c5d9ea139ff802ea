"""Walking runs in full-dynamics MuJoCo: one Nao alone, or the pair carrying the table.

The simulation side (``SimRobots``) drives MuJoCo only through the servo targets (``data.ctrl``) and
returns observations with the fields and order of ``cotransport_v1`` (joint encoders, IMU, FSRs);
ground truth is read only for the metrics. The controller side is
``baseline.locomotion.walking.WalkingController``.

    python -m benchmarks.walking --json runs/walking.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from baseline.locomotion.robot_model import with_hand_loads
from baseline.locomotion.trajectories import robot_pelvis_trajectory, straight_trajectory
from baseline.locomotion.walking import WalkingController, WalkingOptions
from envs.robot import NaoModelOptions
from envs.scene import SceneOptions, build_scene
from envs.scene_welds import weld_residuals


def _quat_rp(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class SimRobots:
    """One or two Naos in MuJoCo behind the env's action/observation interface.

    Args:
        robots: 1 (alone, no table) or 2 (carrying the table).
        robot: servo options of the Naos.
        substeps: physics steps per 10 ms tick.
        timestep: physics step [s].
    """

    def __init__(
        self,
        robots: int = 1,
        robot: NaoModelOptions | None = None,
        substeps: int = 5,
        timestep: float = 0.002,
        table_mass: float = 0.4,
    ) -> None:
        opts = SceneOptions(
            robots=robots,
            table=robots == 2,
            walls=False,
            timestep=timestep,
            robot=robot if robot is not None else NaoModelOptions(),
            table_mass=table_mass,
            room=(-3.0, -3.0, 3.0, 3.0),
        )
        self.scene = build_scene(opts)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.substeps = substeps
        self.agents = ["r1", "r2"][:robots]
        m = self.model
        self._adr = [
            {n: int(m.sensor_adr[m.sensor(p + n).id]) for n in ("gyro", "accel", "torso_quat", "LFsrFL")}
            for p in self.scene.prefixes
        ]
        self._torso = [m.body(p + "torso").id for p in self.scene.prefixes]
        self.reset()

    def reset(self) -> dict:
        """Initial state; returns the observations."""
        self.scene.reset(self.data)
        self._targets = [self.data.ctrl[a].copy() for a in self.scene.actuators]
        return self.observe()

    def observe(self) -> dict:
        """Observations per agent (cotransport_v1 fields, no camera)."""
        out = {}
        sd = self.data.sensordata
        for i, agent in enumerate(self.agents):
            a = self._adr[i]
            w, x, y, z = sd[a["torso_quat"] : a["torso_quat"] + 4]
            roll, pitch, _ = _quat_rp(w, x, y, z)
            out[agent] = {
                "joint_pos": self.data.qpos[self.scene.actuated_qpos[i]].copy(),
                "joint_vel": self.data.qvel[self.scene.actuated_dof[i]].copy(),
                "gyro": sd[a["gyro"] : a["gyro"] + 3].copy(),
                "accel": sd[a["accel"] : a["accel"] + 3].copy(),
                "torso_rp": np.array([roll, pitch]),
                "fsr": sd[a["LFsrFL"] : a["LFsrFL"] + 8].copy(),
            }
        return out

    def step(self, actions: dict) -> dict:
        """One 10 ms tick: targets ramped linearly over the substeps (as the env does)."""
        new = [np.asarray(actions[a], dtype=float) for a in self.agents]
        for k in range(self.substeps):
            w = (k + 1) / self.substeps
            for i, acts in enumerate(self.scene.actuators):
                self.data.ctrl[acts] = self._targets[i] + w * (new[i] - self._targets[i])
            mujoco.mj_step(self.model, self.data)
        self._targets = new
        return self.observe()

    def torso_pose(self, i: int = 0) -> np.ndarray:
        """Ground-truth torso ``(x, y, z, roll, pitch, yaw)`` (metrics only)."""
        b = self._torso[i]
        w, x, y, z = self.data.xquat[b]
        return np.array([*self.data.xpos[b], *_quat_rp(w, x, y, z)])

    def fallen(self, i: int = 0) -> bool:
        """Torso under 0.2 m or tilted over 0.7 rad (the env's fall test)."""
        p = self.torso_pose(i)
        return bool(p[2] < 0.2 or abs(p[3]) > 0.7 or abs(p[4]) > 0.7)

    def weld_gaps(self) -> np.ndarray:
        """Hand-to-handle weld gaps [m] (pair only)."""
        return weld_residuals(self.scene, self.data) if self.scene.weld_ids else np.zeros(0)


class EnvRobots(SimRobots):
    """The same interface on the real ``cotransport_v1`` env (open floor map, no cameras).

    Args:
        robots: 1 (alone) or 2 (carrying the table).
        robot: servo options of the Naos.
        table_mass: table mass [kg].
    """

    def __init__(
        self, robots: int = 1, robot: NaoModelOptions | None = None, table_mass: float = 0.4, **_: object
    ) -> None:
        from envs.cotransport_v1 import CotransportEnv
        from envs.maps.spec import MapSpec, Pose2D

        room = (-3.0, -3.0, 3.0, 3.0)
        spec = MapSpec("open_floor", room, (), Pose2D(0.0, 0.0, 0.0), Pose2D(2.0, 0.0, 0.0))
        self.env = CotransportEnv(
            map=spec,
            robots=robots,
            cameras=False,
            robot=robot if robot is not None else NaoModelOptions(),
            table_mass=table_mass,
            max_cycles=100000,
            goal_tolerance=1e-6,
            goal_yaw_tolerance=1e-6,
            grasp_break_distance=0.02,
        )
        self.scene = self.env.scene
        self.model = self.env.model
        self.agents = list(self.env.possible_agents)
        self._torso = [self.model.body(p + "torso").id for p in self.scene.prefixes]
        self.termination = ""
        self.reset()

    @property
    def data(self):  # noqa: D102 - the env owns its MjData
        return self.env.data

    def reset(self) -> dict:
        """Initial state; returns the observations."""
        obs, _ = self.env.reset(seed=0)
        self._obs = obs
        return obs

    def observe(self) -> dict:
        """The last observations."""
        return self._obs

    def step(self, actions: dict) -> dict:
        """One env step (10 ms)."""
        if not self.env.agents:
            return self._obs
        obs, _, term, trunc, infos = self.env.step(actions)
        if obs:
            self._obs = obs
        for info in infos.values():
            if info.get("termination"):
                self.termination = info["termination"]
        return self._obs


@dataclass
class WalkResult:
    """Outcome of one single-robot walk (ground truth, for metrics)."""

    name: str
    fallen: bool
    time: float
    goal: list[float]
    final: list[float]
    position_error: float
    yaw_error: float
    odometry: list[float]
    qp_fallbacks: int
    wall_time: float
    log: dict = field(default_factory=dict, repr=False)
    corrections: int = 0
    fsr_agreement: float = 0.0


def walk_single(
    goal: tuple[float, float, float],
    options: WalkingOptions | None = None,
    robot: NaoModelOptions | None = None,
    name: str = "walk",
    extra_time: float = 1.5,
    max_time: float = 60.0,
    log: bool = False,
    max_corrections: int = 2,
    use_env: bool = True,
) -> WalkResult:  # long: one measurement, top to bottom
    """Walk one Nao from its start to ``goal`` (torso frame at the start) and measure the error."""
    sim = (EnvRobots if use_env else SimRobots)(1, robot)
    obs = sim.reset()
    ctrl = WalkingController(options=options)
    ctrl.reset(obs["r1"])
    start = sim.torso_pose(0)
    times, poses = straight_trajectory(goal)
    ctrl.set_trajectory(times, poses)
    t_end = min(ctrl.timeline.end_time + extra_time, max_time)
    fallbacks = 0
    fallen = False
    agree = ticks = 0
    trace: dict[str, list] = {"t": [], "torso": [], "com_ref": [], "est_com": [], "cop": []}
    wall = time.perf_counter()
    corrections = 0
    out = None
    while ctrl.time < t_end:
        if out is not None and ctrl.done and corrections < max_corrections:
            # Closed loop on the leg odometry: walk off the remaining estimated error.
            est = out.estimate.torso_planar
            err = np.asarray(goal) - est
            err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
            if math.hypot(err[0], err[1]) < 0.01 and abs(err[2]) < math.radians(1.5):
                break
            target = ctrl.command_from_odometry(np.asarray(goal, dtype=float), out.estimate)
            here = ctrl.commanded_torso()
            dist = math.hypot(*(target[:2] - here[:2]))
            duration = max(dist / 0.05, abs(target[2] - here[2]) / 0.2, 1.0)
            ctrl.set_trajectory(np.array([0.0, duration]), np.vstack([here, target]))
            t_end = min(ctrl.timeline.end_time + extra_time, max_time)
            corrections += 1
        out = ctrl.step(obs["r1"])
        fallbacks += out.wbc.qp.status.value != "solved"
        agree += out.support_agrees
        ticks += 1
        obs = sim.step({"r1": out.action})
        if log:
            trace["t"].append(ctrl.time)
            trace["torso"].append(sim.torso_pose(0).tolist())
            trace["com_ref"].append(out.com_ref.tolist())
            trace["est_com"].append(out.estimate.com.tolist())
            trace["cop"].append(out.estimate.cop.tolist())
        if sim.fallen(0):
            fallen = True
            break
    wall = time.perf_counter() - wall
    final = sim.torso_pose(0)
    # Express the final pose in the start frame (the trajectory's frame).
    c, s = math.cos(start[5]), math.sin(start[5])
    dx, dy = final[0] - start[0], final[1] - start[1]
    rel = np.array([c * dx + s * dy, -s * dx + c * dy, final[5] - start[5]])
    rel[2] = (rel[2] + math.pi) % (2 * math.pi) - math.pi
    pos_err = float(math.hypot(rel[0] - goal[0], rel[1] - goal[1]))
    yaw_err = float(abs((rel[2] - goal[2] + math.pi) % (2 * math.pi) - math.pi))
    return WalkResult(
        name,
        fallen,
        ctrl.time,
        list(goal),
        rel.tolist(),
        pos_err,
        yaw_err,
        out.estimate.torso_planar.tolist(),
        int(fallbacks),
        wall,
        trace,
        corrections=corrections,
        fsr_agreement=agree / max(ticks, 1),
    )


@dataclass
class PairResult:
    """Outcome of the pair's carrying walk (ground truth, for metrics)."""

    fallen: bool
    grasp_broken: bool
    termination: str
    time: float
    table_final: list[float]
    table_goal: list[float]
    max_weld_gap: float
    max_table_tilt: float
    wall_time: float
    log: dict = field(default_factory=dict, repr=False)


def pair_path(
    straight: float = 1.5,
    turn: float = math.pi / 2,
    speed: float = 0.05,
    turn_rate: float = 0.05,
    samples: int = 200,
):
    """Table-centre path: ``straight`` metres along +x, then a turn in place about the centre."""
    t1 = straight / speed
    t2 = t1 + abs(turn) / turn_rate
    times = np.linspace(0.0, t2, samples)
    x = np.where(times < t1, speed * times, straight)
    yaw = np.where(times < t1, 0.0, np.sign(turn) * turn_rate * (times - t1))
    return times, np.column_stack([x, np.zeros_like(x), yaw])


def walk_pair(
    straight: float = 1.5,
    turn: float = math.pi / 2,
    options: WalkingOptions | None = None,
    robot: NaoModelOptions | None = None,
    table_mass: float = 0.4,
    extra_time: float = 2.0,
    log: bool = False,
    log_every: int = 10,
) -> PairResult:
    """The pair carries the table ``straight`` metres, then turns it by ``turn`` in place."""
    sim = EnvRobots(2, robot, table_mass=table_mass)
    obs = sim.reset()
    from envs.robot import build_pinocchio_model

    model = with_hand_loads(build_pinocchio_model(), table_mass / 4.0)
    ctrls = {a: WalkingController(model=model, options=options) for a in sim.agents}
    times, centre = pair_path(straight, turn)
    for i, a in enumerate(sim.agents):
        ctrls[a].reset(obs[a])
        ctrls[a].set_trajectory(*robot_pelvis_trajectory(times, centre, i))
    t_end = max(c.timeline.end_time for c in ctrls.values()) + extra_time
    table = sim.model.body("table").id
    trace: dict[str, list] = {"t": [], "gap": [], "table": []}
    max_gap, max_tilt = 0.0, 0.0
    fallen = False
    wall = time.perf_counter()
    t = 0.0
    while t < t_end and sim.env.agents:
        actions = {a: ctrls[a].step(obs[a]).action for a in sim.agents}
        obs = sim.step(actions)
        t = ctrls["r1"].time
        gaps = sim.weld_gaps()
        max_gap = max(max_gap, float(gaps.max()))
        zaxis = sim.data.xmat[table].reshape(3, 3)[:, 2]
        max_tilt = max(max_tilt, float(math.acos(min(1.0, zaxis[2]))))
        if log and int(round(t / 0.01)) % log_every == 0:
            trace["t"].append(t)
            trace["gap"].append(gaps.tolist())
            trace["table"].append(sim.data.xpos[table].tolist())
        if sim.fallen(0) or sim.fallen(1):
            fallen = True
            break
    wall = time.perf_counter() - wall
    w, x, y, z = sim.data.xquat[table]
    tp = [*sim.data.xpos[table][:2], _quat_rp(w, x, y, z)[2]]
    return PairResult(
        fallen,
        "grasp" in sim.termination,
        sim.termination,
        t,
        [float(v) for v in tp],
        [straight, 0.0, turn],
        max_gap,
        max_tilt,
        wall,
        trace,
    )


SINGLE_WALKS = {
    "forward_1m": (1.0, 0.0, 0.0),
    "backward_0.5m": (-0.5, 0.0, 0.0),
    "sideways_0.3m": (0.0, 0.3, 0.0),
    "turn_90deg": (0.0, 0.0, math.pi / 2),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--only", nargs="*", default=None, help="subset of the walks")
    args = parser.parse_args()
    rows = []
    for name, goal in SINGLE_WALKS.items():
        if args.only and name not in args.only:
            continue
        r = walk_single(goal, name=name)
        rows.append(r)
        print(
            f"{name:15s} fallen={r.fallen!s:5s} t={r.time:5.1f}s pos_err={100 * r.position_error:5.1f} cm "
            f"yaw_err={math.degrees(r.yaw_error):5.1f} deg fsr_agree={100 * r.fsr_agreement:3.0f}% "
            f"corrections={r.corrections} "
            f"qp_fallbacks={r.qp_fallbacks} wall={r.wall_time:5.1f}s",
            flush=True,
        )
    if not args.only or "pair" in args.only:
        p = walk_pair()
        print(
            f"{'pair_1.5m_turn90':15s} fallen={p.fallen!s:5s} grasp_broken={p.grasp_broken!s:5s} "
            f"t={p.time:5.1f}s table=({p.table_final[0]:+.3f}, {p.table_final[1]:+.3f}, "
            f"{math.degrees(p.table_final[2]):+.1f} deg) max_weld_gap={1000 * p.max_weld_gap:4.1f} mm "
            f"max_tilt={math.degrees(p.max_table_tilt):4.1f} deg wall={p.wall_time:5.1f}s",
            flush=True,
        )
        rows.append(p)
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{k: v for k, v in r.__dict__.items() if k != "log"} for r in rows], f, indent=2)


if __name__ == "__main__":
    main()
