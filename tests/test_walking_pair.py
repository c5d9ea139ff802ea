"""Walking regression: the pair carries the table 1.5 m, then turns 90 deg (cotransport_v1)."""

import math

import pytest

from benchmarks.walking import walk_pair


@pytest.mark.slow
def test_pair_carries_table_straight_then_turns():
    result = walk_pair(straight=1.5, turn=math.pi / 2)
    assert not result.fallen, f"a robot fell at t = {result.time:.1f} s"
    assert not result.grasp_broken, result.termination
    assert result.termination == ""
    assert result.max_weld_gap < 0.02
    assert abs(result.table_final[0] - 1.5) < 0.1
    assert abs(result.table_final[2] - math.pi / 2) < math.radians(10)
