import numpy as np
import pytest

from baseline.control.cascade import CascadeOptions, CascadeStatus, TwoLevelQP
from baseline.control.limits import DamperOptions, VelocityDamper
from baseline.errors import OptionsError, QPError

N = 32


def _bounds(limit=5.0):
    lower, upper = -np.full(N, limit), np.full(N, limit)
    lower[:6], upper[:6] = -np.inf, np.inf
    return lower, upper


PROXSUITE = CascadeOptions(closed_form=False)


def test_closed_form_is_the_default():
    assert CascadeOptions().closed_form is True


@pytest.mark.parametrize("closed_form", [True, False])
def test_level1_equalities_hold_to_1e8_when_feasible(closed_form):
    rng = np.random.default_rng(1)
    qp = TwoLevelQP(N, CascadeOptions(closed_form=closed_form))
    for _ in range(20):
        J1 = rng.normal(size=(16, N))
        v1 = 0.2 * rng.normal(size=16)
        J2 = rng.normal(size=(18, N))
        v2 = rng.normal(size=18)
        res = qp.solve(J1, v1, J2, v2, *_bounds())
        assert res.status is CascadeStatus.SOLVED
        assert np.max(np.abs(J1 @ res.qdot - v1)) < 1e-8


@pytest.mark.parametrize("closed_form", [True, False])
def test_level2_never_changes_level1_even_near_singularity(closed_form):
    opts = CascadeOptions(closed_form=closed_form)
    rng = np.random.default_rng(2)
    J1 = rng.normal(size=(16, N))
    J1[-1] = J1[-2] + 1e-7 * rng.normal(size=N)  # two nearly parallel rows: a near singularity
    v1 = 0.1 * rng.normal(size=16)
    lower, upper = _bounds(0.3)
    alone = TwoLevelQP(N, opts).solve(J1, v1, np.zeros((1, N)), np.zeros(1), lower, upper)
    for seed in range(5):
        J2 = np.random.default_rng(seed).normal(size=(18, N))
        v2 = 3.0 * np.random.default_rng(seed + 10).normal(size=18)
        res = TwoLevelQP(N, opts).solve(J1, v1, J2, v2, lower, upper)
        assert res.status is CascadeStatus.SOLVED
        assert np.max(np.abs(J1 @ res.qdot - J1 @ alone.qdot)) < 1e-8
        assert np.all(res.qdot >= lower - 1e-9) and np.all(res.qdot <= upper + 1e-9)
    # A weighted single QP would have traded level 1 for level 2: the cascade does not.
    assert res.level1_error == pytest.approx(alone.level1_error, abs=1e-8)


@pytest.mark.parametrize("closed_form", [True, False])
def test_level2_solved_in_the_nullspace_of_level1(closed_form):
    # Level 1 fixes x0; level 2 asks for x0 = 1 and x1 = 2: only x1 may follow.
    J1 = np.zeros((1, 3))
    J1[0, 0] = 1.0
    J2 = np.eye(3)[:2]
    res = TwoLevelQP(3, CascadeOptions(closed_form=closed_form)).solve(
        J1, np.array([0.5]), J2, np.array([1.0, 2.0]), -np.ones(3) * 10, np.ones(3) * 10
    )
    assert res.qdot[0] == pytest.approx(0.5, abs=1e-9)
    assert res.qdot[1] == pytest.approx(2.0, abs=1e-3)


@pytest.mark.parametrize("closed_form", [True, False])
def test_cascade_rejects_bad_input_with_clear_messages(closed_form):
    qp = TwoLevelQP(4, CascadeOptions(closed_form=closed_form))
    with pytest.raises(QPError, match="level 1 needs"):
        qp.solve(np.zeros((2, 3)), np.zeros(2), np.zeros((1, 4)), np.zeros(1), -np.ones(4), np.ones(4))
    with pytest.raises(QPError, match="J2 holds NaN"):
        qp.solve(np.eye(4), np.zeros(4), np.full((1, 4), np.nan), np.zeros(1), -np.ones(4), np.ones(4))
    with pytest.raises(QPError, match="v1 holds NaN"):
        qp.solve(np.eye(4), np.full(4, np.inf), np.eye(4), np.zeros(4), -np.ones(4), np.ones(4))
    with pytest.raises(QPError, match="lower <= upper"):
        qp.solve(np.eye(4), np.zeros(4), np.eye(4), np.zeros(4), np.ones(4), -np.ones(4))
    with pytest.raises(OptionsError, match="eps_abs"):
        CascadeOptions(eps_abs=0.1)


@pytest.mark.parametrize("closed_form", [True, False])
def test_velocity_damper_keeps_rho_s_margin_on_driven_trajectory(closed_form):
    rng = np.random.default_rng(3)
    n = 10
    q_min, q_max = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    qdot_max = rng.uniform(2.0, 8.0, n)
    opts = DamperOptions(rho_i=0.15, rho_s=0.03)
    damper = VelocityDamper(q_min, q_max, qdot_max, opts)
    qp = TwoLevelQP(n, CascadeOptions(closed_form=closed_form))
    q = np.zeros(n)
    dt = 0.01
    for k in range(600):
        # Drive every joint hard into and out of its limits through a level-1 velocity task.
        wanted = 20.0 * np.sign(np.sin(0.02 * k + np.arange(n)))
        bounds = damper.discrete_bounds(q, dt)
        res = qp.solve(np.eye(n), wanted, np.zeros((1, n)), np.zeros(1), *bounds)
        q = q + dt * res.qdot
        assert np.all(q >= q_min + opts.rho_s - 1e-9)
        assert np.all(q <= q_max - opts.rho_s + 1e-9)
    # The joints did reach their margins (the test drove them there).
    assert np.any(np.isclose(q, q_max - opts.rho_s, atol=1e-3) | np.isclose(q, q_min + opts.rho_s, atol=1e-3))


def test_eq17_formula_values():
    damper = VelocityDamper(
        np.array([-1.0]), np.array([1.0]), np.array([2.0]), DamperOptions(rho_i=0.2, rho_s=0.05)
    )
    b = damper.bounds(np.array([0.9]))  # 0.1 from the upper limit
    assert b.upper[0] == pytest.approx(2.0 * (0.1 - 0.05) / 0.15)
    assert b.lower[0] == pytest.approx(-2.0)
    with pytest.raises(OptionsError, match="rho_s < rho_i"):
        DamperOptions(rho_i=0.1, rho_s=0.2)


@pytest.mark.parametrize("limit", [5.0, 0.3])
def test_closed_form_default_gives_the_proxsuite_optimum(limit):
    rng = np.random.default_rng(7)
    plain, fast = TwoLevelQP(N, PROXSUITE), TwoLevelQP(N)
    for _ in range(10):
        J1, J2 = rng.normal(size=(16, N)), rng.normal(size=(18, N))
        v1, v2 = 0.1 * rng.normal(size=16), rng.normal(size=18)
        a = plain.solve(J1, v1, J2, v2, *_bounds(limit))
        b = fast.solve(J1, v1, J2, v2, *_bounds(limit))
        assert a.status is b.status is CascadeStatus.SOLVED
        assert np.allclose(a.qdot, b.qdot, atol=1e-5)
        assert b.level1_error < 1e-8
        assert np.all(b.qdot >= _bounds(limit)[0] - 1e-9) and np.all(b.qdot <= _bounds(limit)[1] + 1e-9)
        if limit > 1.0:
            assert b.iterations == (0, 0)  # no bound binds: no proxsuite iteration at all
        else:
            assert b.iterations != (0, 0)  # a bound binds: proxsuite solved that level


def test_closed_form_satisfies_the_kkt_conditions_of_both_levels():
    """Exactness without proxsuite: each level's optimality conditions hold to rounding."""
    rng = np.random.default_rng(11)
    opts = CascadeOptions()
    qp = TwoLevelQP(N, opts)
    for _ in range(10):
        J1, J2 = rng.normal(size=(16, N)), rng.normal(size=(36, N))
        J2[18:] = 0.0
        J2[18:, 6:24] = 0.02 * np.eye(18)  # posture-like rows: one nonzero each
        v1, v2 = 0.1 * rng.normal(size=16), rng.normal(size=36)
        res = qp.solve(J1, v1, J2, v2, *_bounds(50.0))
        assert res.iterations == (0, 0)
        x = res.qdot
        # Level 1 alone: x1 = J1^T (J1 J1^T + l1 I)^-1 v1 and level 2 keeps J1 x = J1 x1.
        x1 = J1.T @ np.linalg.solve(J1 @ J1.T + opts.level1_damping * np.eye(16), v1)
        assert np.max(np.abs(J1 @ x - J1 @ x1)) < 1e-9
        # Level 2 stationarity: the gradient lies in the row space of J1 (its multipliers).
        grad = J2.T @ (J2 @ x - v2) + opts.level2_damping * x
        y = np.linalg.lstsq(J1.T, grad, rcond=None)[0]
        assert np.max(np.abs(grad - J1.T @ y)) < 1e-9
        assert res.level1_error == pytest.approx(np.max(np.abs(J1 @ x - v1)), abs=1e-12)
        assert res.level2_error == pytest.approx(np.max(np.abs(J2 @ x - v2)), abs=1e-12)


def test_closed_form_failure_goes_to_proxsuite_not_to_a_bad_solution():
    # Two identical level-1 rows asking for different velocities: level 1 is infeasible, its
    # damped closed form misses the equalities, so proxsuite decides (and reports the iterations).
    J1 = np.zeros((2, 4))
    J1[0, 0] = J1[1, 0] = 1.0
    v1 = np.array([0.1, 0.3])
    J2 = np.eye(4)
    res = TwoLevelQP(4).solve(J1, v1, J2, np.ones(4), -np.ones(4), np.ones(4))
    ref = TwoLevelQP(4, PROXSUITE).solve(J1, v1, J2, np.ones(4), -np.ones(4), np.ones(4))
    assert res.iterations[0] > 0
    assert res.status is ref.status
    assert np.allclose(res.qdot, ref.qdot, atol=1e-6)
    assert res.qdot[0] == pytest.approx(0.2, abs=1e-6)  # the least-squares compromise of level 1
