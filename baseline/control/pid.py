"""Joint-position PID on top of the servos (Sec. 6.1: Kp 1.8, Ki 0.01, Kd -0.02).

The Nao's servos leave a load-dependent error (backlash, soft gains, motor response). The PID adds a
correction to each joint target from the encoder error ``e = q_des - q_meas``:
``target = q_des + Kp e + Ki sum(e) + Kd (e - e_prev) / dt``, the integral clamped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baseline.errors import OptionsError


@dataclass(frozen=True)
class PidOptions:
    """Options of :class:`JointPid`.

    Attributes:
        kp: proportional gain on the joint error [-].
        ki: integral gain per tick [-] (the paper's value, per 10 ms tick).
        kd: derivative gain [s].
        integral_limit: bound of the accumulated error per joint [rad].
        correction_limit: bound of the total correction per joint [rad].
        dt: control period [s].
    """

    kp: float = 1.8
    ki: float = 0.01
    kd: float = -0.02
    integral_limit: float = 2.0
    correction_limit: float = 0.3
    dt: float = 0.01

    def __post_init__(self) -> None:
        if self.dt <= 0.0 or self.integral_limit < 0.0 or self.correction_limit <= 0.0:
            raise OptionsError("PidOptions needs dt > 0, integral_limit >= 0, correction_limit > 0")


class JointPid:
    """Per-joint PID correction of position targets.

    Args:
        size: number of joints.
        options: gains; defaults to :class:`PidOptions`.
        mask: joints the PID acts on (others pass through); all by default.
    """

    def __init__(self, size: int, options: PidOptions | None = None, mask: np.ndarray | None = None) -> None:
        self.options = options if options is not None else PidOptions()
        self.mask = np.ones(size, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if self.mask.shape != (size,):
            raise OptionsError(f"PID mask must have shape ({size},), got {self.mask.shape}")
        self._sum = np.zeros(size)
        self._prev: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the integral and the previous error."""
        self._sum[:] = 0.0
        self._prev = None

    def step(self, q_des: np.ndarray, q_meas: np.ndarray) -> np.ndarray:
        """Corrected targets for desired ``q_des`` and measured ``q_meas`` [rad]."""
        o = self.options
        err = np.where(self.mask, np.asarray(q_des) - np.asarray(q_meas), 0.0)
        self._sum = np.clip(self._sum + err, -o.integral_limit, o.integral_limit)
        deriv = np.zeros_like(err) if self._prev is None else (err - self._prev) / o.dt
        self._prev = err
        corr = o.kp * err + o.ki * self._sum + o.kd * deriv
        return np.asarray(q_des) + np.clip(corr, -o.correction_limit, o.correction_limit)
