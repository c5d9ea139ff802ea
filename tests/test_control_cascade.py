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


def test_level1_equalities_hold_to_1e8_when_feasible():
    rng = np.random.default_rng(1)
    qp = TwoLevelQP(N)
    for _ in range(20):
        J1 = rng.normal(size=(16, N))
        v1 = 0.2 * rng.normal(size=16)
        J2 = rng.normal(size=(18, N))
        v2 = rng.normal(size=18)
        res = qp.solve(J1, v1, J2, v2, *_bounds())
        assert res.status is CascadeStatus.SOLVED
        assert np.max(np.abs(J1 @ res.qdot - v1)) < 1e-8


def test_level2_never_changes_level1_even_near_singularity():
    rng = np.random.default_rng(2)
    J1 = rng.normal(size=(16, N))
    J1[-1] = J1[-2] + 1e-7 * rng.normal(size=N)  # two nearly parallel rows: a near singularity
    v1 = 0.1 * rng.normal(size=16)
    lower, upper = _bounds(0.3)
    alone = TwoLevelQP(N).solve(J1, v1, np.zeros((1, N)), np.zeros(1), lower, upper)
    for seed in range(5):
        J2 = np.random.default_rng(seed).normal(size=(18, N))
        v2 = 3.0 * np.random.default_rng(seed + 10).normal(size=18)
        res = TwoLevelQP(N).solve(J1, v1, J2, v2, lower, upper)
        assert res.status is CascadeStatus.SOLVED
        assert np.max(np.abs(J1 @ res.qdot - J1 @ alone.qdot)) < 1e-8
        assert np.all(res.qdot >= lower - 1e-9) and np.all(res.qdot <= upper + 1e-9)
    # A weighted single QP would have traded level 1 for level 2: the cascade does not.
    assert res.level1_error == pytest.approx(alone.level1_error, abs=1e-8)


def test_level2_solved_in_the_nullspace_of_level1():
    # Level 1 fixes x0; level 2 asks for x0 = 1 and x1 = 2: only x1 may follow.
    J1 = np.zeros((1, 3))
    J1[0, 0] = 1.0
    J2 = np.eye(3)[:2]
    res = TwoLevelQP(3).solve(
        J1, np.array([0.5]), J2, np.array([1.0, 2.0]), -np.ones(3) * 10, np.ones(3) * 10
    )
    assert res.qdot[0] == pytest.approx(0.5, abs=1e-9)
    assert res.qdot[1] == pytest.approx(2.0, abs=1e-3)


def test_cascade_rejects_bad_input_with_clear_messages():
    qp = TwoLevelQP(4)
    with pytest.raises(QPError, match="level 1 needs"):
        qp.solve(np.zeros((2, 3)), np.zeros(2), np.zeros((1, 4)), np.zeros(1), -np.ones(4), np.ones(4))
    with pytest.raises(QPError, match="J2 holds NaN"):
        qp.solve(np.eye(4), np.zeros(4), np.full((1, 4), np.nan), np.zeros(1), -np.ones(4), np.ones(4))
    with pytest.raises(OptionsError, match="eps_abs"):
        CascadeOptions(eps_abs=0.1)


def test_velocity_damper_keeps_rho_s_margin_on_driven_trajectory():
    rng = np.random.default_rng(3)
    n = 10
    q_min, q_max = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    qdot_max = rng.uniform(2.0, 8.0, n)
    opts = DamperOptions(rho_i=0.15, rho_s=0.03)
    damper = VelocityDamper(q_min, q_max, qdot_max, opts)
    qp = TwoLevelQP(n)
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
def test_closed_form_option_gives_the_proxsuite_optimum(limit):
    rng = np.random.default_rng(7)
    plain, fast = TwoLevelQP(N), TwoLevelQP(N, CascadeOptions(closed_form=True))
    for _ in range(10):
        J1, J2 = rng.normal(size=(16, N)), rng.normal(size=(18, N))
        v1, v2 = 0.1 * rng.normal(size=16), rng.normal(size=18)
        a = plain.solve(J1, v1, J2, v2, *_bounds(limit))
        b = fast.solve(J1, v1, J2, v2, *_bounds(limit))
        assert a.status is b.status is CascadeStatus.SOLVED
        assert np.allclose(a.qdot, b.qdot, atol=1e-5)
        if limit > 1.0:
            assert b.iterations == (0, 0)  # no bound binds: no proxsuite iteration at all
