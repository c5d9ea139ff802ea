"""Lattice primitives walked by the pair on cotransport_v0 (``benchmarks.primitives``).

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
