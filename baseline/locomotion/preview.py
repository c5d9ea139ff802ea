"""ZMP preview control on the cart-table model (Kajita et al., ICRA 2003).

The CoM moves at a constant height ``z_c``; per horizontal axis the state is ``x = (c, c', c'')``
and the input is the CoM jerk. The ZMP of the cart-table model is ``p = c - z_c / g * c''``. The
controller is the LQR optimal preview servo with integral action (Katayama et al. 1985, as used by
Kajita): the augmented state is the ZMP tracking error and the state increment, the gains come from
one discrete algebraic Riccati equation solved by :func:`scipy.linalg.solve_discrete_are`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from baseline.errors import OptionsError, TrajectoryError

GRAVITY = 9.81
"""Gravity [m/s^2]."""


@dataclass(frozen=True)
class PreviewOptions:
    """Options of :class:`ZmpPreviewController`.

    Attributes:
        dt: control period [s].
        com_height: constant CoM height of the cart-table model [m]; take it from the robot model.
        step_time: duration of one step [s]; with ``horizon_steps`` it sets the preview horizon.
        horizon_steps: preview horizon in steps (the paper uses 2).
        qe: weight on the integrated ZMP error.
        r: weight on the squared CoM jerk (1e-7 rather than the usual 1e-6: the ZMP then tracks a
            20 % double-support gait within 5 mm instead of 6, for 5 % more CoM acceleration).
        gravity: gravity [m/s^2].
    """

    dt: float = 0.01
    com_height: float = 0.26
    step_time: float = 0.5
    horizon_steps: float = 2.0
    qe: float = 1.0
    r: float = 1e-7
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("dt", "com_height", "step_time", "horizon_steps", "qe", "r", "gravity"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise OptionsError(f"PreviewOptions.{name} must be finite and > 0, got {value!r}")

    @property
    def horizon(self) -> int:
        """Number of preview samples (horizon / dt)."""
        return max(1, int(round(self.horizon_steps * self.step_time / self.dt)))


@dataclass(frozen=True)
class CartTable:
    """Discrete cart-table model ``x+ = A x + B u``, ``p = C x`` (one horizontal axis)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @classmethod
    def build(cls, dt: float, com_height: float, gravity: float = GRAVITY) -> CartTable:
        """Exact discretisation of the jerk-driven triple integrator.

        Args:
            dt: sampling period [s].
            com_height: CoM height [m].
            gravity: gravity [m/s^2].
        """
        A = np.array([[1.0, dt, dt**2 / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        B = np.array([[dt**3 / 6.0], [dt**2 / 2.0], [dt]])
        C = np.array([[1.0, 0.0, -com_height / gravity]])
        return cls(A, B, C)


@dataclass(frozen=True)
class PreviewStep:
    """Output of one preview-control tick, both horizontal axes (columns x, y).

    Attributes:
        com: CoM position (2,) [m].
        com_vel: CoM velocity (2,) [m/s].
        com_acc: CoM acceleration (2,) [m/s^2].
        zmp: ZMP of the cart-table model after the step (2,) [m].
    """

    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    zmp: np.ndarray


class ZmpPreviewController:
    """LQR preview servo that turns a future ZMP reference into a CoM trajectory.

    Call :meth:`reset` with the initial CoM, then :meth:`step` once per tick with the ZMP reference
    of the next ``options.horizon`` ticks.

    Args:
        options: controller options; defaults to :class:`PreviewOptions`.
    """

    def __init__(self, options: PreviewOptions | None = None) -> None:
        self.options = options if options is not None else PreviewOptions()
        o = self.options
        self.model = CartTable.build(o.dt, o.com_height, o.gravity)
        self.gain_integral, self.gain_state, self.gain_preview = self._gains()
        self._x = np.zeros((3, 2))
        self._error_sum = np.zeros(2)

    def _gains(self) -> tuple[float, np.ndarray, np.ndarray]:
        A, B, C = self.model.A, self.model.B, self.model.C
        o = self.options
        # Augmented system on (e_k, dx_k) with dx_k = x_k - x_{k-1}: integral action on
        # the ZMP error.
        At = np.block([[np.eye(1), C @ A], [np.zeros((3, 1)), A]])
        Bt = np.vstack([C @ B, B])
        It = np.vstack([np.eye(1), np.zeros((3, 1))])
        Qt = np.zeros((4, 4))
        Qt[0, 0] = o.qe
        R = np.array([[o.r]])
        P = solve_discrete_are(At, Bt, Qt, R)
        inv = 1.0 / float(R[0, 0] + (Bt.T @ P @ Bt)[0, 0])
        gain_integral = float(inv * (Bt.T @ P @ It)[0, 0])
        gain_state = inv * (Bt.T @ P @ At)[0, 1:]
        Ac = At - Bt @ (inv * (Bt.T @ P @ At))
        X = -Ac.T @ P @ It
        gains = np.empty(o.horizon)
        gains[0] = -gain_integral
        for j in range(1, o.horizon):
            gains[j] = inv * float((Bt.T @ X)[0, 0])
            X = Ac.T @ X
        return gain_integral, gain_state, gains

    def reset(self, com: np.ndarray, com_vel: np.ndarray | None = None) -> None:
        """Start from a CoM at rest (or moving at ``com_vel``) with zero accumulated error.

        Args:
            com: initial horizontal CoM position (2,) [m].
            com_vel: initial horizontal CoM velocity (2,) [m/s]; zero by default.
        """
        self._x = np.zeros((3, 2))
        self._x[0] = np.asarray(com, dtype=float)[:2]
        if com_vel is not None:
            self._x[1] = np.asarray(com_vel, dtype=float)[:2]
        self._error_sum = np.zeros(2)

    @property
    def zmp(self) -> np.ndarray:
        """Current ZMP of the cart-table model (2,) [m]."""
        return (self.model.C @ self._x)[0]

    def step(self, zmp_preview: np.ndarray) -> PreviewStep:
        """Advance one tick.

        Args:
            zmp_preview: ZMP reference from now on, shape (N, 2) [m]; row 0 is the reference at the
                current tick, rows 1..horizon the preview. Shorter: the last row is held; longer:
                truncated.

        Returns:
            The CoM state and ZMP after the tick.

        Raises:
            TrajectoryError: if the reference has a wrong shape or non-finite values.
        """
        ref = np.asarray(zmp_preview, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != 2 or ref.shape[0] == 0 or not np.all(np.isfinite(ref)):
            raise TrajectoryError(f"zmp_preview must be a finite (N, 2) array, got shape {ref.shape}")
        n = self.options.horizon + 1
        if ref.shape[0] < n:
            ref = np.vstack([ref, np.repeat(ref[-1:], n - ref.shape[0], axis=0)])
        ref = ref[:n]
        # The error uses the current ZMP against the current reference: u_k = -Gi sum e -
        # Gx x - Gd pref.
        self._error_sum += self.zmp - ref[0]
        u = -self.gain_integral * self._error_sum - self.gain_state @ self._x
        u -= self.gain_preview @ ref[1:]
        self._x = self.model.A @ self._x + self.model.B @ u[None, :]
        return PreviewStep(self._x[0].copy(), self._x[1].copy(), self._x[2].copy(), self.zmp.copy())

    def run(self, zmp_reference: np.ndarray, com0: np.ndarray | None = None) -> np.ndarray:
        """Run the controller over a whole ZMP reference (offline pattern generation).

        Args:
            zmp_reference: ZMP reference sampled at ``dt``, shape (T, 2) [m].
            com0: initial CoM (2,) [m]; defaults to the first reference sample.

        Returns:
            Array (T, 3, 2): per tick, CoM position, velocity and acceleration per axis.
        """
        ref = np.asarray(zmp_reference, dtype=float)
        self.reset(ref[0] if com0 is None else com0)
        out = np.empty((ref.shape[0], 3, 2))
        for k in range(ref.shape[0]):
            s = self.step(ref[k:])
            out[k] = (s.com, s.com_vel, s.com_acc)
        return out
