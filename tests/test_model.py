"""The generated Nao model: data fidelity and MuJoCo/Pinocchio agreement."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from envs import robot

SITES = robot.SITE_NAMES


@pytest.fixture(scope="module")
def models():
    mj = mujoco.MjModel.from_xml_string(robot.standalone_robot_mjcf())
    return mj, mujoco.MjData(mj), robot.build_pinocchio_model()


def random_configs(n, seed=0):
    rng = np.random.default_rng(seed)
    lower, upper = robot.joint_limits()
    for _ in range(n):
        pos = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        yield pos, quat, rng.uniform(lower, upper)


def set_both(mj, md, pm, pos, quat_wxyz, joints):
    md.qpos[:3] = pos
    md.qpos[3:7] = quat_wxyz
    md.qpos[7:] = joints
    mujoco.mj_kinematics(mj, md)
    mujoco.mj_comPos(mj, md)
    q = np.concatenate([pos, quat_wxyz[[1, 2, 3, 0]], joints])
    return q


def test_total_mass_is_5p3_kg_within_1_percent(models):
    mj, _, pm = models
    assert abs(mj.body_mass.sum() - 5.3) / 5.3 < 0.01
    assert abs(pin.computeTotalMass(pm) - mj.body_mass.sum()) < 1e-12


def test_25_actuated_dof_and_coupled_hip(models):
    mj, _, pm = models
    assert mj.nu == 25
    assert len(robot.ACTUATED_JOINT_NAMES) == 25
    assert mj.njnt == 27  # free joint + 26 hinges
    assert pm.nv == 6 + 26
    eq = mj.equality("hip_yaw_pitch_coupling")
    assert mj.eq_type[eq.id] == mujoco.mjtEq.mjEQ_JOINT
    actuated = {mj.joint(mj.actuator_trnid[a, 0]).name for a in range(mj.nu)}
    assert robot.COUPLED_JOINT not in actuated


def test_joint_limits_equal_the_data(models):
    mj, _, pm = models
    data = {j["name"]: j for j in robot.load_description()["joints"]}
    for name in robot.JOINT_NAMES:
        lo, hi = mj.joint(name).range
        assert lo == pytest.approx(data[name]["lower"], abs=1e-9)
        assert hi == pytest.approx(data[name]["upper"], abs=1e-9)
        jid = pm.getJointId(name)
        idx = pm.joints[jid].idx_q
        assert pm.lowerPositionLimit[idx] == pytest.approx(data[name]["lower"], abs=1e-9)
        assert pm.upperPositionLimit[idx] == pytest.approx(data[name]["upper"], abs=1e-9)


def test_servo_torque_limits_scale_the_efforts(models):
    mj, _, _ = models
    opts = robot.NaoModelOptions()
    data = {j["name"]: j for j in robot.load_description()["joints"]}
    for a in range(mj.nu):
        name = mj.actuator(a).name
        assert mj.actuator_forcerange[a, 1] == pytest.approx(opts.force_scale * data[name]["effort"])


def test_joint_order_is_the_same_in_pinocchio(models):
    _, _, pm = models
    names = [pm.names[i] for i in range(2, pm.njoints)]
    assert tuple(names) == robot.JOINT_NAMES


def test_site_kinematics_and_com_agree_with_pinocchio(models):
    mj, md, pm = models
    pd = pm.createData()
    frame_ids = {s: pm.getFrameId(s) for s in SITES}
    worst = worst_com = 0.0
    for pos, quat, joints in random_configs(100):
        q = set_both(mj, md, pm, pos, quat, joints)
        pin.forwardKinematics(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        for s in SITES:
            worst = max(worst, np.abs(pd.oMf[frame_ids[s]].translation - md.site(s).xpos).max())
            R = md.site(s).xmat.reshape(3, 3)
            assert np.allclose(pd.oMf[frame_ids[s]].rotation, R, atol=1e-9)
        com = pin.centerOfMass(pm, pd, q)
        worst_com = max(worst_com, np.abs(com - md.subtree_com[1]).max())
    assert worst < 1e-9
    assert worst_com < 1e-9


def test_pinocchio_frame_jacobians_match_mujoco_finite_differences(models):
    mj, md, pm = models
    pd = pm.createData()
    eps = 1e-6
    for pos, quat, joints in random_configs(3, seed=1):
        q = set_both(mj, md, pm, pos, quat, joints)
        pin.computeJointJacobians(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        for s in ("l_sole", "r_grasp", "head_camera"):
            J = pin.getFrameJacobian(pm, pd, pm.getFrameId(s), pin.LOCAL_WORLD_ALIGNED)[:3]
            fd = np.zeros_like(J)
            for k in range(pm.nv):
                for sign in (1, -1):
                    v = np.zeros(pm.nv)
                    v[k] = sign * eps
                    qk = pin.integrate(pm, q, v)
                    set_both(mj, md, pm, qk[:3], qk[[6, 3, 4, 5]], qk[7:])
                    fd[:, k] += sign * md.site(s).xpos / (2 * eps)
            assert np.abs(J - fd).max() < 1e-6, s


def test_nominal_posture_puts_hands_on_the_grasp_line(models):
    from envs import geometry as geo

    mj, md, pm = models
    q = robot.nominal_posture()
    set_both(mj, md, pm, np.zeros(3), np.array([1.0, 0, 0, 0]), q)
    for side, sign in (("l", 1), ("r", -1)):
        p = md.site(f"{side}_grasp").xpos
        assert p[0] == pytest.approx(geo.PIVOT_AHEAD_OF_PELVIS, abs=1e-6)
        assert p[1] == pytest.approx(sign * geo.HAND_HALF_SPACING, abs=1e-6)
    lower, upper = robot.joint_limits()
    assert np.all(q >= lower) and np.all(q <= upper)
    com_height = md.subtree_com[1][2] - md.site("l_sole").xpos[2]
    assert 0.24 < com_height < 0.28


def test_bad_model_option_is_named():
    with pytest.raises(ValueError, match="leg_kp"):
        robot.NaoModelOptions(leg_kp=-1.0)
