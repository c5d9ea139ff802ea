"""Every motion primitive of the planner's lattice, executed by the pair carrying the table.

For each primitive label, a short path of that primitive (repeated; pivots and other relative-angle
changes go out and back within the joint limits) is timed by the planner's own
``baseline.planning.trajectory.time_path`` from the nominal start, and walked on ``cotransport_v1``
(cameras off) by one ``WalkingController`` per robot, fed like ``ScriptedPolicy._follow``: each
robot's pelvis path in its odometry frame (map = robot 1's start frame, robot 2 at the nominal
pose), plus the commanded table path. The ``replace`` cases hand the controllers a spliced copy of
the trajectory every second (what replanning does). Ground truth (fall, grasp, table pose, weld
gap, tilt) is read only for the metrics.

    python -m benchmarks.primitives --json runs/primitives.json [--only forward rotate_r2_ccw]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from baseline.locomotion.robot_model import with_hand_loads
from baseline.locomotion.walking import WalkingController, WalkingOptions
from baseline.planning import FootprintOptions, LatticeOptions, build_primitive_table
from baseline.planning.trajectory import DiscreteState, Trajectory, time_path
from benchmarks.walking import EnvRobots, _quat_rp
from envs.se2 import wrap_angle

REVERSE = {
    "pivot_object_ccw": "pivot_object_cw",
    "pivot_object_cw": "pivot_object_ccw",
    "pivot_r2_ccw": "pivot_r2_cw",
    "pivot_r2_cw": "pivot_r2_ccw",
    "c_turn_ccw": "c_turn_cw",
    "c_turn_cw": "c_turn_ccw",
    "s_turn_ccw": "s_turn_cw",
    "s_turn_cw": "s_turn_ccw",
}
"""Primitives that change a relative angle: executed out and back (the joint limits allow one step)."""


@dataclass
class PrimitiveResult:
    """Outcome of one primitive run (ground truth, for metrics).

    Attributes:
        name: case name (label, ``rigid:`` prefix for the rigid lattice, ``+replace`` suffix).
        sequence: the primitive labels executed.
        duration: planned duration [s].
        fell: a robot fell.
        grasp_broken: a hand weld broke (the env's termination).
        time: simulated time at the end [s].
        position_error: final table-centre position error against the plan [m].
        yaw_error: final table yaw error [rad].
        max_weld_gap: largest hand weld gap [m].
        max_tilt: largest table tilt [rad].
        wall_time: wall-clock time of the run [s].
        max_yaw_deviation: largest table yaw error against the plan along the way, the
            controllers' start delay (``footsteps.initial_wait``) allowed for [rad].
        termination: the env's termination cause ("" if none).
    """

    name: str
    sequence: list[str]
    duration: float
    fell: bool
    grasp_broken: bool
    time: float
    position_error: float
    yaw_error: float
    max_weld_gap: float
    max_tilt: float
    wall_time: float
    max_yaw_deviation: float = 0.0
    termination: str = ""


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``envs.se2.compose`` with the yaw left unwrapped (a path's heading accumulates)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def _inverse(a: np.ndarray) -> np.ndarray:
    """``envs.se2.inverse`` with the yaw left unwrapped."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]])


def primitive_trajectory(labels: list[str], lattice: LatticeOptions | None = None) -> Trajectory:
    """A lattice path of the given primitive labels from the nominal start, timed by the planner.

    Robot 1's pelvis starts at the origin facing +x with both relative angles zero.

    Raises:
        KeyError: if a label has no primitive at the state it is applied to.
    """
    lattice = lattice if lattice is not None else LatticeOptions()
    table = build_primitive_table(lattice, FootprintOptions())
    res = lattice.resolution
    state = DiscreteState(0, 0, 0, 0, 0)
    states, prims = [state], []
    for label in labels:
        combo = table.combo(state.heading, lattice.joint_combo(state.rel_ob, state.rel_r2))
        found = [
            p
            for p in range(int(table.comb_ptr[combo]), int(table.comb_ptr[combo + 1]))
            if table.labels[table.label[p]] == label
        ]
        if not found:
            raise KeyError(f"no primitive {label!r} at {state}")
        p = found[0]
        a, b = lattice.joint_pair(int(table.nab[p]))
        state = DiscreteState(
            state.col + int(table.di[p]), state.row + int(table.dj[p]), int(table.nk[p]), a, b
        )
        states.append(state)
        prims.append(p)
    return time_path(states, prims, table, (-0.5 * res, -0.5 * res))


def sequence_for(label: str, repeats: int = 3) -> list[str]:
    """The primitive sequence run for a label: repeated, or out and back for relative-angle changes."""
    if label in REVERSE:
        return [label, REVERSE[label]]
    return [label] * repeats


def run_case(
    name: str,
    traj: Trajectory,
    replace_every: float = 0.0,
    options: WalkingOptions | None = None,
    table_mass: float = 0.4,
    settle: float = 3.0,
    table_hands: bool = False,
) -> PrimitiveResult:  # long: one measurement, top to bottom
    """Walk one trajectory with the pair; optionally hand over a spliced copy every ``replace_every`` s."""
    sim = EnvRobots(2, table_mass=table_mass)
    obs = sim.reset()
    from envs import geometry as geo
    from envs.robot import build_pinocchio_model

    model = with_hand_loads(build_pinocchio_model(), table_mass / 4.0)
    agents = ("r1", "r2")
    ctrls = {a: WalkingController(model=model, options=options) for a in agents}
    start = {"r1": np.zeros(3), "r2": np.array([2 * geo.PELVIS_TO_TABLE_CENTRE, 0.0, math.pi])}
    for a in agents:
        ctrls[a].reset(obs[a])
    table_id = sim.model.body("table").id

    def table_pose() -> np.ndarray:
        w, x, y, z = sim.data.xquat[table_id]
        return np.array([*sim.data.xpos[table_id][:2], _quat_rp(w, x, y, z)[2]])

    # World pose of the map frame, from the table at the start (metrics only).
    world_from_map = _compose(table_pose(), _inverse(traj.table[0]))

    def follow(already: float) -> None:
        keep = traj.times >= already - 1e-9
        t = traj.times[keep] - traj.times[keep][0]
        for a, poses in (("r1", traj.robot1), ("r2", traj.robot2)):
            est = ctrls[a].last_estimate.torso_planar
            fused = _compose(start[a], est)  # dead reckoning from the nominal start
            to_odom = _compose(est, _inverse(fused))
            local = np.array([_compose(to_odom, p) for p in poses[keep]])
            tab = np.array([_compose(to_odom, p) for p in traj.table[keep]])
            ctrls[a].set_trajectory(t, local, table=tab if table_hands else None)

    follow(0.0)
    plan_start = 0.0
    next_replace = replace_every if replace_every > 0 else math.inf
    t_end = max(c.timeline.end_time for c in ctrls.values()) + settle
    max_gap = max_tilt = max_dev = 0.0
    delay = ctrls["r1"].options.footsteps.initial_wait if ctrls["r1"].options.delay_start else 0.0
    plan_yaw = np.unwrap(traj.table[:, 2])
    fell = False
    wall = time.perf_counter()
    t = 0.0
    while t < t_end and sim.env.agents:
        if t >= next_replace and t - plan_start < traj.duration:
            elapsed = t - plan_start
            i = int(np.clip(np.searchsorted(traj.times, elapsed), 0, len(traj.times) - 1))
            already = float(traj.times[i])
            plan_start = t - already
            follow(already)
            next_replace += replace_every
        actions = {a: ctrls[a].step(obs[a]).action for a in agents}
        obs = sim.step(actions)
        t = ctrls["r1"].time
        gaps = sim.weld_gaps()
        if gaps.size:
            max_gap = max(max_gap, float(gaps.max()))
        zaxis = sim.data.xmat[table_id].reshape(3, 3)[:, 2]
        max_tilt = max(max_tilt, float(math.acos(min(1.0, zaxis[2]))))
        planned = world_from_map[2] + np.interp(t - delay, traj.times, plan_yaw)
        max_dev = max(max_dev, abs(wrap_angle(float(table_pose()[2] - planned))))
        if sim.fallen(0) or sim.fallen(1):
            fell = True
            break
    wall = time.perf_counter() - wall
    want = _compose(world_from_map, traj.table[-1])
    got = table_pose()
    return PrimitiveResult(
        name=name,
        sequence=list(traj.primitives),
        duration=traj.duration,
        fell=fell,
        grasp_broken="grasp" in sim.termination,
        termination=sim.termination,
        time=t,
        position_error=float(np.hypot(*(got[:2] - want[:2]))),
        yaw_error=abs(wrap_angle(float(got[2] - want[2]))),
        max_weld_gap=max_gap,
        max_tilt=max_tilt,
        wall_time=wall,
        max_yaw_deviation=max_dev,
    )


def cases(only: list[str] | None = None) -> list[tuple[str, Trajectory, float]]:
    """``(name, trajectory, replace_every)`` of every benchmark case."""
    out = []
    full = LatticeOptions()
    rigid = LatticeOptions(joint_limit_steps=0, pivots=False)
    full_labels = build_primitive_table(full, FootprintOptions()).labels
    rigid_labels = build_primitive_table(rigid, FootprintOptions()).labels
    for label in full_labels:
        out.append((label, primitive_trajectory(sequence_for(label), full), 0.0))
    for label in rigid_labels:
        if label.startswith(("rotate_object", "rotate_r2")):  # the others equal the full set's
            out.append(("rigid:" + label, primitive_trajectory(sequence_for(label), rigid), 0.0))
    mixed = ["forward", "rotate_object_ccw", "diagonal_forward_left", "sideways_right", "pivot_r2_ccw",
             "pivot_r2_cw", "s_turn_cw", "s_turn_ccw", "forward"]  # fmt: skip
    out.append(("mixed", primitive_trajectory(mixed, full), 0.0))
    out.append(("mixed+replace", primitive_trajectory(mixed, full), 1.0))
    out.append(("forward+replace", primitive_trajectory(["forward"] * 4, full), 1.0))
    out.append(("rotate_object_ccw+replace", primitive_trajectory(["rotate_object_ccw"] * 3, full), 1.0))
    if only:
        out = [c for c in out if c[0] in only]
    return out


def format_row(r: PrimitiveResult) -> str:
    """One printed table row."""
    return (
        f"{r.name:28s} T={r.duration:5.1f}s fell={r.fell!s:5s} grasp_broken={r.grasp_broken!s:5s} "
        f"t={r.time:5.1f}s pos_err={100 * r.position_error:5.1f} cm "
        f"yaw_err={math.degrees(r.yaw_error):5.1f} deg max_gap={1000 * r.max_weld_gap:5.1f} mm "
        f"max_tilt={math.degrees(r.max_tilt):4.1f} deg yaw_dev={math.degrees(r.max_yaw_deviation):4.1f} deg "
        f"wall={r.wall_time:5.1f}s {r.termination}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the results to this JSON file")
    parser.add_argument("--only", nargs="*", default=None, help="subset of the case names")
    parser.add_argument(
        "--table-hands",
        action="store_true",
        help="hands turn with the commanded table (set_trajectory(table=...))",
    )
    args = parser.parse_args()
    rows = []
    for name, traj, every in cases(args.only):
        r = run_case(name, traj, every, table_hands=args.table_hands)
        rows.append(r)
        print(format_row(r), flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump([asdict(x) for x in rows], f, indent=2)
    ok = sum(not (r.fell or r.termination) for r in rows)
    print(f"{ok}/{len(rows)} cases without a fall, a broken grasp or another termination")


if __name__ == "__main__":
    main()
