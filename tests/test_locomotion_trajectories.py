import math

import numpy as np
import pytest

from baseline.errors import TrajectoryError
from baseline.locomotion.trajectories import robot_pelvis_trajectory, straight_trajectory
from envs.geometry import PELVIS_TO_TABLE_CENTRE as D


def test_pair_pelvis_paths_in_each_start_frame():
    times = np.array([0.0, 1.0])
    table = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2]])
    _, r1 = robot_pelvis_trajectory(times, table, 0)
    _, r2 = robot_pelvis_trajectory(times, table, 1)
    assert np.allclose(r1[0], 0.0) and np.allclose(r2[0], 0.0)
    # Robot 1 starts at (-D, 0) facing +x and ends at (1, -D) facing +y (world).
    assert np.allclose(r1[1], [1.0 + D, -D, math.pi / 2])
    # Robot 2 starts at (D, 0) facing -x and ends at (1, D) facing -y: its frame is turned by pi.
    assert np.allclose(r2[1], [-(1.0 - D), -D, math.pi / 2])


def test_straight_trajectory_rates_and_errors():
    times, poses = straight_trajectory((1.0, 0.0, 0.0), speed=0.1)
    assert times[-1] == pytest.approx(10.0)
    assert np.allclose(poses[-1], [1.0, 0.0, 0.0])
    with pytest.raises(TrajectoryError, match="speed"):
        straight_trajectory((1.0, 0.0, 0.0), speed=0.0)
