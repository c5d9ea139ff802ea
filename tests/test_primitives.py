"""Lattice primitives walked by the pair on cotransport_v1 (``benchmarks.primitives``).

One rotation about the table, one about robot 2, sideways, diagonal, a pivot of robot 2 (out and
back) and a trajectory replaced every second by a spliced copy of itself (what replanning does).
"""

import math

import pytest

from benchmarks.primitives import primitive_trajectory, run_case

CASES = {
    "rotate_object_ccw": (["rotate_object_ccw"] * 2, 0.0),
    "rotate_r2_cw": (["rotate_r2_cw"], 0.0),
    "sideways_left": (["sideways_left"] * 2, 0.0),
    "diagonal_forward_right": (["diagonal_forward_right"] * 2, 0.0),
    "pivot_r2_ccw": (["pivot_r2_ccw", "pivot_r2_cw"], 0.0),
    "forward+replace": (["forward"] * 2, 1.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_pair_executes_primitive(name):
    labels, every = CASES[name]
    r = run_case(name, primitive_trajectory(labels), every, settle=2.0)
    assert not r.fell, f"a robot fell at t = {r.time:.1f} s"
    assert not r.grasp_broken and r.termination == "", r.termination
    assert r.position_error < 0.04, f"table {100 * r.position_error:.1f} cm off"
    assert r.yaw_error < math.radians(4.0), f"table yaw {math.degrees(r.yaw_error):.1f} deg off"
    assert r.max_weld_gap < 0.01
    assert r.max_tilt < math.radians(6.0)


def test_footsteps_follow_an_out_and_back_trajectory():
    import numpy as np

    from baseline.locomotion.footsteps import FootstepPlanner

    times = np.linspace(0.0, 4.0, 41)
    y = 0.1 * np.sin(np.pi * times / 4.0)  # sideways and back: the end equals the start
    poses = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)])
    plan = FootstepPlanner().plan(times, poses)
    assert len(plan.steps) >= 8
    assert max(fp.y for fp in plan.steps) > 0.1


def test_replacing_the_trajectory_by_a_spliced_copy_keeps_the_footprints():
    import numpy as np

    from baseline.locomotion.walking import WalkingController
    from benchmarks.walking import EnvRobots

    sim = EnvRobots(1)
    obs = sim.reset()
    ctrl = WalkingController()
    ctrl.reset(obs["r1"])
    times = np.linspace(0.0, 6.0, 61)
    poses = np.column_stack([0.05 * times, 0.02 * times, 0.03 * times])
    ctrl.set_trajectory(times, poses)
    before = ctrl.plan.footprints
    while ctrl.time < 2.0 - 1e-9:
        obs = sim.step({"r1": ctrl.step(obs["r1"]).action})
    i = int(np.searchsorted(times, ctrl.time - 1e-9))
    ctrl.set_trajectory(times[i:] - times[i], poses[i:])
    after = ctrl.plan.footprints
    assert len(after) == len(before)
    worst = max(float(np.max(np.abs(a.pose - b.pose))) for a, b in zip(after, before, strict=True))
    assert worst < 0.005, f"footprints moved by {1000 * worst:.1f} mm"
