"""The SE(2) algebra: group laws, angle wrapping, and the row and float variants agreeing."""

import math

import numpy as np
import pytest

from envs.se2 import (
    compose,
    compose_floats,
    compose_rows,
    inverse,
    inverse_floats,
    relative,
    wrap_angle,
    wrap_angles,
)

POSES = np.random.default_rng(0).uniform([-3, -3, -4], [3, 3, 4], (20, 3))


def test_wrap_angle_lands_in_minus_pi_to_pi_and_keeps_the_angle():
    a = np.linspace(-20.0, 20.0, 401)
    w = wrap_angles(a)
    assert w.min() >= -math.pi and w.max() < math.pi
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert isinstance(wrap_angle(7.0), float) and wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)  # the half-open range
    assert wrap_angles(1.0).shape == ()  # an array even for a scalar


@pytest.mark.parametrize("k", range(5))
def test_composition_is_a_group_action(k):
    a, b, c = POSES[3 * k], POSES[3 * k + 1], POSES[3 * k + 2]
    identity = compose(a, inverse(a))
    np.testing.assert_allclose(identity, [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(compose(compose(a, b), c), compose(a, compose(b, c)), atol=1e-12)
    expected = np.array([b[0], b[1], wrap_angle(b[2])])
    np.testing.assert_allclose(compose(a, relative(a, b)), expected, atol=1e-12)


def test_a_point_moves_as_the_pose_says():
    # (1, 0) in a frame at (2, 1) turned by 90 degrees is (2, 2) in the world.
    np.testing.assert_allclose(compose(np.array([2.0, 1.0, math.pi / 2]), np.array([1.0, 0.0, 0.0])),
                               [2.0, 2.0, math.pi / 2], atol=1e-12)  # fmt: skip


def test_rows_and_floats_agree_with_the_array_forms():
    a, b = POSES[:10], POSES[10:]
    rows = compose_rows(a, b)
    for i in range(10):
        np.testing.assert_allclose(rows[i], compose(a[i], b[i]), atol=1e-12)
        assert compose_floats(tuple(a[i]), tuple(b[i])) == tuple(compose(a[i], b[i]))
        assert inverse_floats(*a[i]) == tuple(inverse(a[i]))


def test_difference_wraps_the_yaw_difference():
    from envs.se2 import difference

    a, b = np.array([1.0, 2.0, 3.0]), np.array([1.5, 1.0, -3.0])
    d = difference(a, b)
    np.testing.assert_allclose(d, [0.5, -1.0, 2 * np.pi - 6.0], atol=1e-12)  # the short way round
    np.testing.assert_allclose(a + d, [1.5, 1.0, 3.0 + 2 * np.pi - 6.0], atol=1e-12)
