"""Task Jacobians of the whole-body QP against finite differences, and strict priority on the Nao."""

import numpy as np
import pinocchio as pin
import pytest

from baseline.control.cascade import CascadeStatus
from baseline.control.tasks import ComTask, CouplingTask, FrameTask, Kinematics, pose_error
from baseline.control.wbc import WbcReference, WholeBodyController
from envs.robot import build_pinocchio_model, joint_velocity_limits, nominal_posture

EPS = 1e-6


@pytest.fixture(scope="module")
def model():
    return build_pinocchio_model()


def _config(model, seed=0):
    rng = np.random.default_rng(seed)
    q = pin.neutral(model)
    q[:3] = rng.normal(scale=0.1, size=3)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.normal(scale=0.2, size=3))).coeffs()
    q[7:] = nominal_posture() + rng.normal(scale=0.1, size=model.nq - 7)
    return q


def _fd_columns(model, q, fn):
    """Finite-difference derivative of fn(q) along each velocity direction (central)."""
    cols = []
    for i in range(model.nv):
        dv = np.zeros(model.nv)
        dv[i] = EPS
        cols.append((fn(pin.integrate(model, q, dv)) - fn(pin.integrate(model, q, -dv))) / (2 * EPS))
    return np.array(cols).T


@pytest.mark.parametrize("frame", ["l_sole", "r_sole", "l_grasp", "r_grasp", "torso_site"])
def test_frame_task_jacobian_matches_finite_differences(model, frame):
    kin = Kinematics(model)
    q = _config(model, 1)
    kin.update(q)
    ref = kin.pose(frame).copy()
    J = FrameTask(frame).compute(kin, ref).J

    def twist(qq):
        k = Kinematics(model)
        k.update(qq)
        # World-aligned displacement from the reference pose: (p - p_ref, log3(R R_ref^T)).
        return -pose_error(k.pose(frame), ref)

    assert np.allclose(J, _fd_columns(model, q, twist), atol=1e-6)


def test_com_task_jacobian_matches_finite_differences(model):
    kin = Kinematics(model)
    q = _config(model, 2)
    kin.update(q)
    J = ComTask().compute(kin, kin.com).J

    def com(qq):
        k = Kinematics(model)
        k.update(qq)
        return k.com.copy()

    assert np.allclose(J, _fd_columns(model, q, com), atol=1e-6)


def test_coupling_and_chest_rows(model):
    kin = Kinematics(model)
    q = _config(model, 3)
    kin.update(q)
    rows = CouplingTask().compute(kin)

    def diff(qq):
        return np.array([qq[7 + 2] - qq[7 + 8]])

    assert np.allclose(rows.J, _fd_columns(model, q, diff), atol=1e-8)
    chest = FrameTask("torso_site", rows=(0, 1, 5)).compute(kin, kin.pose("torso_site")).J
    assert np.allclose(chest, kin.frame_jacobian("torso_site")[[0, 1, 5]])


def _reference(kin, q):
    kin.update(q)
    pose = {n: kin.pose(n).copy() for n in ("l_sole", "r_sole", "l_grasp", "r_grasp")}
    lh = pose["l_grasp"].copy()
    lh.translation = lh.translation + np.array([0.05, 0.1, 0.05])  # unreachable with the CoM fixed
    return WbcReference(
        com=kin.com + np.array([0.01, 0.02, 0.0]),
        com_vel=np.zeros(3),
        left_sole=pose["l_sole"],
        right_sole=pose["r_sole"],
        left_sole_twist=np.zeros(6),
        right_sole_twist=np.zeros(6),
        torso_rotation=pin.rpy.rpyToMatrix(0.0, 0.3, 0.0),
        left_hand=lh,
        right_hand=pose["r_grasp"],
        hand_twist=np.zeros(6),
        chest_velocity=np.array([0.2, -0.1, 0.3]),
        posture=nominal_posture(),
    )


def test_nao_level1_exact_and_level2_strictly_lower(model):
    wbc = WholeBodyController(model, joint_velocity_limits())
    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    ref = _reference(wbc.kin, q)
    full = wbc.step(q, ref)
    assert full.qp.status is CascadeStatus.SOLVED
    assert full.qp.level1_error < 1e-8
    # The same tick with level 2 emptied gives the same level-1 velocities: strict priority.
    level1, _ = wbc.levels(q, ref)
    only = WholeBodyController(model, joint_velocity_limits())
    bounds = only.damper.discrete_bounds(q[7:], only.options.dt)
    a = only._active
    lo = np.r_[np.full(6, -np.inf), bounds.lower][a]
    hi = np.r_[np.full(6, np.inf), bounds.upper][a]
    J1 = level1.J[:, a]
    alone = only.qp.solve(J1, level1.v, np.zeros((1, a.size)), np.zeros(1), lo, hi)
    assert np.max(np.abs(J1 @ full.qdot[a] - J1 @ alone.qdot)) < 1e-8


def test_closed_form_equals_proxsuite_on_the_nao(model):
    from dataclasses import replace

    from baseline.control.cascade import CascadeOptions
    from baseline.control.wbc import WbcOptions

    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    plain = WholeBodyController(
        model, joint_velocity_limits(), replace(WbcOptions(), cascade=CascadeOptions(closed_form=False))
    )
    ref = _reference(plain.kin, q)
    fast = WholeBodyController(model, joint_velocity_limits())  # the default: closed form
    a, b = plain.step(q, ref), fast.step(q, ref)
    assert b.qp.iterations[0] == 0  # level 1 in closed form; level 2 needs proxsuite (a bound binds)
    assert np.allclose(a.qdot, b.qdot, atol=1e-5)
    assert b.qp.level1_error < 1e-8


def test_fast_levels_equal_the_task_classes(model):
    from baseline.control.tasks import PostureTask, stack

    wbc = WholeBodyController(model, joint_velocity_limits())
    q = _config(model, 4)
    ref = _reference(wbc.kin, q)
    level1, level2 = wbc.levels(q, ref)
    kin = Kinematics(model)
    kin.update(q)
    o = wbc.options
    assert np.allclose(kin.com, pin.centerOfMass(model, model.createData(), q))
    com = ComTask(o.com_gain).compute(kin, ref.com, ref.com_vel)
    lf = FrameTask("l_sole", o.foot_gain).compute(kin, ref.left_sole, ref.left_sole_twist)
    rf = FrameTask("r_sole", o.foot_gain).compute(kin, ref.right_sole, ref.right_sole_twist)
    cp = CouplingTask().compute(kin)
    l1 = stack([(com, 1.0), (lf, 1.0), (rf, 1.0), (cp, 1.0)])
    assert np.allclose(level1.J, l1.J) and np.allclose(level1.v, l1.v)
    w = np.array([o.hand_weight] * 3 + [o.hand_orientation_weight] * 3)
    lh = FrameTask("l_grasp", o.hand_gain).compute(kin, ref.left_hand, ref.hand_twist)
    rh = FrameTask("r_grasp", o.hand_gain).compute(kin, ref.right_hand, ref.hand_twist)
    torso = FrameTask("torso_site", o.torso_gain, rows=(3, 4, 5)).compute(
        kin, pin.SE3(ref.torso_rotation, np.zeros(3))
    )
    chest = FrameTask("torso_site", 0.0, rows=(0, 1, 5)).compute(kin, kin.pose("torso_site"))
    mask = ~wbc._arm_mask
    posture = PostureTask(o.posture_gain).compute(kin, ref.posture, mask)
    J2 = np.vstack([w[:, None] * lh.J, w[:, None] * rh.J, o.torso_weight * torso.J,
                    o.chest_weight * chest.J, o.posture_weight * posture.J])  # fmt: skip
    v2 = np.concatenate([w * lh.v, w * rh.v, o.torso_weight * torso.v,
                         o.chest_weight * ref.chest_velocity, o.posture_weight * posture.v])  # fmt: skip
    assert np.allclose(level2.J, J2) and np.allclose(level2.v, v2)


def test_eq17_keeps_nao_joints_rho_s_inside_limits_on_driven_trajectory(model):
    wbc = WholeBodyController(model, joint_velocity_limits())
    rho_s = wbc.options.damper.rho_s
    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    ref = _reference(wbc.kin, q)
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    reached = np.zeros(model.nv - 6, dtype=bool)
    for k in range(300):
        # Hands, CoM and feet driven far and fast: many joints run into their limits.
        phase = 0.02 * k
        lh = ref.left_hand.copy()
        lh.translation = lh.translation + 0.4 * np.array([np.sin(phase), np.cos(phase), 0.5])
        rh = ref.right_hand.copy()
        rh.translation = rh.translation + 0.4 * np.array([-np.cos(phase), -np.sin(phase), -0.5])
        lf = ref.left_sole.copy()
        lf.translation = lf.translation + np.array([0.0, 0.0, 0.2 * abs(np.sin(phase))])
        from dataclasses import replace

        driven = replace(ref, left_hand=lh, right_hand=rh, left_sole=lf,
                         com=ref.com + np.array([0.1 * np.sin(phase), 0.0, -0.1]))  # fmt: skip
        q = wbc.step(q, driven).q
        joints = q[7:]
        assert np.all(joints >= lo + rho_s - 1e-9), np.flatnonzero(joints < lo + rho_s - 1e-9)
        assert np.all(joints <= hi - rho_s + 1e-9), np.flatnonzero(joints > hi - rho_s + 1e-9)
        reached |= (joints - lo < 2 * rho_s) | (hi - joints < 2 * rho_s)
    assert reached.sum() >= 3  # the drive did push joints against their margins


def test_chest_sync_velocity_acts_only_in_level2(model):
    from dataclasses import replace

    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    a = WholeBodyController(model, joint_velocity_limits())
    b = WholeBodyController(model, joint_velocity_limits())
    ref = _reference(a.kin, q)
    still = a.step(q, replace(ref, chest_velocity=np.zeros(3)))
    moved = b.step(q, replace(ref, chest_velocity=np.array([0.05, 0.03, 0.2])))
    level1, _ = a.levels(q, ref)
    assert np.allclose(level1.J @ still.qdot, level1.J @ moved.qdot, atol=1e-8)
    assert np.linalg.norm(moved.qdot - still.qdot) > 1e-4


@pytest.mark.parametrize("angle", [0.0, 1e-8, 0.5, 3.0, np.pi - 1e-6, np.pi])
def test_numba_log3_matches_pinocchio(angle):
    from baseline.control._kernels import log3

    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    R = pin.exp3(axis * angle)
    assert np.allclose(log3(R), pin.log3(R), atol=1e-6)


@pytest.mark.parametrize("seed", [0, 5])
def test_kernel_frame_jacobians_equal_pinocchio(model, seed):
    from baseline.control._kernels import frame_jacobian

    kin = Kinematics(model)
    names = ("l_sole", "r_sole", "l_grasp", "r_grasp", "torso_site")
    views = {n: kin.frame_views(n) for n in names}
    for k in range(2):  # the views follow every update
        q = _config(model, seed + k)
        kin.update(q)
        assert np.allclose(kin.com_view, pin.centerOfMass(model, model.createData(), q), atol=1e-12)
        assert np.allclose(kin.com_jacobian_view, pin.jacobianCenterOfMass(model, model.createData(), q))
        for n in names:
            p, R = views[n]
            assert np.array_equal(p, kin.pose(n).translation) and np.array_equal(R, kin.pose(n).rotation)
            J = frame_jacobian(kin.joint_jacobians, p, kin.frame_support(n))
            assert np.allclose(J, kin.frame_jacobian(n), atol=1e-12)


def _reference_step(model, wbc, q, ref, hand_task=True):
    """The tick written with the task classes' rows, NumPy and proxsuite on both levels."""
    from dataclasses import replace

    from baseline.control.cascade import TwoLevelQP

    if not hand_task:
        ref = replace(ref, left_hand=None, right_hand=None)
    level1, level2 = wbc.levels(q, ref)
    o = wbc.options
    bounds = wbc.damper.discrete_bounds(q[7:], o.dt)
    lower = np.r_[np.full(6, -np.inf), bounds.lower]
    upper = np.r_[np.full(6, np.inf), bounds.upper]
    a, p = wbc._active, wbc._passive
    res = TwoLevelQP(a.size, replace(o.cascade, closed_form=False)).solve(
        level1.J[:, a], level1.v.copy(), level2.J[:, a], level2.v.copy(), lower[a], upper[a]
    )
    qdot = np.zeros(model.nv)
    qdot[a] = res.qdot
    qdot[p] = np.clip(o.posture_gain * (ref.posture[p - 6] - q[p + 1]), lower[p], upper[p])
    return pin.integrate(model, q, qdot * o.dt), qdot, res, lower[a], upper[a]


@pytest.mark.parametrize("hand_task", [True, False])
def test_step_equals_the_numpy_proxsuite_reference(model, hand_task):
    wbc = WholeBodyController(model, joint_velocity_limits())
    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    ref = _reference(wbc.kin, q)
    # Reachable targets: no bound binds, the default solves both levels in closed form.
    lh = wbc.kin.pose("l_grasp").copy()
    lh.translation = lh.translation + np.array([0.0, 0.0, 0.01])
    from dataclasses import replace

    ref = replace(
        ref,
        com=wbc.kin.com + np.array([0.002, -0.001, 0.0]),
        left_hand=lh,
        torso_rotation=pin.rpy.rpyToMatrix(0.0, 0.02, 0.0),
        chest_velocity=np.array([0.02, -0.01, 0.03]),
    )
    for _ in range(5):
        res = wbc.step(q, ref, hand_task=hand_task)
        q_ref, qdot_ref, qp_ref, lower, upper = _reference_step(model, wbc, q, ref, hand_task)
        assert res.qp.status is qp_ref.status is CascadeStatus.SOLVED
        assert res.qp.iterations == (0, 0)
        assert np.allclose(res.qdot, qdot_ref, atol=1e-5)
        assert np.allclose(res.q, q_ref, atol=1e-7)
        a, p = wbc._active, wbc._passive
        # The kernel's Eq. 17 bounds are limits.discrete_bounds; the passive joints follow the posture.
        assert np.array_equal(wbc._act[4], lower) and np.array_equal(wbc._act[5], upper)
        assert np.array_equal(res.qdot[p], qdot_ref[p])
        J1 = wbc.levels(q, ref if hand_task else replace(ref, left_hand=None, right_hand=None))[0].J[:, a]
        assert res.qp.level1_error < 1e-8
        assert np.max(np.abs(J1 @ res.qdot[a] - J1 @ qp_ref.qdot)) < 1e-7
        q = res.q


def test_a_copied_controller_reads_its_own_kinematics(model):
    import copy

    wbc = WholeBodyController(model, joint_velocity_limits())
    twin = copy.deepcopy(wbc)  # at the neutral configuration: stale views would stay there
    q = pin.neutral(model)
    q[7:] = nominal_posture()
    q[2] = 0.31
    ref = _reference(Kinematics(model), q)
    a, b = wbc.step(q, ref), twin.step(q, ref)
    assert np.allclose(a.qdot, b.qdot, atol=1e-5) and np.allclose(a.q, b.q, atol=1e-7)
    assert np.allclose(twin.kin.com_view, wbc.kin.com_view)
    assert not np.shares_memory(twin.kin.joint_jacobians, wbc.kin.joint_jacobians)
