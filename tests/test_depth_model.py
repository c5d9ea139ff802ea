"""The depth sensor model: range, quadratic noise on returns only, dropout at edges."""

import numpy as np

from envs.depth_model import NO_RETURN, observed_depth


def test_noise_scales_with_the_depth_squared_on_returns():
    depth = np.array([[1.0, 2.0, 3.0]], np.float32)
    noise = np.full(depth.shape, 0.01, np.float32)
    out = observed_depth(depth, (0.3, 4.0), noise)
    assert np.allclose(out, depth + 0.01 * depth**2)


def test_beyond_the_range_reads_no_return_whatever_the_noise():
    depth = np.array([[359.0, 5.0, 0.1, np.nan]], np.float32)
    noise = np.array([[-0.00277, -0.04, 2.0, 0.0]], np.float32)  # would land 359 m -> 0.3-4 m
    assert 0.3 < 359.0 + noise[0, 0] * 359.0**2 < 4.0
    out = observed_depth(depth, (0.3, 4.0), noise)
    assert (out == NO_RETURN).all()


def test_noise_that_leaves_the_range_drops_the_return():
    depth = np.array([[3.9]], np.float32)
    out = observed_depth(depth, (0.3, 4.0), np.array([[0.01]], np.float32))  # 3.9 + 0.15
    assert out[0, 0] == NO_RETURN


def test_dropout_removes_returns_at_edges_only():
    depth = np.full((4, 6), 2.0, np.float32)
    depth[:, 3:] = 3.0  # a jump between columns 2 and 3
    out = observed_depth(depth, (0.3, 4.0), dropout=np.ones(depth.shape, bool))
    assert (out[:, [2, 3]] == NO_RETURN).all()
    assert np.array_equal(out[:, [0, 1, 4, 5]], depth[:, [0, 1, 4, 5]])
