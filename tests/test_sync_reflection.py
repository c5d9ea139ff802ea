import numpy as np
import pytest

from baseline.perception.errors import PerceptionConfigError
from baseline.perception.transforms import (
    compose2d,
    make_transform,
    pose2d_from_transform,
    rot_z,
    transform_from_pose2d,
)
from baseline.sync.reflection import GraspOffsets, HandPoses, Reflection, ReflectionOptions
from envs import geometry as geo


@pytest.fixture(scope="module")
def hands():
    """Nominal hand poses in the torso frame, from the robot model's kinematics (Pinocchio)."""
    import pinocchio as pin

    from envs.robot import build_pinocchio_model, nominal_posture

    model = build_pinocchio_model()
    data = model.createData()
    q = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], nominal_posture()])
    pin.framesForwardKinematics(model, data, q)

    def pose(name):
        M = data.oMf[model.getFrameId(name)]
        return make_transform(M.rotation.copy(), M.translation.copy())

    return HandPoses(pose("l_grasp"), pose("r_grasp"))


def _grasp(hands, yaw):
    """Object centre ahead of the torso; the table's x axis points from r1 to r2."""
    z = 0.5 * (hands.left[2, 3] + hands.right[2, 3])
    T_ob = make_transform(rot_z(yaw), np.array([geo.PELVIS_TO_TABLE_CENTRE, 0.0, z]))
    return GraspOffsets.from_configuration(hands, T_ob)


def _pair(start=(0.3, -0.2, 0.4)):
    d = geo.PELVIS_TO_TABLE_CENTRE
    p1 = compose2d(start, (-d, 0.0, 0.0))
    p2 = compose2d(start, (d, 0.0, np.pi))
    return p1, p2


def test_nominal_configuration_gives_zero_error(hands):
    g1, g2 = _grasp(hands, 0.0), _grasp(hands, np.pi)
    p1, p2 = _pair()
    for gi, gj, pi, pj in ((g1, g2, p1, p2), (g2, g1, p2, p1)):
        res = Reflection(gi, gj).update(hands, hands, pi, pj)
        np.testing.assert_allclose(res.error, 0.0, atol=1e-12)
        np.testing.assert_allclose(res.error_world, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(res.velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(pose2d_from_transform(res.reflected_pose), pi, atol=1e-12)


def test_displaced_robot_is_sent_back(hands):
    g1, g2 = _grasp(hands, 0.0), _grasp(hands, np.pi)
    p1, p2 = _pair()
    delta = (0.03, -0.02, 0.05)
    p1_moved = compose2d(p1, delta)  # robot 1 odometry off by delta in its own frame
    refl = Reflection(g1, g2, ReflectionOptions(gain=2.0, max_linear_speed=1.0))
    res = refl.update(hands, hands, p1_moved, p2)
    back = compose2d(p1_moved, res.error)
    np.testing.assert_allclose(back, p1, atol=1e-12)
    assert res.velocity.wz == pytest.approx(-2 * delta[2])
    assert np.sign(res.velocity.vx) == -1 and np.sign(res.velocity.vy) == 1


def test_hands_moved_in_the_chest_frame_shift_the_reflection(hands):
    g1, g2 = _grasp(hands, 0.0), _grasp(hands, np.pi)
    p1, p2 = _pair()
    shift = transform_from_pose2d((0.02, 0.0, 0.0))  # robot 2's arms 2 cm further forward
    hands2 = HandPoses(shift @ hands.left, shift @ hands.right)
    res = Reflection(g1, g2).update(hands, hands2, p1, p2)
    # the object is 2 cm closer to robot 1, so robot 1 should step back by 2 cm
    np.testing.assert_allclose(res.error, (-0.02, 0.0, 0.0), atol=1e-12)


def test_options_are_validated():
    with pytest.raises(PerceptionConfigError, match="gain"):
        ReflectionOptions(gain=-1.0)


def test_pair_grasp_offsets_and_the_same_yaw_pitfall(hands):
    from baseline.sync.reflection import pair_grasp_offsets

    g1, g2 = pair_grasp_offsets(hands, hands, geo.PELVIS_TO_TABLE_CENTRE)
    p1, p2 = _pair()
    res = Reflection(g1, g2).update(hands, hands, p1, p2)
    np.testing.assert_allclose(res.error, 0.0, atol=1e-12)
    wrong = _grasp(hands, 0.0)  # robot 2 describing the object with robot 1's yaw
    res = Reflection(g1, wrong).update(hands, hands, p1, p2)
    assert abs(res.error.yaw) == pytest.approx(np.pi)
