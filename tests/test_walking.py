"""Walking regression: the single-Nao must-show walks in full-dynamics MuJoCo through cotransport_v0."""

import math

import pytest

from benchmarks.walking import SINGLE_WALKS, walk_single


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SINGLE_WALKS))
def test_single_nao_walks_to_goal(name):
    goal = SINGLE_WALKS[name]
    result = walk_single(goal, name=name)
    assert not result.fallen, f"{name}: fell at t = {result.time:.2f} s"
    assert result.qp_fallbacks == 0
    assert result.position_error < 0.03, f"{name}: final position error {result.position_error:.3f} m"
    assert result.yaw_error < math.radians(5.0), f"{name}: final yaw error {result.yaw_error:.3f} rad"
