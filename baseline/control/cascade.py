"""Strict two-level task hierarchy (Eq. 16) as a cascade of two persistent proxsuite QPs.

Level 1 minimises ``||J1 qdot - v1||^2 + l1 ||qdot||^2`` under the velocity box; level 2 minimises
``||J2 qdot - v2||^2 + l2 ||qdot||^2`` under the same box with ``J1 qdot = J1 qdot1*`` as
equalities, so level 2 can never trade level-1 accuracy away (a single weighted QP does near
singular configurations). When level 1 is feasible its optimum is exact: the equalities hold to the
solver tolerance.

Each level first tries its closed-form optimum without the velocity box
(``CascadeOptions.closed_form``): when it satisfies every bound and its equalities it is the QP's
exact optimum and no iterative solve is needed. Otherwise (a bound binds) the level goes to
proxsuite: both QPs are built once and then updated and warm started from their previous solution.
Every proxsuite solve's status is checked. A failed level 1 is retried from a cold start, then gives zero
velocity (the robot holds its targets). A failed level 2 is retried with the level-1 equalities
rewritten with orthonormal rows (well conditioned near singularities), then falls back to the
level-1 solution. The result says which happened.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import proxsuite

from baseline.control._kernels import CF_BAD_INPUT, CF_LEVEL2, CF_SOLVED, closed_form_levels
from baseline.errors import OptionsError, QPError

_BIG = 1e10  # proxsuite wants finite box bounds: unbounded coordinates (the floating base) get this.
_OK = (proxsuite.proxqp.PROXQP_SOLVED,)
_COLD = proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT


class CascadeStatus(enum.Enum):
    """How a cascade solve ended."""

    SOLVED = "solved"
    """Both levels solved."""
    LEVEL1_ONLY = "level1_only"
    """Level 2 failed: the level-1 solution is returned (secondary tasks not tracked this tick)."""
    HOLD = "hold"
    """Level 1 failed even from a cold start: zero velocity is returned."""


@dataclass(frozen=True)
class CascadeOptions:
    """Options of :class:`TwoLevelQP`.

    Attributes:
        level1_damping: ``l1``, weight of ``||qdot||^2`` in level 1 (keeps it strictly convex).
        level2_damping: ``l2``, weight of ``||qdot||^2`` in level 2: the paper's ``min qdot^T qdot``
            and a damping of the secondary tasks near singularities.
        eps_abs: absolute tolerance of both solves (primal and dual residuals, inf-norm).
        max_iter: iteration cap of one solve.
        warm_start: warm start each solve from the previous tick's solution.
        strict: raise :class:`~baseline.errors.QPError` instead of returning ``HOLD``.
        closed_form: first try each level's closed-form optimum without the box (a Cholesky
            solve of its normal or KKT equations) and keep it when it satisfies every bound and
            its equalities: a convex QP whose unconstrained optimum is feasible has it as its
            optimum, so this is exact, not an approximation. The persistent proxsuite QP of a
            level (warm started, status checked, with the fallbacks) solves it whenever a bound
            binds or the closed form fails its checks. On by default; ``False`` runs proxsuite on
            both levels every tick (``benchmarks.wbc_speed`` times both).
    """

    level1_damping: float = 1e-10
    level2_damping: float = 1e-4
    eps_abs: float = 1e-9
    max_iter: int = 200
    warm_start: bool = True
    strict: bool = False
    closed_form: bool = True

    def __post_init__(self) -> None:
        if self.level1_damping < 0.0 or self.level2_damping < 0.0:
            raise OptionsError("CascadeOptions damping weights must be >= 0")
        if not 0.0 < self.eps_abs < 1e-3:
            raise OptionsError(f"CascadeOptions.eps_abs must be in (0, 1e-3), got {self.eps_abs}")
        if self.max_iter < 1:
            raise OptionsError("CascadeOptions.max_iter must be >= 1")


@dataclass(frozen=True)
class CascadeResult:
    """Solution of one cascade solve.

    Attributes:
        qdot: generalised velocity (n,).
        status: how the solve ended.
        level1_error: ``||J1 qdot - v1||_inf`` of the returned velocity.
        level2_error: ``||J2 qdot - v2||_inf`` of the returned velocity.
        iterations: solver iterations of level 1 and level 2.
    """

    qdot: np.ndarray
    status: CascadeStatus
    level1_error: float
    level2_error: float
    iterations: tuple[int, int]


class TwoLevelQP:
    """Persistent two-level strict-priority QP over ``n`` velocity variables.

    Args:
        n: number of variables.
        options: solver options; defaults to :class:`CascadeOptions`.
    """

    def __init__(self, n: int, options: CascadeOptions | None = None) -> None:
        if n < 1:
            raise OptionsError(f"TwoLevelQP needs n >= 1 variables, got {n}")
        self.n = n
        self.options = options if options is not None else CascadeOptions()
        self._qp1 = self._make(0)
        self._qp2: proxsuite.proxqp.dense.QP | None = None
        self._rows1 = -1
        self._fresh1 = True
        self._fresh2 = True

    def _make(self, n_eq: int) -> proxsuite.proxqp.dense.QP:
        qp = proxsuite.proxqp.dense.QP(self.n, n_eq, 0, True)
        qp.settings.eps_abs = self.options.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.options.max_iter
        qp.settings.verbose = False
        return qp

    def _solve(self, qp, fresh: bool, H, g, A, b, lb, ub, warm: bool) -> bool:
        if fresh:
            _set_guess(qp, _COLD)
            qp.init(H, g, A, b, None, None, None, lb, ub)
        else:
            _set_guess(qp, _WARM if warm else _COLD)
            qp.update(H, g, A, b, None, None, None, lb, ub, update_preconditioner=not warm)
        qp.solve()
        x = qp.results.x
        return qp.results.info.status in _OK and bool(np.all(np.isfinite(x)))

    def solve(
        self,
        J1: np.ndarray,
        v1: np.ndarray,
        J2: np.ndarray,
        v2: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> CascadeResult:  # long: the strict cascade, level by level
        """Solve both levels.

        Args:
            J1: level-1 task Jacobian (m1, n).
            v1: level-1 task velocity (m1,).
            J2: level-2 task Jacobian (m2, n), rows already weighted.
            v2: level-2 task velocity (m2,).
            lower: lower velocity bounds (n,); ``-inf`` for unbounded coordinates.
            upper: upper velocity bounds (n,); ``+inf`` for unbounded coordinates.

        Returns:
            The velocity and how it was obtained.

        Raises:
            QPError: on inconsistent shapes or non-finite inputs, and with ``strict`` when level 1
                cannot be solved.
        """
        n = self.n
        lower, upper = _f64(lower), _f64(upper)
        if (
            J1.ndim != 2
            or J1.shape[1] != n
            or v1.shape != (J1.shape[0],)
            or J2.ndim != 2
            or (J2.shape[1] != n or v2.shape != (J2.shape[0],) or lower.shape != (n,) or upper.shape != (n,))
        ):
            self._check(J1, v1, J2, v2, lower, upper)  # raises with the precise message
        o = self.options
        closed1 = None
        if o.closed_form:
            x1, x2 = np.empty(n), np.empty(n)
            status, e1, e2 = closed_form_levels(
                _f64(J1), _f64(v1), _f64(J2), _f64(v2), _f64(lower), _f64(upper),
                o.level1_damping, o.level2_damping, x1, x2,
            )  # fmt: skip
            if status == CF_SOLVED:
                return CascadeResult(x2, CascadeStatus.SOLVED, e1, e2, (0, 0))
            if status == CF_LEVEL2:  # level 1 is exact and inside the bounds; level 2 needs proxsuite
                closed1 = x1
            elif status == CF_BAD_INPUT:
                self._check(J1, v1, J2, v2, lower, upper)  # raises with the precise message
        else:
            self._check(J1, v1, J2, v2, lower, upper)
        lb = np.maximum(lower, -_BIG)
        ub = np.minimum(upper, _BIG)
        warm = o.warm_start
        if closed1 is not None:
            ok1 = True
        else:
            H1 = J1.T @ J1
            H1.flat[:: self.n + 1] += o.level1_damping
            g1 = -J1.T @ v1
            ok1 = self._solve(self._qp1, self._fresh1, H1, g1, None, None, lb, ub, warm)
            self._fresh1 = False
            if not ok1:
                ok1 = self._solve(self._qp1, False, H1, g1, None, None, lb, ub, warm=False)
        it1 = 0 if closed1 is not None else int(self._qp1.results.info.iter)
        if not ok1:
            if o.strict:
                raise QPError(
                    f"level-1 QP failed with status {self._qp1.results.info.status} even from a cold start"
                )
            qdot = np.zeros(self.n)
            return CascadeResult(qdot, CascadeStatus.HOLD, *self._errors(qdot, J1, v1, J2, v2), (it1, 0))
        qdot1 = closed1 if closed1 is not None else self._qp1.results.x.copy()
        if self._qp2 is None or J1.shape[0] != self._rows1:
            self._qp2 = self._make(J1.shape[0])
            self._rows1 = J1.shape[0]
            self._fresh2 = True
        H2 = J2.T @ J2
        H2.flat[:: self.n + 1] += o.level2_damping
        g2 = -J2.T @ v2
        b2 = J1 @ qdot1
        ok2 = self._solve(self._qp2, self._fresh2, H2, g2, J1, b2, lb, ub, warm)
        self._fresh2 = False
        if not ok2:
            # Near a singularity the rows of J1 are nearly dependent: the same
            # constraint written with
            # orthonormal rows (those of its significant singular directions) is well conditioned.
            A2 = self._orthonormal_rows(J1)
            ok2 = self._solve(self._qp2, False, H2, g2, A2, A2 @ qdot1, lb, ub, warm=False)
        it2 = int(self._qp2.results.info.iter)
        if not ok2:
            errs = self._errors(qdot1, J1, v1, J2, v2)
            return CascadeResult(qdot1, CascadeStatus.LEVEL1_ONLY, *errs, (it1, it2))
        qdot = self._qp2.results.x.copy()
        return CascadeResult(qdot, CascadeStatus.SOLVED, *self._errors(qdot, J1, v1, J2, v2), (it1, it2))

    def _check(self, J1, v1, J2, v2, lower, upper) -> None:
        n = self.n
        lower, upper = _f64(lower), _f64(upper)
        if J1.ndim != 2 or J1.shape[1] != n or v1.shape != (J1.shape[0],):
            raise QPError(f"level 1 needs J1 (m, {n}) and v1 (m,), got {J1.shape} and {v1.shape}")
        if J2.ndim != 2 or J2.shape[1] != n or v2.shape != (J2.shape[0],):
            raise QPError(f"level 2 needs J2 (m, {n}) and v2 (m,), got {J2.shape} and {v2.shape}")
        if np.shape(lower) != (n,) or np.shape(upper) != (n,):
            raise QPError(f"bounds must have shape ({n},)")
        # One scalar test: a NaN or an infinity anywhere propagates into the sum.
        if not np.isfinite(J1.sum() + v1.sum() + J2.sum() + v2.sum()):
            for name, a in (("J1", J1), ("v1", v1), ("J2", J2), ("v2", v2)):
                if not np.all(np.isfinite(a)):
                    raise QPError(f"{name} holds NaN or infinite values")
        if not np.all(lower <= upper):
            raise QPError("velocity bounds must satisfy lower <= upper without NaN")

    @staticmethod
    def _orthonormal_rows(J1: np.ndarray) -> np.ndarray:
        _, sv, vt = np.linalg.svd(J1, full_matrices=False)
        keep = sv > 1e-9 * max(float(sv[0]) if sv.size else 0.0, 1.0)
        return vt * keep[:, None]

    @staticmethod
    def _errors(qdot, J1, v1, J2, v2) -> tuple[float, float]:
        e1 = float(np.max(np.abs(J1 @ qdot - v1))) if v1.size else 0.0
        e2 = float(np.max(np.abs(J2 @ qdot - v2))) if v2.size else 0.0
        return e1, e2


def _f64(x) -> np.ndarray:
    """``x`` as a float64 array (no copy when it already is one)."""
    return x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, dtype=np.float64)


def _set_guess(qp: proxsuite.proxqp.dense.QP, guess) -> None:
    """Set the initial guess of ``qp``'s next solve (a settings write costs microseconds: only on change)."""
    settings = qp.settings
    if settings.initial_guess != guess:
        settings.initial_guess = guess
